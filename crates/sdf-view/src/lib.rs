//! # sdf-view
//!
//! A tiny unidirectional path tracer on [`obvhs`] for looking at baked assets, and for
//! rendering the procedural pattern itself ("reference mode") so bakes can be measured
//! against it with [`compare`].
//!
//! The pieces, named as in pbrt:
//!
//! - [`scene`]: the TOML scene-file format (model, texture, camera, lights, render and bake
//!   settings); [`load`]: glTF/GLB and OBJ(+MTL) loading into a world-space triangle soup with
//!   [`load::Material`]s and [`texture::Texture`]s (sRGB-decoded, glTF wrap modes, bilinear).
//! - [`accel`]: the CWBVH ([`accel::Scene`]) and [`accel::SurfaceInteraction`].
//! - [`camera`]: pinhole [`camera::Camera`], framed from the bounds or given explicitly.
//! - [`sampler`]: counter-based [`sampler::Sampler`]; fixed dimensions per bounce make
//!   renders deterministic for a seed on any number of threads and keep sampling decisions
//!   independent of the texture.
//! - [`integrator`]: path tracing ([`integrator::render`]) with sun next-event estimation,
//!   depth-only Russian roulette, Lambertian or GGX metallic-roughness [`bsdf`]s, skies from
//!   [`light`]; the first-hit albedo AOV averaged over the pixel
//!   ([`integrator::render_albedo_samples`]); the
//!   [`integrator::Albedo`] trait that the baked texture ([`integrator::BakedAlbedo`]) and the
//!   reference pattern ([`reference::ReferenceAlbedo`]) implement.
//! - [`film`]: the framebuffer, PNG (tone-mapped sRGB) and EXR (linear) output, atomic writes.
//! - [`compare`]: PSNR, SSIM ([`ssim`]: Wang et al.'s, 11×11 Gaussian window, on luma), MAE
//!   and a false-colour difference image.
//!
//! UV convention: glTF's (`v` down, row 0 of the image at `v = 0`); OBJ `v` is flipped on load.
//!
//! ## Command line
//!
//! ```text
//! sdf-view render MODEL [-o OUT.png|OUT.exr] [--texture FILE] [--reference STATE]
//!                 [--width N] [--height N] [--spp N] [--max-depth N] [--seed N]
//!                 [--azimuth DEG] [--elevation DEG] [--fov DEG]
//!                 [--look-from X,Y,Z --look-at X,Y,Z --up X,Y,Z]
//!                 [--sky V] [--sky-gradient] [--sun AZ,EL,INTENSITY] [--env FILE.hdr]
//!                 [--ggx | --lambert] [--tonemap clamp|aces] [--exposure K]
//!                 [--aov albedo [--aov-background black|sky]] [--threads N]
//!                 [--print-camera] [--quiet | -v]
//! sdf-view render --scene scenes/NAME.toml [any option above overrides the file]
//! sdf-view compare A.png B.png [--diff OUT.png] [--diff-max V]   # PNG, JPEG or EXR
//!                  [--min-psnr DB] [--min-ssim S]                 # exit 1 below them
//! ```
//!
//! Defaults: 512×512, 64 spp, 8 bounces, seed 0, orbit camera at azimuth 35°, elevation 20°,
//! vertical fov 40°, constant sky 1, clamp tone map.
//!
//! ## Scene files
//!
//! See [`scene`] for the format; `sdf-view render --scene scenes/NAME.toml`.

pub mod accel;
pub mod bsdf;
pub mod camera;
pub mod compare;
pub mod error;
pub mod film;
pub mod integrator;
pub mod light;
pub mod load;
pub mod reference;
pub mod sampler;
pub mod scene;
mod simd;
pub mod ssim;
pub mod texture;
mod traverse;

pub use accel::{Ray, Scene, SurfaceInteraction};
pub use camera::Camera;
pub use compare::Metrics;
pub use error::{Result, ViewError};
pub use film::{Film, Tonemap};
pub use integrator::{
    Albedo, BakedAlbedo, GgxMode, RenderSettings, render, render_albedo, render_albedo_samples,
};
pub use light::{Lights, Sky, Sun};
pub use load::{LoadOptions, Model};
pub use reference::ReferenceAlbedo;
pub use sampler::Sampler;
