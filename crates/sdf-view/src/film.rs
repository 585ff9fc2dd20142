//! Film: a linear-radiance framebuffer and its output (PNG with a tone map, or linear EXR).
//!
//! Files are written atomically: into a temporary file in the target directory, then renamed,
//! so a crash or a concurrent reader never sees half an image.

use std::path::Path;

use glam::Vec3;

use crate::error::{Result, ViewError};
use crate::texture::linear_to_srgb;

/// Display transform for 8-bit output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Tonemap {
    /// Clamp to `[0, 1]` then sRGB-encode: what comparisons of albedo-like images want.
    #[default]
    Clamp,
    /// Narkowicz's fit of the ACES filmic curve, then sRGB.
    Aces,
}

impl std::str::FromStr for Tonemap {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "clamp" => Ok(Tonemap::Clamp),
            "aces" => Ok(Tonemap::Aces),
            _ => Err(format!("unknown tone map {s:?} (clamp or aces)")),
        }
    }
}

impl Tonemap {
    /// Maps a linear value into the displayable `[0, 1]`.
    #[inline]
    pub fn apply(self, c: f32) -> f32 {
        let c = c.max(0.0);
        match self {
            Tonemap::Clamp => c.min(1.0),
            Tonemap::Aces => {
                ((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14)).clamp(0.0, 1.0)
            }
        }
    }
}

/// Linear RGB pixels, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` linear RGB values.
    pub pixels: Vec<Vec3>,
    /// Samples dropped because they were NaN or infinite (should stay 0).
    pub non_finite_samples: u64,
}

/// Most pixels an image may have: a film holds several floats per pixel, so beyond 2²⁶
/// (8192²) it outgrows memory long before a render would finish.
pub const MAX_PIXELS: u64 = 1 << 26;

impl Film {
    /// A black film.
    pub fn new(width: u32, height: u32) -> Film {
        Film {
            width,
            height,
            pixels: vec![Vec3::ZERO; width as usize * height as usize],
            non_finite_samples: 0,
        }
    }

    /// The pixel at column `x`, row `y`.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// 8-bit sRGB after `exposure` (a multiplier) and the tone map.
    pub fn to_rgb8(&self, tonemap: Tonemap, exposure: f32) -> image::RgbImage {
        let mut out = image::RgbImage::new(self.width, self.height);
        for (o, p) in out.pixels_mut().zip(&self.pixels) {
            let c = *p * exposure;
            let q = |v: f32| (linear_to_srgb(tonemap.apply(v)) * 255.0).round() as u8;
            o.0 = [q(c.x), q(c.y), q(c.z)];
        }
        out
    }

    /// Writes by extension into the run's output set: `.png` (8-bit sRGB) or `.exr` (linear
    /// `f32`, exposure applied, no tone map).
    pub fn write(
        &self,
        set: &mut sdf_io::OutputSet,
        path: &Path,
        tonemap: Tonemap,
        exposure: f32,
    ) -> Result<()> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "png" => {
                let img = self.to_rgb8(tonemap, exposure);
                set.write(path, |w| img.write_to(w, image::ImageFormat::Png))?;
            }
            "exr" => {
                use exr::prelude::*;
                let w = self.width as usize;
                let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
                    let c = self.pixels[p.y() * w + p.x()] * exposure;
                    (c.x, c.y, c.z)
                });
                let image = Image::from_channels((w, self.height as usize), channels);
                set.write(path, |out| image.write().to_buffered(out))?;
            }
            _ => {
                return Err(ViewError::Invalid(format!(
                    "{}: output must end in .png or .exr",
                    path.display()
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tonemaps() {
        assert_eq!(Tonemap::Clamp.apply(2.0), 1.0);
        assert_eq!(Tonemap::Clamp.apply(-1.0), 0.0);
        assert!(Tonemap::Aces.apply(0.18) > 0.2 && Tonemap::Aces.apply(0.18) < 0.3);
        assert!(Tonemap::Aces.apply(100.0) <= 1.0);
        let mut f = Film::new(2, 1);
        f.pixels[0] = Vec3::splat(0.5);
        let img = f.to_rgb8(Tonemap::Clamp, 1.0);
        assert_eq!(img.get_pixel(0, 0).0, [188, 188, 188]);
        assert_eq!(img.get_pixel(1, 0).0, [0, 0, 0]);
    }

    #[test]
    fn writes_png_and_exr_atomically() {
        let dir = tempfile::tempdir().unwrap();
        let mut f = Film::new(3, 2);
        f.pixels[4] = Vec3::new(2.0, 0.25, 0.0);
        let png = dir.path().join("a.png");
        let exr = dir.path().join("a.exr");
        let mut set = sdf_io::OutputSet::new("sdf-view");
        f.write(&mut set, &png, Tonemap::Clamp, 1.0).unwrap();
        f.write(&mut set, &exr, Tonemap::Clamp, 1.0).unwrap();
        let bmp = dir.path().join("a.bmp");
        assert!(f.write(&mut set, &bmp, Tonemap::Clamp, 1.0).is_err());
        set.commit().unwrap();
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names.len(), 2, "no temporary files left: {names:?}");
        let back = crate::compare::load_linear(&exr).unwrap();
        assert_eq!(back.get(1, 1), Vec3::new(2.0, 0.25, 0.0));
    }
}
