//! Image comparison: PSNR, SSIM, mean absolute error and a false-colour difference image.
//!
//! All metrics are computed on *display* values: 8-bit PNG/JPEG channels as stored (sRGB,
//! scaled to `[0, 1]`), and EXR radiance clamped to `[0, 1]` then sRGB-encoded, so a PNG and an
//! EXR of the same render compare as equal up to quantisation.
//!
//! - PSNR = `10 log10(1 / MSE)` over all RGB channels (peak 1); infinite for identical images.
//! - SSIM: the standard one of Wang et al. 2004 (`ssim` module: 11×11 Gaussian window,
//!   σ = 1.5, `K1 = 0.01`, `K2 = 0.03`) on Rec. 601 luma of the display values; undefined
//!   (NaN) for an image under 11 pixels in a side.
//! - MAE: mean `|A − B|` over all channels, in `[0, 1]` units.
//! - Difference image: per-pixel mean `|A − B|` mapped through viridis (dark blue = 0, yellow =
//!   the scale), the scale being the largest difference in the image or a fixed `max`.

use std::path::Path;

use glam::Vec3;

use crate::error::{Result, ViewError};
use crate::film::Film;
use crate::ssim;
use crate::texture::linear_to_srgb;

/// An RGB image of display values in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct DisplayImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels, row 0 at the top.
    pub pixels: Vec<[f32; 3]>,
}

impl DisplayImage {
    /// An 8-bit image's display values, as stored (sRGB, scaled to `[0, 1]`).
    pub fn from_rgb8(img: &image::RgbImage) -> Self {
        DisplayImage {
            width: img.width(),
            height: img.height(),
            pixels: img
                .pixels()
                .map(|p| p.0.map(|c| c as f32 / 255.0))
                .collect(),
        }
    }

    /// Clamp and sRGB-encode linear radiance.
    pub fn from_linear(film: &Film) -> Self {
        DisplayImage {
            width: film.width,
            height: film.height,
            pixels: film
                .pixels
                .iter()
                .map(|c| c.to_array().map(|v| linear_to_srgb(v.clamp(0.0, 1.0))))
                .collect(),
        }
    }
}

/// Read an EXR's first RGB(A) layer as linear radiance.
pub fn load_linear(path: &Path) -> Result<Film> {
    use exr::prelude::*;
    let err = |e: exr::error::Error| match e {
        exr::error::Error::Io(io) => ViewError::io(path, io),
        // The exr crate's words for "no layer has R, G and B".
        exr::error::Error::Invalid(m) if m.contains("no layer in the image matched") => {
            ViewError::Exr {
                path: path.to_path_buf(),
                message: "no layer has the R, G and B channels a comparison needs".into(),
            }
        }
        e => ViewError::Exr {
            path: path.to_path_buf(),
            message: e.to_string(),
        },
    };
    // Only a regular file of bounded size (a FIFO would block, `/dev/zero` never end).
    let bytes = sdf_io::read_file("image", path, sdf_io::limits::IMAGE)?;
    // The header alone can claim 60000² pixels: check the size before the film is allocated.
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes), false)
        .map_err(err)?;
    for header in &meta.headers {
        let size = header.layer_size;
        if size.area() as u64 > crate::film::MAX_PIXELS {
            return Err(ViewError::Exr {
                path: path.to_path_buf(),
                message: format!(
                    "{}×{} pixels is too large (at most {} in all)",
                    size.width(),
                    size.height(),
                    crate::film::MAX_PIXELS
                ),
            });
        }
    }
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |res, _| Film::new(res.width() as u32, res.height() as u32),
            |film: &mut Film, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                let w = film.width as usize;
                film.pixels[pos.y() * w + pos.x()] = Vec3::new(r, g, b);
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(err)?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Load PNG/JPEG (display values) or EXR (linear, converted to display values).
pub fn load_display(path: &Path) -> Result<DisplayImage> {
    if !path.exists() {
        return Err(ViewError::NotFound(path.to_path_buf()));
    }
    let is_exr = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        return Ok(DisplayImage::from_linear(&load_linear(path)?));
    }
    let bytes = sdf_io::read_file("image", path, sdf_io::limits::IMAGE)?;
    let img = sdf_io::decode_image(&bytes, None).map_err(|reason| ViewError::Image {
        path: path.into(),
        reason,
    })?;
    Ok(match img {
        image::DynamicImage::ImageRgb8(_) | image::DynamicImage::ImageRgba8(_) => {
            DisplayImage::from_rgb8(&img.to_rgb8())
        }
        other => {
            let f = other.to_rgb32f();
            DisplayImage {
                width: f.width(),
                height: f.height(),
                pixels: f.pixels().map(|p| p.0).collect(),
            }
        }
    })
}

/// Comparison results.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Peak signal-to-noise ratio in dB (infinite when identical).
    pub psnr: f64,
    /// Mean SSIM of the luma (the `ssim` module), 1 when identical; NaN for images under
    /// [`crate::ssim::WINDOW`] pixels in a side.
    pub ssim: f64,
    /// Mean absolute error, `[0, 1]` units.
    pub mae: f64,
    /// Largest per-channel absolute difference.
    pub max_abs: f64,
}

impl std::fmt::Display for Metrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "PSNR {:.2} dB  SSIM {:.5}  MAE {:.5}  max {:.4}",
            self.psnr, self.ssim, self.mae, self.max_abs
        )
    }
}

/// Compare two images of equal size.
pub fn compare(a: &DisplayImage, b: &DisplayImage) -> Result<Metrics> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(ViewError::SizeMismatch(
            a.width, a.height, b.width, b.height,
        ));
    }
    if a.pixels.is_empty() {
        return Err(ViewError::Invalid("empty images".into()));
    }
    let (mut se, mut ae, mut max_abs) = (0f64, 0f64, 0f64);
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let d = (p[c] - q[c]).abs() as f64;
            se += d * d;
            ae += d;
            max_abs = max_abs.max(d);
        }
    }
    let n = (a.pixels.len() * 3) as f64;
    let mse = se / n;
    let psnr = if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (1.0 / mse).log10()
    };
    let luma = |i: &DisplayImage| -> Vec<f64> { i.pixels.iter().map(|&p| ssim::luma(p)).collect() };
    let (w, h) = (a.width as usize, a.height as usize);
    let ssim = ssim::mean_ssim(&luma(a), &luma(b), w, h).unwrap_or(f64::NAN);
    Ok(Metrics {
        psnr,
        ssim,
        mae: ae / n,
        max_abs,
    })
}

/// Load and compare two files.
pub fn compare_files(a: &Path, b: &Path) -> Result<Metrics> {
    let ia = load_display(a)?;
    let ib = load_display(b)?;
    compare(&ia, &ib)
}

/// Viridis colour map (polynomial fit), `t` in `[0, 1]`, returns display RGB.
pub fn viridis(t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    let c = [
        Vec3::new(0.277_727_33, 0.005_407_344_5, 0.334_099_8),
        Vec3::new(0.105_093_04, 1.404_613_5, 1.384_590_2),
        Vec3::new(-0.330_861_83, 0.214_847_56, 0.095_095_16),
        Vec3::new(-4.634_230_5, -5.799_101, -19.332_441),
        Vec3::new(6.228_27, 14.179_933, 56.690_55),
        Vec3::new(4.776_385, -13.745_145, -65.353_03),
        Vec3::new(-5.435_456, 4.645_852_6, 26.312_435),
    ];
    let v = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * (c[5] + t * c[6])))));
    v.clamp(Vec3::ZERO, Vec3::ONE).to_array()
}

/// False-colour map of per-pixel mean `|A − B|`; returns the image and the scale used.
pub fn diff_image(
    a: &DisplayImage,
    b: &DisplayImage,
    max: Option<f32>,
) -> Result<(image::RgbImage, f32)> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(ViewError::SizeMismatch(
            a.width, a.height, b.width, b.height,
        ));
    }
    let d: Vec<f32> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| ((p[0] - q[0]).abs() + (p[1] - q[1]).abs() + (p[2] - q[2]).abs()) / 3.0)
        .collect();
    let scale = max.unwrap_or_else(|| d.iter().copied().fold(0.0, f32::max));
    let img = image::RgbImage::from_fn(a.width, a.height, |x, y| {
        let v = d[(y * a.width + x) as usize];
        let t = if scale > 0.0 { v / scale } else { 0.0 };
        image::Rgb(viridis(t).map(|c| (c * 255.0).round() as u8))
    });
    Ok((img, scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> DisplayImage {
        DisplayImage {
            width: w,
            height: h,
            pixels: (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    [x / w as f32, y / h as f32, 0.5]
                })
                .collect(),
        }
    }

    #[test]
    fn identical_images() {
        let a = gradient(32, 24);
        let m = compare(&a, &a).unwrap();
        assert!(m.psnr.is_infinite());
        assert!((m.ssim - 1.0).abs() < 1e-12);
        assert_eq!(m.mae, 0.0);
    }

    #[test]
    fn known_error_gives_known_psnr() {
        // A constant offset of 0.1 on every channel: MSE 0.01 → PSNR exactly 20 dB.
        let a = gradient(32, 32);
        let mut b = a.clone();
        for p in &mut b.pixels {
            p[2] += 0.1;
        }
        let m = compare(&a, &b).unwrap();
        assert!(
            (m.psnr - 10.0 * (1.0 / (0.01 / 3.0f64)).log10()).abs() < 1e-3,
            "{m}"
        );
        // ±e alternating on all channels: MSE = e².
        let e = 0.05f32;
        let mut c = a.clone();
        for (i, p) in c.pixels.iter_mut().enumerate() {
            let s = if i % 2 == 0 { e } else { -e };
            *p = [p[0] + s, p[1] + s, p[2] + s];
        }
        let m = compare(&a, &c).unwrap();
        assert!(
            (m.psnr - 20.0 * (1.0 / e as f64).log10()).abs() < 1e-3,
            "{m}"
        );
        assert!((m.mae - e as f64).abs() < 1e-6);
        assert!(m.ssim < 1.0 && m.ssim > 0.3, "{m}");
        // Under the 11×11 window SSIM is undefined, the rest still measured.
        let small = gradient(10, 32);
        let m = compare(&small, &small).unwrap();
        assert!(m.ssim.is_nan() && m.psnr.is_infinite());
    }

    #[test]
    fn size_mismatch_and_diff() {
        let a = gradient(8, 8);
        assert!(matches!(
            compare(&a, &gradient(8, 9)),
            Err(ViewError::SizeMismatch(8, 8, 8, 9))
        ));
        let mut b = a.clone();
        b.pixels[0] = [1.0, 1.0, 1.0];
        let (img, scale) = diff_image(&a, &b, None).unwrap();
        assert!(scale > 0.0);
        let hot = img.get_pixel(0, 0).0;
        let cold = img.get_pixel(5, 5).0;
        assert!(hot[1] > 200 && cold[2] > cold[0], "{hot:?} {cold:?}");
    }
}
