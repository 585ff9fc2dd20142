//! The start of the relaxation: points scattered by (density-weighted) area, every component
//! getting its share, a row along the rims first, thinned to blue noise by sample elimination.

use std::collections::BinaryHeap;

use glam::Vec3;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::grid::{PointGrid, spatial_order};
use crate::mesh::TriMesh;
use crate::rim::rim_points;
use crate::sample::{AreaSampler, hexagonal_spacing};
use crate::surface::{FACING_CUTOFF, SurfacePoint, position, positions_normals};

use super::RelaxParams;
use crate::rows::Rows;

/// Per-triangle weighted areas (area × clamped density at the centroid) and the density
/// floor that keeps radii bounded.
pub(super) fn weighted_areas(
    mesh: &TriMesh,
    params: &RelaxParams,
) -> Result<(Vec<f64>, Option<f32>)> {
    let Some(density) = params.density else {
        return Ok((mesh.areas().iter().map(|&a| a as f64).collect(), None));
    };
    let raw: Vec<f64> = (0..mesh.triangle_count() as u32)
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            sanitize(density((a + b + c) / 3.0)) as f64
        })
        .collect();
    let total: f64 = raw
        .iter()
        .zip(mesh.areas())
        .map(|(&d, &a)| d * a as f64)
        .sum();
    if total.is_nan() || total <= 0.0 || !total.is_finite() {
        return Err(Error::ZeroDensity);
    }
    let floor = (0.01 * total / mesh.total_area()) as f32;
    Ok((
        raw.iter()
            .zip(mesh.areas())
            .map(|(&d, &a)| d * a as f64)
            .collect(),
        Some(floor),
    ))
}

/// Negative and non-finite densities count as zero.
fn sanitize(d: f32) -> f32 {
    if d.is_finite() && d > 0.0 { d } else { 0.0 }
}

/// The local spacing `spacing / √ρ(x)`, with the density `ρ` clamped below at its floor so
/// that radii stay bounded; `spacing` everywhere without a density.
#[derive(Clone, Copy)]
pub(super) struct LocalSpacing<'a> {
    spacing: f32,
    density: Option<(&'a (dyn Fn(Vec3) -> f32 + Sync), f32)>,
}

impl<'a> LocalSpacing<'a> {
    fn new(params: &RelaxParams<'a>, floor: Option<f32>, spacing: f32) -> Self {
        let density = match (params.density, floor) {
            (Some(density), Some(floor)) => Some((density, floor)),
            _ => None,
        };
        Self { spacing, density }
    }

    /// Whether the spacing is the same everywhere (no density).
    pub(super) fn is_uniform(&self) -> bool {
        self.density.is_none()
    }

    /// The local spacing at `x`.
    #[inline]
    pub(super) fn at(&self, x: Vec3) -> f32 {
        match self.density {
            Some((density, floor)) => self.spacing / sanitize(density(x)).max(floor).sqrt(),
            None => self.spacing,
        }
    }

    /// The local spacing at every one of `points`.
    pub(super) fn at_all(&self, points: &[Vec3]) -> Vec<f32> {
        if self.is_uniform() {
            vec![self.spacing; points.len()]
        } else {
            points.par_iter().map(|&p| self.at(p)).collect()
        }
    }
}

/// Scattered points, rim rows first.
pub(super) struct Scattered<'a> {
    pub(super) points: Vec<SurfacePoint>,
    /// Hexagonal spacing of the points over the density-weighted area.
    pub(super) spacing: f32,
    /// How many of the points lie on rims (the first ones; they stay fixed).
    pub(super) on_rims: usize,
    pub(super) local: LocalSpacing<'a>,
}

/// What the scattering settles before it draws candidates: the spacing, the rim rows and
/// every component's share of the free points.
pub(super) struct Plan<'a> {
    /// Hexagonal spacing of all the points over the density-weighted area.
    pub(super) spacing: f32,
    pub(super) local: LocalSpacing<'a>,
    /// Free points (not on rims) per component.
    pub(super) counts: Vec<usize>,
    rim: Vec<SurfacePoint>,
    /// A sampler per component, by density-weighted area.
    samplers: Vec<AreaSampler>,
}

/// Splits `n` points among components in proportion to `weights` by the largest-remainder
/// method (ties to the lower index), so that the counts always add up to `n` and a component
/// whose share rounds to nothing gets no point.
fn allocate(n: usize, weights: &[f64]) -> Vec<usize> {
    let total: f64 = weights.iter().sum();
    let quotas: Vec<f64> = weights.iter().map(|&w| n as f64 * w / total).collect();
    let mut counts: Vec<usize> = quotas.iter().map(|&q| q.floor() as usize).collect();
    let assigned: usize = counts.iter().sum();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| {
        let (fa, fb) = (quotas[a] - quotas[a].floor(), quotas[b] - quotas[b].floor());
        fb.total_cmp(&fa).then(a.cmp(&b))
    });
    for &k in order.iter().take(n.saturating_sub(assigned)) {
        counts[k] += 1;
    }
    counts
}

/// Scatters points at random over the surface, each component getting points in proportion
/// to its (density-weighted) area. Returns the points and their hexagonal spacing.
pub fn scatter_points(mesh: &TriMesh, params: &RelaxParams) -> Result<(Vec<SurfacePoint>, f32)> {
    params.repulsion.validate()?;
    scatter(mesh, params, false).map(|s| (s.points, s.spacing))
}

/// [`scatter_points`], optionally with a row of points along the rims first (see
/// [`rim_points`]): random candidates thinned by sample elimination.
pub(super) fn scatter<'a>(
    mesh: &TriMesh,
    params: &RelaxParams<'a>,
    with_rims: bool,
) -> Result<Scattered<'a>> {
    let plan = plan(mesh, params, with_rims)?;
    let candidates =
        plan.random_candidates(params.seed, params.repulsion.candidates_per_point, None);
    Ok(plan.finish(mesh, candidates))
}

/// The spacing, the rim rows (with `with_rims`) and the components' shares of the rest.
pub(super) fn plan<'a>(
    mesh: &TriMesh,
    params: &RelaxParams<'a>,
    with_rims: bool,
) -> Result<Plan<'a>> {
    let (weights, floor) = weighted_areas(mesh, params)?;
    let total: f64 = weights.iter().sum();
    let n = params.target.count(total).ok_or(Error::InvalidParameter(
        "spacing must be positive and finite",
    ))?;
    if n == 0 {
        return Err(Error::InvalidParameter(
            "the point count must be at least 1",
        ));
    }
    if n > u32::MAX as usize {
        return Err(Error::TooLarge(n));
    }
    let spacing = hexagonal_spacing(total, n);
    let local = LocalSpacing::new(params, floor, spacing);

    // A sampler per component, whose total weight is the component's share.
    let samplers = AreaSampler::per_component(mesh, |t| weights[t as usize]);
    let ncomp = samplers.len();
    let comp_weight: Vec<f64> = samplers.iter().map(AreaSampler::area).collect();
    let mut counts = allocate(n, &comp_weight);

    // Rim rows, where a component's rims would take at most half of its points (a narrow
    // strip is better left to relaxation).
    let mut rim = Vec::new();
    if with_rims {
        let all = rim_points(mesh, |x| local.at(x), |c| counts[c as usize] > 0);
        let mut per_comp = vec![0usize; ncomp];
        for p in &all {
            per_comp[mesh.components()[p.triangle as usize] as usize] += 1;
        }
        rim = all
            .into_iter()
            .filter(|p| {
                let c = mesh.components()[p.triangle as usize] as usize;
                2 * per_comp[c] <= counts[c]
            })
            .collect();
        for (c, count) in counts.iter_mut().enumerate() {
            if 2 * per_comp[c] <= *count {
                *count -= per_comp[c];
            }
        }
    }
    Ok(Plan {
        spacing,
        local,
        counts,
        rim,
        samplers,
    })
}

impl<'a> Plan<'a> {
    /// `per_point` random candidates per free point of every component (of those `only`
    /// marks, if given), component by component from one stream seeded by `seed`.
    pub(super) fn random_candidates(
        &self,
        seed: u64,
        per_point: usize,
        only: Option<&[bool]>,
    ) -> Vec<SurfacePoint> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut candidates = Vec::new();
        for (c, (sampler, &count)) in self.samplers.iter().zip(&self.counts).enumerate() {
            if only.is_none_or(|only| only[c]) {
                candidates.extend((0..per_point * count).map(|_| sampler.sample(&mut rng)));
            }
        }
        candidates
    }

    /// Thins `candidates` to every component's count and puts the rim rows first.
    pub(super) fn finish(self, mesh: &TriMesh, candidates: Vec<SurfacePoint>) -> Scattered<'a> {
        let spacing = self.spacing;
        let free = eliminate(mesh, candidates, &self.counts, spacing, &self.local);
        // In space order (in cells of a few spacings, so that few points sit near a cell
        // border where rounding could order them differently on a scaled copy of the model):
        // the relaxation's neighbour queries then run through memory nearly in order.
        let at: Vec<Vec3> = free
            .iter()
            .map(|p| position(mesh, p.triangle, p.bary))
            .collect();
        let free: Vec<SurfacePoint> = spatial_order(&at, 4.0 * spacing)
            .into_iter()
            .map(|i| free[i as usize])
            .collect();
        let mut points = self.rim;
        let on_rims = points.len();
        points.extend(free);
        Scattered {
            points,
            spacing,
            on_rims,
            local: self.local,
        }
    }
}

/// Weighted sample elimination (Yuksel 2015, "Sample elimination for generating Poisson disk
/// sample sets"): repeatedly removes the candidate most crowded by its neighbours until every
/// component holds its share. This gives a blue-noise start without the clumps and holes of
/// plain random scattering, so the relaxation needs far fewer iterations.
///
/// The candidates come in random order. Their neighbour rows, weights and flags are kept in
/// space order (rank `s` of candidate `order[s]`), so that a removal's updates of its
/// neighbours touch nearby memory; the rows list neighbours in the grid's visiting order
/// and the heap breaks ties by candidate index, so the result is that of index order.
fn eliminate(
    mesh: &TriMesh,
    candidates: Vec<SurfacePoint>,
    counts: &[usize],
    spacing: f32,
    local: &LocalSpacing,
) -> Vec<SurfacePoint> {
    let m = candidates.len();
    let (pos, nrm): (Vec<Vec3>, Vec<Vec3>) = positions_normals(mesh, &candidates)
        .into_iter()
        .map(|[p, n]| (p, n))
        .unzip();
    let comp: Vec<u32> = candidates
        .iter()
        .map(|p| mesh.components()[p.triangle as usize])
        .collect();
    // Elimination radius: the local spacing (the hexagonal neighbour distance).
    let radius: Vec<f32> = local.at_all(&pos);
    let r_max = radius.iter().copied().fold(0.0, f32::max);
    let grid = PointGrid::new(&pos, spacing);
    let order = spatial_order(&pos, spacing);
    let mut rank = vec![0u32; m];
    for (s, &i) in order.iter().enumerate() {
        rank[i as usize] = s as u32;
    }
    // Neighbour rows once (symmetric radius), reused for the weight updates: row `s` holds
    // candidate `order[s]`'s neighbours as ranks, with their weights.
    let rows = Rows::build(&order, |i, row: &mut Vec<(u32, f32)>| {
        let i = i as usize;
        let reach = 0.5 * (radius[i] + r_max);
        grid.for_each_candidate_at(pos[i], reach, |j, pj| {
            let j = j as usize;
            // The distance first: it rejects most candidates from the grid's own data.
            let d = pos[i].distance(pj);
            if d >= reach || j == i || comp[j] != comp[i] || nrm[i].dot(nrm[j]) <= FACING_CUTOFF {
                return;
            }
            let r = 0.5 * (radius[i] + radius[j]);
            if d < r {
                // Yuksel's weight (1 − d/r)^8: steep, so the closest pairs dominate.
                row.push((rank[j], (1.0 - d / r).powi(8)));
            }
        });
    });
    let mut weight: Vec<f32> = (0..m)
        .map(|s| rows.row(s).iter().map(|&(_, w)| w).sum())
        .collect();
    let mut remaining: Vec<usize> = vec![0; counts.len()];
    for &c in &comp {
        remaining[c as usize] += 1;
    }
    let mut removed = vec![false; m];
    // Most crowded first (lower index on ties), from a max-heap of packed keys. Weights only
    // fall, so an entry is updated lazily: one whose weight fell since it went in comes back
    // with its new key when it reaches the top. The top entry that is up to date is then the
    // most crowded candidate, as with an exact decrease-key heap, at a fraction of the cost.
    // Keys are distinct (the index is in them), so the order of pops is that of the keys.
    let key = |w: f32, i: u32| ((w + 0.0).to_bits() as u64) << 32 | (u32::MAX - i) as u64;
    let mut heap: BinaryHeap<u64> = order
        .iter()
        .zip(&weight)
        .map(|(&i, &w)| key(w, i))
        .collect();
    while let Some(k) = heap.pop() {
        let i = u32::MAX - k as u32;
        let s = rank[i as usize] as usize;
        if k >> 32 != (weight[s] + 0.0).to_bits() as u64 {
            heap.push(key(weight[s], i));
            continue;
        }
        let c = comp[i as usize] as usize;
        if remaining[c] <= counts[c] {
            // This component is done; the candidate stays.
            continue;
        }
        removed[s] = true;
        remaining[c] -= 1;
        for &(t, wt) in rows.row(s) {
            let t = t as usize;
            if !removed[t] {
                weight[t] = (weight[t] - wt).max(0.0);
            }
        }
    }
    candidates
        .into_iter()
        .zip(&rank)
        .filter_map(|(p, &s)| (!removed[s as usize]).then_some(p))
        .collect()
}
