//! # sdf-view
//!
//! A tiny unidirectional path tracer on [`obvhs`] for looking at baked assets, and for
//! rendering the procedural pattern itself ("reference mode") so bakes can be measured
//! against it with [`compare`].
//!
//! The pieces, named as in pbrt (private modules; what other crates use is re-exported at the
//! crate root):
//!
//! - `scene`: the TOML scene-file format ([`SceneFile`]: model, texture, camera, lights,
//!   render and bake settings); `load`: glTF/GLB and OBJ(+MTL) loading into a world-space
//!   triangle soup ([`Model`]) with [`Material`]s and [`Texture`]s (sRGB-decoded, glTF wrap
//!   modes, bilinear).
//! - `accel`: the CWBVH ([`Scene`]) and [`SurfaceInteraction`].
//! - `camera`: pinhole [`Camera`], framed from the bounds or given explicitly.
//! - `sampler`: counter-based [`Sampler`]; fixed dimensions per bounce make renders
//!   deterministic for a seed on any number of threads and keep sampling decisions
//!   independent of the texture.
//! - `integrator`: path tracing ([`render`]) with sun next-event estimation, depth-only
//!   Russian roulette, Lambertian or GGX metallic-roughness BSDFs (`bsdf`), skies from
//!   `light` ([`Lights`], [`Sky`], [`Sun`]); the first-hit albedo AOV averaged over the pixel
//!   ([`render_albedo_samples`]); the [`Albedo`] trait that the baked texture
//!   ([`BakedAlbedo`]) and the reference pattern ([`ReferenceAlbedo`]) implement.
//! - `film`: the framebuffer ([`Film`]), PNG (tone-mapped sRGB) and EXR (linear) output,
//!   atomic writes.
//! - [`compare`]: PSNR, SSIM (`ssim`: Wang et al.'s, 11×11 Gaussian window, on luma), MAE
//!   and a false-colour difference image. It stays a public module because it is a namespace
//!   of its own: the image loaders (`compare::load_display`, `compare::load_linear`), the
//!   metrics (`compare::compare`) and the difference image belong together and their names
//!   need the prefix.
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
//! See [`SceneFile`] for the format; `sdf-view render --scene scenes/NAME.toml`.

mod accel;
mod bsdf;
mod camera;
pub mod compare;
mod error;
mod film;
mod integrator;
mod light;
mod load;
mod reference;
mod sampler;
mod scene;
mod simd;
mod ssim;
mod texture;
mod traverse;

pub use accel::{Hit, Ray, Scene, SurfaceInteraction};
pub use bsdf::{Frame, sample_cosine_hemisphere};
pub use camera::Camera;
pub use compare::Metrics;
pub use error::{Result, ViewError};
pub use film::{Film, MAX_PIXELS, Tonemap};
pub use integrator::{
    Albedo, BakedAlbedo, GgxMode, RenderSettings, Shade, render, render_albedo,
    render_albedo_samples,
};
pub use light::{Lights, Sky, Sun};
pub use load::{
    Bounds, LoadOptions, Material, Model, TextureRef, Triangle, UV_SLOTS, compute_normals,
};
pub use reference::ReferenceAlbedo;
pub use sampler::Sampler;
pub use scene::{CameraSpec, LightsSpec, SceneFile, SunSpec};
pub use ssim::WINDOW as SSIM_WINDOW;
pub use texture::{ColourSpace, Filter, Image, Texture, WrapMode};
