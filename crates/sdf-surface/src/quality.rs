//! Quality figures of a point distribution on a mesh, relative to a perfect hexagonal packing.

use std::fmt;

use glam::Vec3;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::grid::PointGrid;
use crate::mesh::TriMesh;
use crate::sample::{AreaSampler, hexagonal_spacing, vertex_corners};
use crate::surface::{FACING_CUTOFF, SurfacePoint, position, smooth_normal};

/// Lower bound on [`Quality::relative_radius`] that a good distribution meets.
pub const TARGET_RELATIVE_RADIUS: f32 = 0.75;
/// Upper bound on [`Quality::nn_variation`] that a good distribution meets.
pub const TARGET_NN_VARIATION: f32 = 0.08;
/// Upper bound on [`Quality::coverage`] that a good distribution meets.
pub const TARGET_COVERAGE: f32 = 0.75;

/// Random surface samples per point for the coverage estimate.
const COVERAGE_SAMPLES_PER_POINT: usize = 20;
/// Fixed seed of the coverage samples, so that figures are reproducible.
const COVERAGE_SEED: u64 = 0x5eed_c0de;

/// Quality of `N` points on a surface of area `A`, measured against the hexagonal packing of
/// `N` points on `A`: `r_max = √(A / (2√3 N))` and spacing `d_hex = 2 r_max`.
///
/// Distances are Euclidean. Two points only count as neighbours if they lie in the same
/// component and their triangle normals are not opposed (`n_i · n_j ≥ 0`), as in the
/// relaxation: otherwise the two sides of a thin part would look like close neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quality {
    /// Number of points.
    pub points: usize,
    /// Total surface area `A`.
    pub area: f64,
    /// Hexagonal-packing spacing `d_hex`.
    pub d_hex: f32,
    /// Smallest distance between two neighbouring points.
    pub min_distance: f32,
    /// Relative radius `ρ = r_min / r_max` with `r_min` half the smallest distance
    /// (Lagae & Dutré 2008); 1 for a perfect packing, about 0.75–0.85 for good blue noise.
    pub relative_radius: f32,
    /// Mean nearest-neighbour distance divided by `d_hex`.
    pub nn_mean: f32,
    /// Coefficient of variation (std / mean) of nearest-neighbour distances.
    pub nn_variation: f32,
    /// Largest distance from a surface point to its nearest point (estimated from random
    /// surface samples and the mesh vertices).
    pub coverage_radius: f32,
    /// `coverage_radius / d_hex`; `1/√3 ≈ 0.577` for a perfect packing.
    pub coverage: f32,
    /// Number of surface samples behind the coverage estimate.
    pub coverage_samples: usize,
}

impl Quality {
    /// Whether the figures meet the targets [`TARGET_RELATIVE_RADIUS`],
    /// [`TARGET_NN_VARIATION`] and [`TARGET_COVERAGE`].
    pub fn meets_targets(&self) -> bool {
        self.relative_radius >= TARGET_RELATIVE_RADIUS
            && self.nn_variation <= TARGET_NN_VARIATION
            && self.coverage <= TARGET_COVERAGE
    }
}

impl fmt::Display for Quality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} points, d_hex = {:.5}: rho = {:.3}, NN mean = {:.3} d_hex, NN CV = {:.3}, \
             coverage = {:.3} d_hex ({} samples)",
            self.points,
            self.d_hex,
            self.relative_radius,
            self.nn_mean,
            self.nn_variation,
            self.coverage,
            self.coverage_samples
        )
    }
}

/// Measures `points` on `mesh`; see [`Quality`].
///
/// Coverage samples lie only on components that hold at least one point (components too
/// small for a point would otherwise dominate the figure). Errors if there are fewer than two
/// points or a point refers to a missing triangle.
pub fn quality(mesh: &TriMesh, points: &[SurfacePoint]) -> Result<Quality> {
    let n = points.len();
    if n < 2 {
        return Err(Error::TooFewPoints(n));
    }
    if let Some((i, p)) = points
        .iter()
        .enumerate()
        .find(|(_, p)| p.triangle as usize >= mesh.triangle_count())
    {
        return Err(Error::PointOutOfRange {
            point: i,
            triangle: p.triangle,
            triangle_count: mesh.triangle_count(),
        });
    }
    let area = mesh.total_area();
    // r_max = √(A / (2√3 N)) is exactly half the spacing (scaling by 2 and 4 is exact).
    let d_hex = hexagonal_spacing(area, n);
    let r_max = 0.5 * d_hex;

    let components = mesh.components();
    let pos: Vec<Vec3> = points
        .iter()
        .map(|p| position(mesh, p.triangle, p.bary))
        .collect();
    let info: Vec<(u32, Vec3)> = points
        .iter()
        .map(|p| {
            (
                components[p.triangle as usize],
                smooth_normal(mesh, p.triangle, p.bary),
            )
        })
        .collect();
    let grid = PointGrid::new(&pos, d_hex);

    // Nearest neighbour of every point. A point with no compatible neighbour (alone in its
    // component) has no nearest-neighbour distance and is left out.
    let nn: Vec<f32> = (0..n)
        .into_par_iter()
        .filter_map(|i| {
            let (c, nrm) = info[i];
            grid.nearest(pos[i], &pos, |j| {
                let (cj, nj) = info[j as usize];
                j as usize != i && cj == c && nj.dot(nrm) > FACING_CUTOFF
            })
            .map(|(_, d)| d)
        })
        .collect();
    let (min_distance, nn_mean, nn_variation) = if nn.is_empty() {
        (f32::INFINITY, f32::INFINITY, 0.0)
    } else {
        let min = nn.iter().copied().fold(f32::INFINITY, f32::min);
        let mean = nn.iter().map(|&d| d as f64).sum::<f64>() / nn.len() as f64;
        let var = nn.iter().map(|&d| (d as f64 - mean).powi(2)).sum::<f64>() / nn.len() as f64;
        (min, mean as f32, (var.sqrt() / mean) as f32)
    };

    // Coverage samples: random points by area plus all vertices of covered components.
    let mut covered = vec![false; mesh.component_areas().len()];
    for &(c, _) in &info {
        covered[c as usize] = true;
    }
    let sampler = AreaSampler::new(mesh, |c| covered[c as usize]);
    let mut rng = Pcg64Mcg::seed_from_u64(COVERAGE_SEED);
    let mut samples: Vec<(Vec3, u32, Vec3)> = (0..COVERAGE_SAMPLES_PER_POINT * n)
        .map(|_| {
            let SurfacePoint { triangle: t, bary } = sampler.sample(&mut rng);
            (
                position(mesh, t, bary),
                components[t as usize],
                smooth_normal(mesh, t, bary),
            )
        })
        .collect();
    // Vertices once each (a vertex lies in one component), with their smooth normal.
    samples.extend(
        vertex_corners(mesh, |c| covered[c as usize])
            .into_iter()
            .map(|(v, t, _)| {
                (
                    mesh.positions()[v as usize],
                    components[t as usize],
                    mesh.vertex_normals()[v as usize],
                )
            }),
    );
    let worst: Vec<f32> = samples
        .par_iter()
        .map(|&(p, c, nrm)| {
            let same_side = grid.nearest(p, &pos, |j| {
                let (cj, nj) = info[j as usize];
                cj == c && nj.dot(nrm) > FACING_CUTOFF
            });
            // On sharp features every point of the component may face away; fall back to
            // the nearest point of the component.
            same_side
                .or_else(|| grid.nearest(p, &pos, |j| info[j as usize].0 == c))
                .map_or(0.0, |(_, d)| d)
        })
        .collect();
    let coverage_radius = worst.iter().copied().fold(0.0, f32::max);

    Ok(Quality {
        points: n,
        area,
        d_hex,
        min_distance,
        relative_radius: 0.5 * min_distance / r_max,
        nn_mean: nn_mean / d_hex,
        nn_variation,
        coverage_radius,
        coverage: coverage_radius / d_hex,
        coverage_samples: samples.len(),
    })
}
