//! Colours and colour splines (thesis §4.6): how a region's colour varies with its field.

use crate::error::{Error, Result};
use crate::geom::smoothstep;
use crate::material::Material;

/// Linear-light RGB.
pub type Rgb = [f32; 3];

/// sRGB transfer function, linear → encoded, for one channel in `[0, 1]`.
#[inline]
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Linear `[0, 1]` → 8-bit sRGB through a 4096-entry table (exact to the rounding of the
/// table's resolution; far cheaper than `powf` per channel).
#[inline]
pub fn encode_srgb8(x: f32) -> u8 {
    // Through i32 the (saturating, NaN to 0) conversion is a few instructions cheaper than
    // straight to usize; the value is in 0.5..=4095.5 (or NaN) anyway, so the mask changes
    // nothing but spares the bounds check.
    SRGB8[(x.clamp(0.0, 1.0) * SRGB_STEPS as f32 + 0.5) as i32 as usize & SRGB_STEPS]
}

const SRGB_STEPS: usize = 4095;

/// [`encode_srgb8`]'s table, `(linear_to_srgb(i / 4095) · 255 + 0.5) as u8`, computed at
/// compile time (no initialisation check per pixel; a test compares it with
/// [`linear_to_srgb`]).
static SRGB8: [u8; SRGB_STEPS + 1] = {
    let mut table = [0u8; SRGB_STEPS + 1];
    let mut i = 0;
    while i <= SRGB_STEPS {
        // The steps of `linear_to_srgb` in f32, with `powf` as a correctly rounded power.
        let x = i as f32 / SRGB_STEPS as f32;
        let s = if x <= 0.003_130_8 {
            12.92 * x
        } else {
            1.055 * const_pow(x, 1.0 / 2.4) - 0.055
        };
        table[i] = (s * 255.0 + 0.5) as u8;
        i += 1;
    }
    table
};

/// `x^y` for `x` in `(0, 1]` and small `y`, in f64 (about 1e-16 relative), rounded to f32:
/// `exp(y ln x)` with `ln` from the atanh series and `exp` from its Taylor series.
const fn const_pow(x: f32, y: f32) -> f32 {
    let ln2 = std::f64::consts::LN_2;
    // x = m·2^e with m in [1, 2), then m in [√½, √2).
    let bits = (x as f64).to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2·atanh(s), s = (m − 1)/(m + 1), |s| < 0.18.
    let s = (m - 1.0) / (m + 1.0);
    let (s2, mut p, mut ln_m, mut k) = (s * s, s, 0.0, 1.0);
    while k < 40.0 {
        ln_m += p / k;
        p *= s2;
        k += 2.0;
    }
    let z = y as f64 * (e as f64 * ln2 + 2.0 * ln_m);
    // exp z = 2^n·exp r, r = z − n ln 2 in (−ln 2, ln 2).
    let n = (z / ln2) as i64;
    let r = z - n as f64 * ln2;
    let (mut term, mut sum, mut k) = (1.0f64, 1.0f64, 1.0f64);
    while k < 30.0 {
        term *= r / k;
        sum += term;
        k += 1.0;
    }
    (sum * f64::from_bits(((n + 1023) as u64) << 52)) as f32
}

/// sRGB transfer function, encoded → linear.
#[inline]
pub fn srgb_to_linear(x: f32) -> f32 {
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Parses `#rrggbb` (sRGB) into linear RGB.
///
/// ```
/// let c = sdf_core::parse_hex_colour("#ffffff")?;
/// assert_eq!(c, [1.0, 1.0, 1.0]);
/// # Ok::<(), sdf_core::Error>(())
/// ```
pub fn parse_hex_colour(s: &str) -> Result<Rgb> {
    let hex = s.strip_prefix('#').unwrap_or(s);
    let bad = || Error::param("colour", format!("`{s}` is not a #rrggbb colour"));
    if hex.len() != 6 || !hex.is_ascii() {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (i, c) in out.iter_mut().enumerate() {
        let v = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        *c = srgb_to_linear(v as f32 / 255.0);
    }
    Ok(out)
}

/// A colour change along the region field: from `at` outward (larger `dN`) the colour becomes
/// `colour`, over a smooth transition of width `soft` (0 = hard edge).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Band {
    /// Field value where the change is centred (negative = inside the region).
    pub at: f32,
    /// Colour beyond `at`.
    pub colour: Rgb,
    /// Transition width; 0 for a hard step.
    pub soft: f32,
}

/// How the regions of one label are coloured: a fill and optional bands along `dN`
/// (an outline is a band at a small negative `at`).
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    /// Colour deep inside the region.
    pub fill: Rgb,
    /// Changes with distance to the region's boundary, in increasing `at`.
    pub bands: Vec<Band>,
    /// Random brightness variation per label, as a fraction (0 = none).
    pub variation: f32,
    /// Extra offset `K` for this style's regions, added to the texture's offset.
    pub offset: f32,
    /// Height, roughness and metallic of the style's regions (default: flat, matte).
    pub material: Material,
}

impl Style {
    /// A plain style of one colour.
    pub fn solid(fill: Rgb) -> Style {
        Style {
            fill,
            bands: Vec::new(),
            variation: 0.0,
            offset: 0.0,
            material: Material::default(),
        }
    }

    /// The colour at field value `dn` for a region carrying `label` (`seed` varies the tint).
    #[inline]
    pub fn colour(&self, dn: f32, label: u32, seed: u64) -> Rgb {
        let mut c = self.fill;
        if self.variation != 0.0 {
            let k = 1.0 + self.variation * (2.0 * hash_unit(label as u64, seed) - 1.0);
            c = [c[0] * k, c[1] * k, c[2] * k];
        }
        for band in &self.bands {
            let t = if band.soft > 0.0 {
                smoothstep((dn - band.at) / band.soft + 0.5)
            } else if dn >= band.at {
                1.0
            } else {
                0.0
            };
            if t > 0.0 {
                for (ci, bi) in c.iter_mut().zip(band.colour) {
                    *ci += (bi - *ci) * t;
                }
            }
        }
        c
    }
}

impl Style {
    /// [`Style::colour`] at `N` field values at once, channel-major: the same arithmetic per
    /// value, laid out so that the lanes run in SIMD.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    pub fn colour_lanes<const N: usize>(
        &self,
        dn: &[f32; N],
        label: u32,
        seed: u64,
    ) -> [[f32; N]; 3] {
        self.band_lanes(self.tint(label, seed), dn)
    }

    /// The fill of a region carrying `label`, varied by `seed` (the colour before bands).
    #[inline]
    pub fn tint(&self, label: u32, seed: u64) -> Rgb {
        let mut c = self.fill;
        if self.variation != 0.0 {
            let k = 1.0 + self.variation * (2.0 * hash_unit(label as u64, seed) - 1.0);
            c = [c[0] * k, c[1] * k, c[2] * k];
        }
        c
    }

    /// The bands applied to the tint `c` at `N` field values, channel-major (the second half
    /// of [`Style::colour_lanes`]).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    pub fn band_lanes<const N: usize>(&self, c: Rgb, dn: &[f32; N]) -> [[f32; N]; 3] {
        let mut out = [[0.0f32; N]; 3];
        for i in 0..3 {
            out[i] = [c[i]; N];
        }
        for band in &self.bands {
            let mut t = [0.0f32; N];
            for l in 0..N {
                t[l] = if band.soft > 0.0 {
                    smoothstep((dn[l] - band.at) / band.soft + 0.5)
                } else if dn[l] >= band.at {
                    1.0
                } else {
                    0.0
                };
            }
            for (ci, bi) in out.iter_mut().zip(band.colour) {
                for l in 0..N {
                    ci[l] = if t[l] > 0.0 {
                        ci[l] + (bi - ci[l]) * t[l]
                    } else {
                        ci[l]
                    };
                }
            }
        }
        out
    }
}

/// A deterministic hash of `(x, seed)` to `[0, 1)` (SplitMix64 finaliser).
#[inline]
pub fn hash_unit(x: u64, seed: u64) -> f32 {
    let mut z = x
        .wrapping_add(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip() {
        for i in 0..=255 {
            let x = i as f32 / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(x)) - x).abs() < 1e-5);
        }
    }

    #[test]
    fn srgb8_table_matches_the_transfer_function() {
        for (i, &v) in SRGB8.iter().enumerate() {
            let x = i as f32 / SRGB_STEPS as f32;
            assert_eq!(v, (linear_to_srgb(x) * 255.0 + 0.5) as u8, "entry {i}");
        }
    }

    #[test]
    fn bands_hard_and_soft() {
        let mut s = Style::solid([1.0, 0.0, 0.0]);
        s.bands.push(Band {
            at: -0.1,
            colour: [0.0, 0.0, 1.0],
            soft: 0.0,
        });
        assert_eq!(s.colour(-0.2, 0, 0), [1.0, 0.0, 0.0]);
        assert_eq!(s.colour(-0.05, 0, 0), [0.0, 0.0, 1.0]);
        s.bands[0].soft = 0.02;
        let mid = s.colour(-0.1, 0, 0);
        assert!((mid[0] - 0.5).abs() < 1e-6 && (mid[2] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn bad_colours_are_errors() {
        assert!(parse_hex_colour("#12345").is_err());
        assert!(parse_hex_colour("#zzzzzz").is_err());
        assert!(parse_hex_colour("#00ff00").is_ok());
    }
}
