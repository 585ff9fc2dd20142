//! Material maps from the field: height, roughness and metallic per style, as profiles
//! along the region field `dN` (the colour bands' counterpart, [`crate::style::Band`]).
//!
//! Every value is a convex combination of the numbers a preset gives (each in `[0, 1]`):
//! bands move a value toward theirs by a quintic smoothstep of `dN`, and regions blend by
//! their smooth weights, so heights stay within `[0, 1]` everywhere and are C1 wherever
//! `dN` is (no band is a hard step). Far inside a region the value is the profile's plateau:
//! finite, whatever `dN` is there.

use crate::style::hash_unit;

/// A change of material along the region field: from `at` outward (larger `dN`) each given
/// value is approached over a smooth transition of width `soft` (always > 0, so that height
/// stays C1). A value left `None` is not changed by the band.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MaterialBand {
    /// Field value where the change is centred (negative = inside the region).
    pub at: f32,
    /// Transition width (> 0).
    pub soft: f32,
    /// Height beyond `at`, in `[0, 1]`.
    pub height: Option<f32>,
    /// Roughness beyond `at`, in `[0, 1]`.
    pub roughness: Option<f32>,
    /// Metallic beyond `at`, in `[0, 1]`.
    pub metallic: Option<f32>,
}

/// Height, roughness and metallic of one style's regions: the values deep inside (the
/// plateau) and bands toward the edge.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Height deep inside, in `[0, 1]` (0 = lowest, 1 = [`MapParams::depth`] above it).
    /// Default 0: flat.
    pub height: f32,
    /// Roughness deep inside, in `[0, 1]`. Default [`Material::DEFAULT_ROUGHNESS`].
    pub roughness: f32,
    /// Metallic deep inside, in `[0, 1]`. Default 0.
    pub metallic: f32,
    /// Random roughness change per label, `± roughness_variation` (the result clamped to
    /// `[0, 1]`). Default 0.
    pub roughness_variation: f32,
    /// Changes with distance to the region's boundary, in increasing `at`.
    pub bands: Vec<MaterialBand>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            height: 0.0,
            roughness: Material::DEFAULT_ROUGHNESS,
            metallic: 0.0,
            roughness_variation: 0.0,
            bands: Vec::new(),
        }
    }
}

/// Seed stream of the roughness variation (apart from the colour's brightness variation).
const STREAM_ROUGHNESS: u64 = 0x726f_7567_686e;

impl Material {
    /// Roughness of a style that names none: a matte dielectric, as sdf-bake's own material.
    pub const DEFAULT_ROUGHNESS: f32 = 0.8;

    /// The plateau values `[height, roughness, metallic]` of a region carrying `label`
    /// (the roughness varied by `seed`).
    #[inline]
    pub fn base(&self, label: u32, seed: u64) -> [f32; 3] {
        let mut r = self.roughness;
        if self.roughness_variation != 0.0 {
            let u = hash_unit(label as u64, seed ^ STREAM_ROUGHNESS);
            r = (r + self.roughness_variation * (2.0 * u - 1.0)).clamp(0.0, 1.0);
        }
        [self.height, r, self.metallic]
    }

    /// `[height, roughness, metallic]` at field value `dn`, from the plateau `base`.
    #[inline]
    pub fn values(&self, base: [f32; 3], dn: f32) -> [f32; 3] {
        self.values_d(base, dn).0
    }

    /// [`Material::values`] and the height's derivative with respect to `dn`.
    #[inline]
    pub fn values_d(&self, base: [f32; 3], dn: f32) -> ([f32; 3], f32) {
        let mut v = base;
        let mut dh = 0.0f32;
        for band in &self.bands {
            let x = (dn - band.at) / band.soft + 0.5;
            if x <= 0.0 {
                continue;
            }
            let (t, dt) = smoothstep_d(x);
            let dt = dt / band.soft;
            if let Some(h) = band.height {
                dh = dh * (1.0 - t) + (h - v[0]) * dt;
                v[0] += (h - v[0]) * t;
            }
            if let Some(r) = band.roughness {
                v[1] += (r - v[1]) * t;
            }
            if let Some(m) = band.metallic {
                v[2] += (m - v[2]) * t;
            }
        }
        (v, dh)
    }

    /// Whether any band changes anything (else the values are the plateau everywhere).
    pub fn has_bands(&self) -> bool {
        !self.bands.is_empty()
    }

    /// The span of `dN − K` over which the relief bands change the height, `(lo, hi)`
    /// exclusive; empty (`lo > hi`) for a material without relief. Outside it the height is
    /// constant along `dN` ([`Material::values_d`]'s derivative is zero).
    pub fn relief_span(&self) -> (f32, f32) {
        self.bands
            .iter()
            .filter(|b| b.height.is_some())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), b| {
                (lo.min(b.at - 0.5 * b.soft), hi.max(b.at + 0.5 * b.soft))
            })
    }

    /// Whether height varies anywhere in the region.
    pub fn has_relief(&self) -> bool {
        self.bands.iter().any(|b| b.height.is_some())
    }
}

/// Perlin's quintic smoothstep and its derivative, clamped to `[0, 1]`.
#[inline]
pub(crate) fn smoothstep_d(x: f32) -> (f32, f32) {
    let x = x.clamp(0.0, 1.0);
    let s = x * x * x * (x * (x * 6.0 - 15.0) + 10.0);
    let y = x * (1.0 - x);
    (s, 30.0 * y * y)
}

/// Texture-wide settings of the material maps.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MapParams {
    /// Height of a height of 1, in texture lengths (units of the texture width, or of
    /// `sqrt(area)` on a surface): what normal maps are computed with. Default
    /// [`MapParams::DEFAULT_DEPTH`].
    pub depth: f32,
    /// Blend radius of the maps: they blend over `max(field.blend, blend)`, so that maps stay
    /// smooth where colours meet hard (`field.blend = 0`). Default 0.
    pub blend: f32,
}

impl MapParams {
    /// Default relief depth: 0.2 % of the texture width.
    pub const DEFAULT_DEPTH: f32 = 0.002;
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams {
            depth: MapParams::DEFAULT_DEPTH,
            blend: 0.0,
        }
    }
}

/// The blend of several regions' values with a background (eq. 4.8 for maps): regions
/// weigh `w_i`, the background `b = max(0, 1 − Σw)²`, and the value is
/// `(Σ w_i v_i + b v_bg) / (Σ w_i + b)`: a convex combination (so within the values'
/// bounds), defined where no region claims the point, and C1 (unlike the colour's
/// `max(Σw, 1)` normalisation, whose kink at `Σw = 1` would crease a bump map).
#[inline]
pub(crate) fn blend_values(sum: f32, weight: f32, background: f32) -> f32 {
    let b = (1.0 - weight).max(0.0);
    let b = b * b;
    // Clamped only against rounding: the exact value is a convex combination of values in
    // `[0, 1]`.
    ((sum + b * background) / (weight + b)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raised() -> Material {
        Material {
            height: 1.0,
            roughness: 0.3,
            bands: vec![MaterialBand {
                at: -0.02,
                soft: 0.02,
                height: Some(0.0),
                roughness: Some(0.9),
                metallic: None,
            }],
            ..Material::default()
        }
    }

    #[test]
    fn plateau_deep_inside_and_band_at_the_edge() {
        let m = raised();
        let base = m.base(0, 0);
        assert_eq!(m.values(base, -1.0e17), [1.0, 0.3, 0.0]);
        assert_eq!(m.values(base, -0.02), [0.5, 0.6, 0.0]);
        assert_eq!(m.values(base, 0.0), [0.0, 0.9, 0.0]);
    }

    #[test]
    fn height_derivative_matches_differences() {
        let m = raised();
        let base = m.base(0, 0);
        for i in 0..200 {
            let dn = -0.05 + i as f32 * 0.0004;
            let e = 1e-4;
            let fd = (m.values(base, dn + e)[0] - m.values(base, dn - e)[0]) / (2.0 * e);
            let (_, d) = m.values_d(base, dn);
            assert!((fd - d).abs() < 0.05 * (1.0 + d.abs()), "{dn}: {fd} vs {d}");
        }
    }

    #[test]
    fn variation_stays_in_range() {
        let m = Material {
            roughness: 0.95,
            roughness_variation: 0.2,
            ..Material::default()
        };
        for label in 0..100 {
            let r = m.base(label, 7)[1];
            assert!((0.0..=1.0).contains(&r));
        }
    }

    #[test]
    fn blend_is_convex() {
        assert_eq!(blend_values(0.0, 0.0, 0.4), 0.4);
        assert!((blend_values(0.7, 1.0, 0.4) - 0.7).abs() < 1e-7);
        assert!((blend_values(1.4, 2.0, 0.0) - 0.7).abs() < 1e-7);
    }
}
