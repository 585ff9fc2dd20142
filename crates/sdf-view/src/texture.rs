//! Textures: linear-light texel storage, glTF wrap modes, bilinear filtering.
//!
//! Colour texels are decoded from sRGB to linear *before* filtering: filtering encoded values
//! darkens edges between contrasting texels, which would show up as error against the reference.
//! UVs follow glTF: `v` points down, texel row 0 is at `v = 0` (OBJ `v` is flipped on load).

use std::path::Path;
use std::sync::Arc;

use glam::{Vec2, Vec4};

use crate::error::{Result, ViewError};

/// The sRGB transfer functions are sdf-core's, the bake's own (one copy in the workspace);
/// re-exported here, where the viewer decodes texels. `linear_to_srgb` clamps to `[0, 1]`,
/// which the viewer's callers (tone map, comparison) have done already.
pub use sdf_core::{linear_to_srgb, srgb_to_linear};

/// How texel values are stored in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ColourSpace {
    /// Base colour: sRGB-encoded RGB, linear alpha.
    Srgb,
    /// Data textures (metallic-roughness): used as stored.
    Linear,
}

/// A decoded image, linear RGBA `f32`, row-major, row 0 at the top.
#[derive(Clone, Debug)]
pub struct Image {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// `width * height` texels.
    pub texels: Vec<Vec4>,
}

impl Image {
    /// Decode 8-bit RGBA with the given colour space (lookup table: 256 entries, exact).
    pub fn from_rgba8(width: u32, height: u32, data: &[u8], space: ColourSpace) -> Self {
        let lut: Vec<f32> = (0..256)
            .map(|i| {
                let c = i as f32 / 255.0;
                match space {
                    ColourSpace::Srgb => srgb_to_linear(c),
                    ColourSpace::Linear => c,
                }
            })
            .collect();
        let texels = data
            .chunks_exact(4)
            .map(|p| {
                Vec4::new(
                    lut[p[0] as usize],
                    lut[p[1] as usize],
                    lut[p[2] as usize],
                    p[3] as f32 / 255.0,
                )
            })
            .collect();
        Image {
            width,
            height,
            texels,
        }
    }

    /// Decode any `image` crate image; 8-bit data goes through the exact LUT path, 16-bit and
    /// float data through `f32` (float images are assumed linear already).
    pub fn from_dynamic(img: &image::DynamicImage, space: ColourSpace) -> Self {
        use image::DynamicImage as D;
        match img {
            D::ImageRgb32F(_) | D::ImageRgba32F(_) => {
                let rgba = img.to_rgba32f();
                Image {
                    width: rgba.width(),
                    height: rgba.height(),
                    texels: rgba.pixels().map(|p| Vec4::from_array(p.0)).collect(),
                }
            }
            D::ImageLuma16(_) | D::ImageLumaA16(_) | D::ImageRgb16(_) | D::ImageRgba16(_) => {
                let rgba = img.to_rgba32f();
                let f = |c: f32| match space {
                    ColourSpace::Srgb => srgb_to_linear(c),
                    ColourSpace::Linear => c,
                };
                Image {
                    width: rgba.width(),
                    height: rgba.height(),
                    texels: rgba
                        .pixels()
                        .map(|p| Vec4::new(f(p.0[0]), f(p.0[1]), f(p.0[2]), p.0[3]))
                        .collect(),
                }
            }
            _ => {
                let rgba = img.to_rgba8();
                Image::from_rgba8(rgba.width(), rgba.height(), rgba.as_raw(), space)
            }
        }
    }

    /// Load a texture file (PNG, JPEG, HDR), within [`sdf_io::decode_image`]'s limits.
    pub fn load(path: &Path, space: ColourSpace) -> Result<Self> {
        let bytes = sdf_io::read_file("image", path, sdf_io::limits::IMAGE)?;
        let img = sdf_io::decode_image(&bytes, None).map_err(|reason| ViewError::Image {
            path: path.into(),
            reason,
        })?;
        let out = Image::from_dynamic(&img, space);
        if out.width == 0 || out.height == 0 {
            return Err(ViewError::Invalid(format!(
                "{}: empty image",
                path.display()
            )));
        }
        Ok(out)
    }

    /// The texel at column `x`, row `y`.
    #[inline]
    pub fn texel(&self, x: u32, y: u32) -> Vec4 {
        self.texels[(y * self.width + x) as usize]
    }
}

/// glTF sampler wrap modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Tile (glTF `REPEAT`).
    #[default]
    Repeat,
    /// Repeat the edge texel.
    ClampToEdge,
    /// Tile, every other copy mirrored.
    MirroredRepeat,
}

impl WrapMode {
    /// Map an integer texel coordinate into `0..n`.
    #[inline]
    pub fn apply(self, i: i64, n: u32) -> u32 {
        let n = n as i64;
        (match self {
            WrapMode::Repeat => i.rem_euclid(n),
            WrapMode::ClampToEdge => i.clamp(0, n - 1),
            WrapMode::MirroredRepeat => {
                let m = i.rem_euclid(2 * n);
                if m >= n { 2 * n - 1 - m } else { m }
            }
        }) as u32
    }
}

/// Magnification filter (glTF `magFilter`); minification uses the same (no mipmaps: a path
/// tracer averages many samples per pixel anyway).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Filter {
    /// The closest texel.
    Nearest,
    /// Bilinear between the four closest texels.
    #[default]
    Linear,
}

/// An image plus its sampler state.
#[derive(Clone, Debug)]
pub struct Texture {
    /// The texels, shared between textures that use one image.
    pub image: Arc<Image>,
    /// Wrap along `u`.
    pub wrap_s: WrapMode,
    /// Wrap along `v`.
    pub wrap_t: WrapMode,
    /// Magnification filter.
    pub filter: Filter,
}

impl Texture {
    /// A texture on `image` with glTF's default sampler (repeat, linear).
    pub fn new(image: Arc<Image>) -> Self {
        Texture {
            image,
            wrap_s: WrapMode::Repeat,
            wrap_t: WrapMode::Repeat,
            filter: Filter::Linear,
        }
    }

    /// Filtered lookup at `uv` (glTF convention). Texel centres sit at `(i + 0.5) / n`.
    #[inline]
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        let img = &*self.image;
        let x = uv.x * img.width as f32 - 0.5;
        let y = uv.y * img.height as f32 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return img.texels[0];
        }
        match self.filter {
            Filter::Nearest => {
                let xi = self.wrap_s.apply((x + 0.5).floor() as i64, img.width);
                let yi = self.wrap_t.apply((y + 0.5).floor() as i64, img.height);
                img.texel(xi, yi)
            }
            Filter::Linear => {
                let x0 = x.floor();
                let y0 = y.floor();
                let fx = x - x0;
                let fy = y - y0;
                let (x0, y0) = (x0 as i64, y0 as i64);
                let xa = self.wrap_s.apply(x0, img.width);
                let xb = self.wrap_s.apply(x0 + 1, img.width);
                let ya = self.wrap_t.apply(y0, img.height);
                let yb = self.wrap_t.apply(y0 + 1, img.height);
                let top = img.texel(xa, ya).lerp(img.texel(xb, ya), fx);
                let bottom = img.texel(xa, yb).lerp(img.texel(xb, yb), fx);
                top.lerp(bottom, fy)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: u32, h: u32, f: impl Fn(u32, u32) -> f32) -> Arc<Image> {
        let texels = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| Vec4::splat(f(x, y)))
            .collect();
        Arc::new(Image {
            width: w,
            height: h,
            texels,
        })
    }

    #[test]
    fn srgb_roundtrip_and_known_values() {
        assert!((srgb_to_linear(0.5) - 0.214_041_14).abs() < 1e-6);
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        for i in 0..=255 {
            let c = i as f32 / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(c)) - c).abs() < 1e-5);
        }
        let im = Image::from_rgba8(1, 1, &[128, 0, 255, 51], ColourSpace::Srgb);
        let t = im.texels[0];
        assert!((t.x - srgb_to_linear(128.0 / 255.0)).abs() < 1e-7);
        assert_eq!(t.y, 0.0);
        assert!((t.z - 1.0).abs() < 1e-6);
        assert!((t.w - 0.2).abs() < 1e-6, "alpha stays linear");
        let lin = Image::from_rgba8(1, 1, &[128, 0, 0, 255], ColourSpace::Linear);
        assert!((lin.texels[0].x - 128.0 / 255.0).abs() < 1e-7);
    }

    #[test]
    fn decode_before_filtering() {
        // Half-way between a black and a white texel is 0.5 linear, not srgb_to_linear(0.5).
        let im = Image::from_rgba8(2, 1, &[0, 0, 0, 255, 255, 255, 255, 255], ColourSpace::Srgb);
        let mut t = Texture::new(Arc::new(im));
        t.wrap_s = WrapMode::ClampToEdge;
        let v = t.sample(Vec2::new(0.5, 0.5));
        assert!((v.x - 0.5).abs() < 1e-6);
    }

    #[test]
    fn wrap_modes() {
        assert_eq!(WrapMode::Repeat.apply(-1, 4), 3);
        assert_eq!(WrapMode::Repeat.apply(5, 4), 1);
        assert_eq!(WrapMode::ClampToEdge.apply(-3, 4), 0);
        assert_eq!(WrapMode::ClampToEdge.apply(9, 4), 3);
        let m: Vec<u32> = (-5..9)
            .map(|i| WrapMode::MirroredRepeat.apply(i, 4))
            .collect();
        assert_eq!(m, vec![3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]);

        // A ramp 0,1,2,3 along x: sample at texel centres beyond the edge.
        let ramp = img(4, 1, |x, _| x as f32);
        let mut t = Texture::new(ramp);
        let at = |t: &Texture, u: f32| t.sample(Vec2::new(u, 0.5)).x;
        // Texel 0 centre and texel 3 centre are exact for all modes.
        assert!((at(&t, 0.125) - 0.0).abs() < 1e-6);
        assert!((at(&t, 0.875) - 3.0).abs() < 1e-6);
        // u = 1.125 → texel index 4: repeat → 0, clamp → 3, mirror → 3.
        assert!((at(&t, 1.125) - 0.0).abs() < 1e-5);
        t.wrap_s = WrapMode::ClampToEdge;
        assert!((at(&t, 1.125) - 3.0).abs() < 1e-5);
        assert!((at(&t, -0.5) - 0.0).abs() < 1e-5);
        t.wrap_s = WrapMode::MirroredRepeat;
        assert!((at(&t, 1.125) - 3.0).abs() < 1e-5);
        assert!((at(&t, 1.375) - 2.0).abs() < 1e-5);
        assert!((at(&t, -0.125) - 0.0).abs() < 1e-5);
        assert!((at(&t, -0.375) - 1.0).abs() < 1e-5);
        // Repeat filters across the seam: halfway between texel 3 and texel 0.
        t.wrap_s = WrapMode::Repeat;
        assert!((at(&t, 1.0) - 1.5).abs() < 1e-5);
        t.wrap_s = WrapMode::ClampToEdge;
        assert!((at(&t, 1.0) - 3.0).abs() < 1e-5);
        t.filter = Filter::Nearest;
        assert!((at(&t, 0.3) - 1.0).abs() < 1e-6);
    }
}
