//! Scalar maps over the texture domain, `[0,1]`-valued: density maps, label images and
//! cluster-size images (thesis §5.6), procedural or loaded from a grayscale file.

use crate::error::{Error, Result, finite, in_range};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How a scalar map is described in a preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, strum::VariantNames)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
#[strum(serialize_all = "kebab-case")]
pub enum MapSpec {
    /// The same value everywhere.
    Constant {
        /// The value.
        value: f32,
    },
    /// Linear ramp: 0 at `from`, 1 at `to`.
    Gradient {
        /// Where the ramp is 0 (unit-square coordinates).
        from: [f32; 2],
        /// Where the ramp is 1.
        to: [f32; 2],
    },
    /// 1 at `centre`, falling linearly to 0 at `radius`.
    Radial {
        /// Where the map is 1 (unit-square coordinates).
        centre: [f32; 2],
        /// Distance at which it reaches 0.
        radius: f32,
    },
    /// Smooth value noise with `scale` cells across the unit square (tiles when whole).
    Noise {
        /// Noise cells across the unit square.
        scale: f32,
    },
    /// A procedural maze: 1 on corridors, 0 on walls, `cells` corridors across.
    Maze {
        /// Corridors across the unit square.
        cells: u32,
    },
    /// A grayscale image file, stretched over the unit square (wraps); `invert` flips it.
    Image {
        /// The image, relative to the preset's folder.
        path: PathBuf,
        /// Use `1 - value`.
        #[serde(default)]
        invert: bool,
    },
}

/// A loaded scalar map, ready to sample.
#[derive(Clone, Debug)]
pub enum ScalarMap {
    /// Constant value.
    Constant(f32),
    /// Linear ramp.
    Gradient {
        /// Where the ramp is 0.
        from: Vec2,
        /// Where the ramp is 1.
        to: Vec2,
    },
    /// Radial falloff.
    Radial {
        /// Where the map is 1.
        centre: Vec2,
        /// Distance at which it reaches 0.
        radius: f32,
    },
    /// A grid of values, sampled with wrap-around: bilinear (`smooth`: smoothstep-weighted)
    /// or nearest.
    Grid {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// `width * height` values, row by row.
        values: Vec<f32>,
        /// Smoothstep-weighted bilinear interpolation (C1 across cells) instead of plain.
        smooth: bool,
        /// Nearest value, no interpolation.
        nearest: bool,
    },
}

/// Largest coordinate of a gradient's or radial map's points, in units of the unit square:
/// far beyond the texture, and small enough that squared distances stay finite in f32 (a
/// gradient from −1e30 to 1e30 would divide infinity by infinity, and a NaN density map
/// makes the Poisson sampler place NaN points forever).
pub const MAX_MAP_COORDINATE: f32 = 1000.0;

impl MapSpec {
    /// Checks the parameters, naming each as `key.field` (`key` is where the map sits in the
    /// preset, e.g. `points.density`; empty: the field alone).
    pub fn validate(&self, key: &str) -> Result<()> {
        let name = |field: &str| {
            if key.is_empty() {
                field.to_string()
            } else {
                format!("{key}.{field}")
            }
        };
        let point = |field: &str, p: &[f32; 2]| -> Result<()> {
            for (i, &c) in p.iter().enumerate() {
                let m = MAX_MAP_COORDINATE;
                in_range(&format!("{}.{i}", name(field)), c, -m, m)?;
            }
            Ok(())
        };
        match self {
            MapSpec::Constant { value } => {
                finite(&name("value"), *value)?;
            }
            MapSpec::Gradient { from, to } => {
                point("from", from)?;
                point("to", to)?;
            }
            MapSpec::Radial { centre, radius } => {
                point("centre", centre)?;
                // Finite by now, so the comparison decides.
                if finite(&name("radius"), *radius)? <= 0.0 {
                    return Err(Error::param(&name("radius"), "must be > 0"));
                }
            }
            MapSpec::Noise { scale } => {
                if !(*scale >= 1.0 && *scale <= 1024.0) {
                    return Err(Error::param(&name("scale"), "must be between 1 and 1024"));
                }
            }
            MapSpec::Maze { cells } => {
                if !(2..=512).contains(cells) {
                    return Err(Error::param(&name("cells"), "must be between 2 and 512"));
                }
            }
            MapSpec::Image { .. } => {}
        }
        Ok(())
    }
}

impl ScalarMap {
    /// Loads `spec`; relative image paths are resolved against `base`. `seed` drives noise
    /// and mazes.
    pub fn load(spec: &MapSpec, base: Option<&sdf_io::Folder>, seed: u64) -> Result<ScalarMap> {
        spec.validate("")?;
        Ok(match spec {
            MapSpec::Constant { value } => ScalarMap::Constant(value.clamp(0.0, 1.0)),
            MapSpec::Gradient { from, to } => ScalarMap::Gradient {
                from: Vec2::from(*from),
                to: Vec2::from(*to),
            },
            MapSpec::Radial { centre, radius } => ScalarMap::Radial {
                centre: Vec2::from(*centre),
                radius: *radius,
            },
            MapSpec::Noise { scale } => {
                let n = scale.round() as usize;
                let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 0x006e_6f69_7365);
                ScalarMap::Grid {
                    width: n,
                    height: n,
                    values: (0..n * n).map(|_| rng.random::<f32>()).collect(),
                    smooth: true,
                    nearest: false,
                }
            }
            MapSpec::Maze { cells } => maze(*cells as usize, seed),
            MapSpec::Image { path, invert } => {
                let what = "preset image map";
                let bytes = match (base, path.to_str()) {
                    (Some(folder), Some(reference)) => {
                        folder.read(what, reference, sdf_io::limits::IMAGE)?
                    }
                    _ => sdf_io::read_file(what, path, sdf_io::limits::IMAGE)?,
                };
                let img = sdf_io::decode_image(&bytes, None).map_err(|reason| Error::Image {
                    path: path.clone(),
                    reason,
                })?;
                let g = img.to_luma32f();
                let values = g
                    .pixels()
                    .map(|p| if *invert { 1.0 - p.0[0] } else { p.0[0] })
                    .collect();
                ScalarMap::Grid {
                    width: g.width() as usize,
                    height: g.height() as usize,
                    values,
                    smooth: false,
                    nearest: false,
                }
            }
        })
    }

    /// The value at `p`, in `[0, 1]`.
    pub fn sample(&self, p: Vec2) -> f32 {
        match self {
            ScalarMap::Constant(v) => *v,
            ScalarMap::Gradient { from, to } => {
                let d = *to - *from;
                ((p - *from).dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0)
            }
            ScalarMap::Radial { centre, radius } => {
                (1.0 - (p - *centre).length() / radius).clamp(0.0, 1.0)
            }
            ScalarMap::Grid {
                width,
                height,
                values,
                smooth,
                nearest,
            } => {
                let (w, h) = (*width as i64, *height as i64);
                let at = |x: i64, y: i64| values[(y.rem_euclid(h) * w + x.rem_euclid(w)) as usize];
                let q = Vec2::new(p.x * w as f32 - 0.5, p.y * h as f32 - 0.5);
                if *nearest {
                    return at(q.x.round() as i64, q.y.round() as i64);
                }
                let (x0, y0) = (q.x.floor(), q.y.floor());
                let (mut fx, mut fy) = (q.x - x0, q.y - y0);
                if *smooth {
                    fx = crate::smoothstep(fx);
                    fy = crate::smoothstep(fy);
                }
                let (x0, y0) = (x0 as i64, y0 as i64);
                let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
                let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
                top * (1.0 - fy) + bottom * fy
            }
        }
    }
}

/// A perfect maze on a `cells × cells` torus by randomised depth-first search, rasterised at
/// two texels per cell (corridor + wall), 1 on corridors.
fn maze(cells: usize, seed: u64) -> ScalarMap {
    let n = cells;
    let size = 2 * n;
    let mut values = vec![0.0f32; size * size];
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 0x6d61_7a65);
    let mut visited = vec![false; n * n];
    let mut stack = vec![(0usize, 0usize)];
    visited[0] = true;
    values[0] = 1.0;
    while let Some(&(x, y)) = stack.last() {
        let mut options = [(0i64, 0i64); 4];
        let mut k = 0;
        for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (
                (x as i64 + dx).rem_euclid(n as i64),
                (y as i64 + dy).rem_euclid(n as i64),
            );
            if !visited[ny as usize * n + nx as usize] {
                options[k] = (dx, dy);
                k += 1;
            }
        }
        if k == 0 {
            stack.pop();
            continue;
        }
        let (dx, dy) = options[rng.random_range(0..k)];
        let (nx, ny) = (
            (x as i64 + dx).rem_euclid(n as i64) as usize,
            (y as i64 + dy).rem_euclid(n as i64) as usize,
        );
        // Open the wall texel between the two cells (wrapping on the torus).
        let wx = (2 * x as i64 + dx).rem_euclid(size as i64) as usize;
        let wy = (2 * y as i64 + dy).rem_euclid(size as i64) as usize;
        values[wy * size + wx] = 1.0;
        values[2 * ny * size + 2 * nx] = 1.0;
        visited[ny * n + nx] = true;
        stack.push((nx, ny));
    }
    ScalarMap::Grid {
        width: size,
        height: size,
        values,
        smooth: false,
        nearest: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maze_is_connected_half_open() {
        let ScalarMap::Grid { values, .. } = maze(8, 1) else {
            panic!()
        };
        let open = values.iter().filter(|&&v| v > 0.5).count();
        // 64 cells plus 63 opened walls in a spanning tree.
        assert_eq!(open, 64 + 63);
    }

    #[test]
    fn maps_stay_in_unit_range() {
        let specs = [
            MapSpec::Noise { scale: 4.0 },
            MapSpec::Radial {
                centre: [0.5, 0.5],
                radius: 0.3,
            },
            MapSpec::Gradient {
                from: [0.0, 0.0],
                to: [1.0, 1.0],
            },
            MapSpec::Maze { cells: 5 },
        ];
        for spec in &specs {
            let m = ScalarMap::load(spec, None, 3).unwrap();
            for i in 0..100 {
                let v = m.sample(Vec2::new(i as f32 * 0.0137 - 0.2, i as f32 * 0.021));
                assert!((0.0..=1.0).contains(&v), "{spec:?} {v}");
            }
        }
    }

    #[test]
    fn missing_image_is_an_error() {
        let spec = MapSpec::Image {
            path: "/nonexistent/x.png".into(),
            invert: false,
        };
        assert!(ScalarMap::load(&spec, None, 0).is_err());
    }
}
