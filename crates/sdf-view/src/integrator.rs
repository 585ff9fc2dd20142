//! Unidirectional path tracing with next-event estimation for the sun, and the first-hit
//! albedo AOV.
//!
//! Sampling decisions never look at the base colour: Russian roulette depends on path depth
//! only, the lobe choice has a fixed probability, and every bounce reads fixed sampler
//! dimensions. Two renders with the same seed therefore trace the same rays wherever their
//! textures agree, and differ only by the colours those rays pick up.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::accel::{Ray, Scene, SurfaceInteraction};
use crate::bsdf::{Bsdf, Frame};
use crate::camera::Camera;
use crate::film::Film;
use crate::light::Lights;
use crate::load::{TextureRef, UV_SLOTS};
use crate::sampler::{CAMERA_DIMS, DIMS_PER_BOUNCE, Sampler};
use sdf_model::tangent;

/// Source of the surface's look at a hit: the baked textures or the procedural reference.
pub trait Albedo: Sync {
    /// Linear RGB base colour at `si`.
    fn base_colour(&self, scene: &Scene, si: &SurfaceInteraction) -> Vec3;

    /// Base colour, metallic, roughness and shading normal at `si`. By default the
    /// material's own: factors times textures, the normal map through the tangents.
    fn shade(&self, scene: &Scene, si: &SurfaceInteraction) -> Shade {
        textured_shade(scene, si, self.base_colour(scene, si))
    }
}

/// What the BSDF is made from at a hit.
#[derive(Clone, Copy, Debug)]
pub struct Shade {
    /// Linear RGB.
    pub base: Vec3,
    /// Metalness in `[0, 1]`.
    pub metallic: f32,
    /// Perceptual roughness in `[0, 1]` (GGX alpha is its square).
    pub roughness: f32,
    /// Shading normal (unit, on the side of `si.ng`), perturbed by any normal map.
    pub n: Vec3,
    /// Whether the metallic-roughness model applies in [`GgxMode::Auto`].
    pub ggx: bool,
}

/// Texture lookup of one material slot at the hit's UVs.
#[inline]
pub fn lookup(
    scene: &Scene,
    slot: Option<TextureRef>,
    uv: &[Vec2; UV_SLOTS],
) -> Option<glam::Vec4> {
    let slot = slot?;
    let tex = scene.model.textures.get(slot.texture)?;
    let uv = uv[(slot.texcoord as usize).min(UV_SLOTS - 1)];
    Some(tex.sample(slot.transform.map_or(uv, |t| t.apply(uv))))
}

/// The material's metallic, roughness and normal map at `si`, with base colour `base`.
pub fn textured_shade(scene: &Scene, si: &SurfaceInteraction, base: Vec3) -> Shade {
    let m = scene.model.material(si.material);
    let (mut metallic, mut roughness) = (m.metallic, m.roughness);
    if let Some(t) = lookup(scene, m.metallic_roughness_texture, &si.uv) {
        roughness *= t.y;
        metallic *= t.z;
    }
    let mut n = si.n;
    if let Some(t) = lookup(scene, m.normal_texture, &si.uv) {
        let front = si.n * si.side;
        let tangent = si.tangent.truncate();
        if tangent != Vec3::ZERO {
            let map = t.truncate() * 2.0 - Vec3::ONE;
            let w = if si.tangent.w < 0.0 { -1.0 } else { 1.0 };
            n = tangent::perturbed_normal(map, m.normal_scale, front, tangent, w) * si.side;
        }
    }
    Shade {
        base,
        metallic,
        roughness,
        n,
        ggx: m.wants_ggx(),
    }
}

/// `baseColorFactor × baseColorTexture`, as the file says.
#[derive(Clone, Copy, Debug, Default)]
pub struct BakedAlbedo;

impl Albedo for BakedAlbedo {
    #[inline]
    fn base_colour(&self, scene: &Scene, si: &SurfaceInteraction) -> Vec3 {
        let m = scene.model.material(si.material);
        let mut c = m.base_colour.truncate();
        if let Some(t) = lookup(scene, m.base_colour_texture, &si.uv) {
            c *= t.truncate();
        }
        c
    }
}

/// Whether materials get the GGX metallic-roughness model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GgxMode {
    /// Only materials whose factors or textures ask for it ([`Material::wants_ggx`](crate::Material::wants_ggx)).
    #[default]
    Auto,
    /// Every material (metals and glossy plastics look right).
    Always,
    /// No material: Lambertian everywhere.
    Never,
}

/// How a render samples: samples per pixel, path depth, seed, Russian roulette and the BSDF model.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Samples per pixel.
    pub spp: u32,
    /// Maximum number of scattering events (pbrt convention: 0 shows only the sky).
    pub max_depth: u32,
    /// Seed of the [`Sampler`](crate::Sampler): same seed, same image, on any thread count.
    pub seed: u64,
    /// First depth at which Russian roulette may end a path.
    pub rr_depth: u32,
    /// Survival probability past `rr_depth` (depth-only: independent of the texture).
    pub rr_survival: f32,
    /// Which materials get the GGX metallic-roughness model.
    pub ggx: GgxMode,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            spp: 64,
            max_depth: 8,
            seed: 0,
            rr_depth: 4,
            rr_survival: 0.9,
            ggx: GgxMode::Auto,
        }
    }
}

fn material_bsdf(shade: &Shade, mode: GgxMode) -> Bsdf {
    let ggx = match mode {
        GgxMode::Auto => shade.ggx,
        GgxMode::Always => true,
        GgxMode::Never => false,
    };
    if !ggx {
        return Bsdf::Lambert { albedo: shade.base };
    }
    Bsdf::metallic_roughness(shade.base, shade.metallic, shade.roughness)
}

/// Radiance along one camera ray. `sampler` must be positioned at the pixel sample already;
/// bounce `k` uses dimensions `CAMERA_DIMS + k * DIMS_PER_BOUNCE ..`.
pub fn radiance(
    scene: &Scene,
    lights: &Lights,
    albedo: &dyn Albedo,
    settings: &RenderSettings,
    mut ray: Ray,
    sampler: &mut Sampler,
) -> Vec3 {
    let mut l = Vec3::ZERO;
    let mut beta = Vec3::ONE;
    let mut depth = 0u32;
    loop {
        let Some(hit) = scene.intersect(&ray) else {
            l += beta * lights.sky.radiance(ray.dir);
            break;
        };
        if depth >= settings.max_depth {
            break;
        }
        sampler.set_dimension(CAMERA_DIMS + depth * DIMS_PER_BOUNCE);
        let u_lobe = sampler.get_1d();
        let u_dir = sampler.get_2d();
        let u_rr = sampler.get_1d();

        let si = scene.interaction(&ray, &hit);
        let shade = albedo.shade(scene, &si);
        let bsdf = material_bsdf(&shade, settings.ggx);
        let frame = Frame::new(shade.n);
        let wo = frame.to_local(si.wo);

        if let Some(sun) = &lights.sun {
            let cos_g = sun.dir.dot(si.ng);
            if cos_g > 0.0 {
                let wi = frame.to_local(sun.dir);
                let f = bsdf.eval(wo, wi);
                if f != Vec3::ZERO && !scene.occluded(&Scene::spawn_ray(&si, sun.dir)) {
                    l += beta * f * wi.z * sun.radiance;
                }
            }
        }

        let Some(bs) = bsdf.sample(wo, u_lobe, u_dir) else {
            break;
        };
        let wi = frame.to_world(bs.wi).normalize();
        // A direction below the geometric surface would leak light through it: absorb.
        if wi.dot(si.ng) <= 0.0 {
            break;
        }
        beta *= bs.weight;
        depth += 1;
        if depth >= settings.rr_depth {
            if u_rr >= settings.rr_survival {
                break;
            }
            beta /= settings.rr_survival;
        }
        if beta == Vec3::ZERO {
            break;
        }
        ray = Scene::spawn_ray(&si, wi);
    }
    l
}

/// Render radiance (linear) with `settings.spp` jittered samples per pixel, rows in parallel.
/// Bit-identical for a seed whatever the thread count: each pixel owns its random numbers and
/// sums its samples in a fixed order. `progress` is called once per finished row.
pub fn render(
    scene: &Scene,
    camera: &Camera,
    lights: &Lights,
    albedo: &dyn Albedo,
    settings: &RenderSettings,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Film {
    let w = camera.width as usize;
    let mut film = Film::new(camera.width, camera.height);
    let bad = AtomicU64::new(0);
    film.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            let mut sampler = Sampler::new(settings.seed);
            for (x, px) in row.iter_mut().enumerate() {
                let pixel = (y * w + x) as u64;
                let mut sum = Vec3::ZERO;
                for s in 0..settings.spp {
                    sampler.start_pixel_sample(pixel, s as u64);
                    let [jx, jy] = sampler.get_2d();
                    let ray = camera.generate_ray(x as f32 + jx, y as f32 + jy);
                    let l = radiance(scene, lights, albedo, settings, ray, &mut sampler);
                    if l.is_finite() {
                        sum += l;
                    } else {
                        bad.fetch_add(1, Ordering::Relaxed);
                    }
                }
                *px = sum / settings.spp.max(1) as f32;
            }
            if let Some(p) = progress {
                p();
            }
        });
    film.non_finite_samples = bad.into_inner();
    film
}

/// First-hit base colour through each pixel centre (no jitter: exactly reproducible).
/// Missed pixels are black, or the sky radiance when `background` is given.
pub fn render_albedo(
    scene: &Scene,
    camera: &Camera,
    albedo: &dyn Albedo,
    background: Option<&Lights>,
) -> Film {
    render_albedo_samples(scene, camera, albedo, background, 1, 0)
}

/// First-hit base colour averaged over the pixel: `spp` samples at the same jittered positions
/// as [`render`]'s camera rays for `seed` (a box filter, as denoiser albedo AOVs are), one
/// sample at the centre when `spp` is 1. Why average: a single centre sample point-samples
/// pattern edges narrower than a pixel, so the AOV would measure aliasing (which texel centre
/// a ray happens to land between) rather than the colour a pixel shows. Deterministic for a
/// seed on any thread count.
pub fn render_albedo_samples(
    scene: &Scene,
    camera: &Camera,
    albedo: &dyn Albedo,
    background: Option<&Lights>,
    spp: u32,
    seed: u64,
) -> Film {
    let w = camera.width as usize;
    let spp = spp.max(1);
    let mut film = Film::new(camera.width, camera.height);
    film.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            let mut sampler = Sampler::new(seed);
            for (x, px) in row.iter_mut().enumerate() {
                let mut sum = Vec3::ZERO;
                for s in 0..spp {
                    let [jx, jy] = if spp == 1 {
                        [0.5, 0.5]
                    } else {
                        sampler.start_pixel_sample((y * w + x) as u64, s as u64);
                        sampler.get_2d()
                    };
                    let ray = camera.generate_ray(x as f32 + jx, y as f32 + jy);
                    sum += match scene.intersect(&ray) {
                        Some(hit) => albedo.base_colour(scene, &scene.interaction(&ray, &hit)),
                        None => background.map_or(Vec3::ZERO, |l| l.sky.radiance(ray.dir)),
                    };
                }
                *px = sum / spp as f32;
            }
        });
    film
}
