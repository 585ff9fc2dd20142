//! Lights: a sky (constant, gradient or equirectangular HDR map) seen by escaping rays, and an
//! optional directional sun sampled by next-event estimation.

use std::f32::consts::PI;
use std::path::Path;
use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::camera::direction_from_angles;
use crate::error::Result;
use crate::texture::{ColourSpace, Image, Texture, WrapMode};

/// Radiance arriving from directions that hit nothing.
#[derive(Clone, Debug)]
pub enum Sky {
    /// The same radiance from every direction.
    Constant(Vec3),
    /// Blue-ish zenith to white horizon above, dark ground below, times `scale`.
    Gradient {
        /// Multiplies the gradient.
        scale: f32,
    },
    /// Equirectangular map: `u` = azimuth (centre of the image looks along -Z), `v` = polar angle
    /// from +Y; radiance times `scale`.
    Environment {
        /// The map, linear RGB.
        map: Texture,
        /// Multiplies the map.
        scale: f32,
    },
}

impl Sky {
    /// Load an equirectangular `.hdr` (or any image; 8-bit ones are sRGB-decoded).
    pub fn environment(path: &Path, scale: f32) -> Result<Sky> {
        let image = Image::load(path, ColourSpace::Srgb)?;
        let mut map = Texture::new(Arc::new(image));
        map.wrap_s = WrapMode::Repeat;
        map.wrap_t = WrapMode::ClampToEdge;
        Ok(Sky::Environment { map, scale })
    }

    /// The radiance arriving from direction `dir` (unit, pointing away from the scene).
    #[inline]
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        match self {
            Sky::Constant(c) => *c,
            Sky::Gradient { scale } => {
                let zenith = Vec3::new(0.35, 0.55, 1.0);
                let horizon = Vec3::new(1.0, 1.0, 1.0);
                let ground = Vec3::new(0.25, 0.23, 0.21);
                let y = dir.y.clamp(-1.0, 1.0);
                let c = if y >= 0.0 {
                    horizon.lerp(zenith, y.sqrt())
                } else {
                    horizon.lerp(ground, (-4.0 * y).min(1.0))
                };
                c * *scale
            }
            Sky::Environment { map, scale } => {
                let u = 0.5 + dir.x.atan2(-dir.z) / (2.0 * PI);
                let v = dir.y.clamp(-1.0, 1.0).acos() / PI;
                map.sample(Vec2::new(u, v)).truncate() * *scale
            }
        }
    }
}

/// A distant directional light (delta: only reachable by next-event estimation).
#[derive(Clone, Copy, Debug)]
pub struct Sun {
    /// Unit direction *towards* the sun.
    pub dir: Vec3,
    /// Irradiance on a surface facing the sun (white).
    pub radiance: Vec3,
}

impl Sun {
    /// A sun at the given azimuth and elevation (degrees, as the camera's orbit), white, of the
    /// given irradiance.
    pub fn from_angles(azimuth_deg: f32, elevation_deg: f32, intensity: f32) -> Sun {
        Sun {
            dir: direction_from_angles(azimuth_deg, elevation_deg),
            radiance: Vec3::splat(intensity),
        }
    }
}

/// What lights a scene: a sky and an optional sun.
#[derive(Clone, Debug)]
pub struct Lights {
    /// Radiance from directions that hit nothing.
    pub sky: Sky,
    /// The sun, sampled by next-event estimation.
    pub sun: Option<Sun>,
}

impl Default for Lights {
    fn default() -> Self {
        Lights {
            sky: Sky::Constant(Vec3::ONE),
            sun: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_lookup_orientation() {
        // 4x2 map: top row bright, bottom row dark, columns 0..3 tagged in green.
        let texels = (0..2)
            .flat_map(|y| {
                (0..4).map(move |x| {
                    glam::Vec4::new(if y == 0 { 1.0 } else { 0.0 }, x as f32, 0.0, 1.0)
                })
            })
            .collect();
        let mut map = Texture::new(Arc::new(Image {
            width: 4,
            height: 2,
            texels,
        }));
        map.filter = crate::texture::Filter::Nearest;
        map.wrap_t = WrapMode::ClampToEdge;
        let sky = Sky::Environment { map, scale: 1.0 };
        assert_eq!(sky.radiance(Vec3::Y).x, 1.0);
        assert_eq!(sky.radiance(-Vec3::Y).x, 0.0);
        // -Z is the centre of the map (u = 0.5 → column 2).
        assert_eq!(sky.radiance(Vec3::new(0.0, 0.1, -1.0).normalize()).y, 2.0);
        assert_eq!(sky.radiance(Vec3::new(1.0, 0.1, 0.0).normalize()).y, 3.0);
    }

    #[test]
    fn loads_an_hdr_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("env.hdr");
        // 8x4 map: radiance 4 in the upper half, 0.5 in the lower half.
        let pixels: Vec<image::Rgb<f32>> = (0..32)
            .map(|i| image::Rgb([if i < 16 { 4.0 } else { 0.5 }; 3]))
            .collect();
        let file = std::fs::File::create(&path).unwrap();
        image::codecs::hdr::HdrEncoder::new(file)
            .encode(&pixels, 8, 4)
            .unwrap();
        let sky = Sky::environment(&path, 2.0).unwrap();
        assert!((sky.radiance(Vec3::Y).x - 8.0).abs() < 0.05);
        assert!((sky.radiance(-Vec3::Y).x - 1.0).abs() < 0.01);
        assert!(Sky::environment(&dir.path().join("missing.hdr"), 1.0).is_err());
    }
}
