//! BSDFs in a local shading frame (`z` = shading normal): Lambertian, and the glTF
//! metallic-roughness model (GGX specular + Lambertian diffuse, Schlick Fresnel,
//! height-correlated Smith visibility).
//!
//! The specular lobe is chosen with a *fixed* probability (0.5), never one derived from the
//! base colour, so a texture change cannot change which lobe a path samples.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::Vec3;

/// Probability of sampling the GGX lobe in [`Bsdf::MetallicRoughness`].
pub const SPECULAR_PROBABILITY: f32 = 0.5;

/// Orthonormal basis around a unit normal (Duff et al. 2017, branchless).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// Tangent.
    pub t: Vec3,
    /// Bitangent.
    pub b: Vec3,
    /// The normal (local +z).
    pub n: Vec3,
}

impl Frame {
    /// The frame around unit normal `n`.
    #[inline]
    pub fn new(n: Vec3) -> Frame {
        let sign = 1f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            t: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            b: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }
    /// `v` in frame coordinates (normal along z), where the BSDFs are written.
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }
    /// A frame-coordinate vector back in world space.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        v.x * self.t + v.y * self.b + v.z * self.n
    }
}

/// Cosine-weighted hemisphere direction (Malley's method via a concentric disk).
#[inline]
pub fn sample_cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let (x, y) = (2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0);
    let (r, phi) = if x == 0.0 && y == 0.0 {
        (0.0, 0.0)
    } else if x.abs() > y.abs() {
        (x, PI / 4.0 * (y / x))
    } else {
        (y, PI / 2.0 - PI / 4.0 * (x / y))
    };
    let (s, c) = phi.sin_cos();
    let (dx, dy) = (r * c, r * s);
    Vec3::new(dx, dy, (1.0 - dx * dx - dy * dy).max(0.0).sqrt())
}

#[derive(Clone, Copy, Debug)]
pub enum Bsdf {
    Lambert {
        albedo: Vec3,
    },
    MetallicRoughness {
        base: Vec3,
        metallic: f32,
        alpha: f32,
    },
}

/// Result of [`Bsdf::sample`]: direction (local) and `f · cos / pdf`.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    pub weight: Vec3,
}

impl Bsdf {
    /// glTF parameters; roughness is clamped so the lobe stays representable in `f32`.
    pub fn metallic_roughness(base: Vec3, metallic: f32, roughness: f32) -> Bsdf {
        let r = roughness.clamp(0.03, 1.0);
        Bsdf::MetallicRoughness {
            base,
            metallic: metallic.clamp(0.0, 1.0),
            alpha: r * r,
        }
    }

    /// `f(wo, wi)` (local directions, both above the surface or zero).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        match *self {
            Bsdf::Lambert { albedo } => albedo * FRAC_1_PI,
            Bsdf::MetallicRoughness {
                base,
                metallic,
                alpha,
            } => {
                let h = (wo + wi).normalize_or_zero();
                if h == Vec3::ZERO {
                    return Vec3::ZERO;
                }
                let f0 = Vec3::splat(0.04).lerp(base, metallic);
                let voh = wo.dot(h).max(0.0);
                let fresnel = f0 + (Vec3::ONE - f0) * (1.0 - voh).powi(5);
                let spec = fresnel * ggx_d(h.z, alpha) * smith_vis(wo.z, wi.z, alpha);
                let diffuse = (Vec3::ONE - fresnel) * base * ((1.0 - metallic) * FRAC_1_PI);
                spec + diffuse
            }
        }
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        match *self {
            Bsdf::Lambert { .. } => wi.z * FRAC_1_PI,
            Bsdf::MetallicRoughness { alpha, .. } => {
                let h = (wo + wi).normalize_or_zero();
                let spec = if h == Vec3::ZERO {
                    0.0
                } else {
                    ggx_d(h.z, alpha) * h.z / (4.0 * wo.dot(h).max(1e-8))
                };
                SPECULAR_PROBABILITY * spec + (1.0 - SPECULAR_PROBABILITY) * wi.z * FRAC_1_PI
            }
        }
    }

    /// Sample `wi` with three uniform numbers (lobe choice + 2D direction).
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: [f32; 2]) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        match *self {
            // Cosine sampling makes the weight exactly the albedo: no division noise.
            Bsdf::Lambert { albedo } => Some(BsdfSample {
                wi: sample_cosine_hemisphere(u),
                weight: albedo,
            }),
            Bsdf::MetallicRoughness { alpha, .. } => {
                let wi = if u_lobe < SPECULAR_PROBABILITY {
                    // D(h)·cos(h) sampling of the half vector, then reflect.
                    let a2 = alpha * alpha;
                    let cos2 = (1.0 - u[0]) / (1.0 + (a2 - 1.0) * u[0]);
                    let cos = cos2.sqrt();
                    let sin = (1.0 - cos2).max(0.0).sqrt();
                    let phi = 2.0 * PI * u[1];
                    let h = Vec3::new(sin * phi.cos(), sin * phi.sin(), cos);
                    2.0 * wo.dot(h) * h - wo
                } else {
                    sample_cosine_hemisphere(u)
                };
                if wi.z <= 0.0 {
                    return None;
                }
                let pdf = self.pdf(wo, wi);
                if pdf <= 0.0 || !pdf.is_finite() {
                    return None;
                }
                Some(BsdfSample {
                    wi,
                    weight: self.eval(wo, wi) * (wi.z / pdf),
                })
            }
        }
    }
}

#[inline]
fn ggx_d(cos_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let d = cos_h * cos_h * (a2 - 1.0) + 1.0;
    a2 / (PI * d * d)
}

/// Height-correlated Smith `G2 / (4 cos_o cos_i)`.
#[inline]
fn smith_vis(cos_o: f32, cos_i: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let go = cos_i * (cos_o * cos_o * (1.0 - a2) + a2).sqrt();
    let gi = cos_o * (cos_i * cos_i * (1.0 - a2) + a2).sqrt();
    0.5 / (go + gi).max(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    #[test]
    fn frame_is_orthonormal() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.3, -0.5, 0.8).normalize(),
        ] {
            let f = Frame::new(n);
            assert!(f.t.dot(f.b).abs() < 1e-6 && f.t.dot(n).abs() < 1e-6);
            assert!(
                (f.to_world(f.to_local(Vec3::new(0.1, 0.2, 0.3))) - Vec3::new(0.1, 0.2, 0.3))
                    .length()
                    < 1e-6
            );
        }
    }

    /// Monte Carlo estimate of the directional albedo with importance sampling vs. uniform
    /// hemisphere sampling: the sampler's weights must agree with eval/pdf.
    #[test]
    fn ggx_sampling_matches_eval() {
        let bsdf = Bsdf::metallic_roughness(Vec3::new(0.9, 0.6, 0.3), 0.5, 0.4);
        let wo = Vec3::new(0.5, 0.0, 0.8).normalize();
        let mut s = Sampler::new(1);
        let n = 400_000;
        let (mut is, mut uni) = (Vec3::ZERO, Vec3::ZERO);
        for i in 0..n {
            s.start_pixel_sample(i, 0);
            let ul = s.get_1d();
            let u = s.get_2d();
            if let Some(bs) = bsdf.sample(wo, ul, u) {
                is += bs.weight;
            }
            // Uniform hemisphere.
            let [a, b] = s.get_2d();
            let z = a;
            let r = (1.0 - z * z).sqrt();
            let wi = Vec3::new(r * (2.0 * PI * b).cos(), r * (2.0 * PI * b).sin(), z);
            uni += bsdf.eval(wo, wi) * wi.z * 2.0 * PI;
        }
        let (is, uni) = (is / n as f32, uni / n as f32);
        assert!((is - uni).abs().max_element() < 0.01, "{is} vs {uni}");
        assert!(is.max_element() <= 1.0);
    }
}
