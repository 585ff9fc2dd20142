//! The coarse start of the relaxation: a quarter of the points relaxed at twice the
//! spacing, refined by the midpoints of their neighbour pairs (see [`CoarseParams`]).
//!
//! A random start spends most of the relaxation's iterations forming the local lattice; a
//! coarse lattice costs a quarter per iteration, and refining it gives that lattice at the
//! full count at once.

use glam::Vec3;
use rayon::prelude::*;

use crate::error::Result;
use crate::grid::PointGrid;
use crate::mesh::TriMesh;
use crate::rows::Rows;
use crate::sample::hexagonal_spacing;
use crate::surface::{FACING_CUTOFF, SurfacePoint, position, positions_normals, walk};

use super::params::{CoarseParams, PointTarget, RelaxParams};
use super::{repulse, scatter};

/// Share of the free points that components with a coarse set of at least
/// [`CoarseParams::min_points`] must hold for a coarse start.
const LARGE_SHARE: f64 = 0.95;

/// Candidates for the free points of `plan` from a relaxed coarse set: the coarse points,
/// the midpoints of their neighbour pairs, and random fillers where neither lies near; a
/// component these cannot fill gets random candidates. `None` with a density (the local
/// spacing varies, so no single coarse spacing refines it) or where components too small
/// for a coarse set of their own hold more than 5 % of the points. Seeded by
/// `params.seed`, and the same for any thread count.
pub(super) fn candidates(
    mesh: &TriMesh,
    params: &RelaxParams,
    plan: &scatter::Plan,
) -> Result<Option<Vec<SurfacePoint>>> {
    let tuning: &CoarseParams = &params.coarse;
    let free: usize = plan.counts.iter().sum();
    let coarse_count = (free as f64 * tuning.fraction as f64).round() as usize;
    // Components too small for a coarse set of their own are parts the coarse spacing is
    // too wide for; where they hold more than a few points, the whole start is random.
    let in_large: usize = plan
        .counts
        .iter()
        .filter(|&&n| n as f64 * tuning.fraction as f64 >= tuning.min_points.max(1) as f64)
        .sum();
    if params.density.is_some()
        || coarse_count == 0
        || (in_large as f64) < LARGE_SHARE * free as f64
    {
        return Ok(None);
    }
    let coarse_params = RelaxParams {
        target: PointTarget::Count(coarse_count),
        max_iterations: tuning.max_iterations,
        ..*params
    };
    let coarse = scatter::scatter(mesh, &coarse_params, false)?;
    let mut points = coarse.points;
    let plain = hexagonal_spacing(mesh.total_area(), points.len());
    repulse::repulse(
        mesh,
        &coarse_params,
        &mut points,
        0,
        coarse.spacing,
        plain,
        &coarse.local,
    );
    let mut candidates = midpoints(mesh, &points, tuning.neighbour_reach * coarse.spacing);
    candidates.extend(points);
    let fillers = fillers(mesh, params, plan, &candidates);
    candidates.extend(fillers);

    // A component short of candidates (a part too small for the coarse set and its
    // fillers) is scattered at random.
    let comps = mesh.components();
    let mut have = vec![0usize; plan.counts.len()];
    for p in &candidates {
        have[comps[p.triangle as usize] as usize] += 1;
    }
    let short: Vec<bool> = have.iter().zip(&plan.counts).map(|(h, c)| h < c).collect();
    if short.iter().any(|&s| s) {
        candidates.retain(|p| !short[comps[p.triangle as usize] as usize]);
        let per_point = params.repulsion.candidates_per_point;
        candidates.extend(plan.random_candidates(params.seed, per_point, Some(&short)));
    }
    Ok(Some(candidates))
}

/// The midpoint (along the surface, half the chord from the lower-numbered point) of every
/// pair of `points` closer than `reach`, in the same component and facing alike.
fn midpoints(mesh: &TriMesh, points: &[SurfacePoint], reach: f32) -> Vec<SurfacePoint> {
    let pn = positions_normals(mesh, points);
    let pos: Vec<Vec3> = pn.iter().map(|&[p, _]| p).collect();
    let comps = mesh.components();
    let comp: Vec<u32> = points.iter().map(|p| comps[p.triangle as usize]).collect();
    let grid = PointGrid::new(&pos, reach);
    let keys: Vec<u32> = (0..points.len() as u32).collect();
    Rows::build(&keys, |i, row: &mut Vec<SurfacePoint>| {
        let i = i as usize;
        let n = mesh.normals()[points[i].triangle as usize];
        grid.for_each_candidate_at(pos[i], reach, |j, pj| {
            let j = j as usize;
            if j <= i
                || pos[i].distance_squared(pj) >= reach * reach
                || comp[j] != comp[i]
                || pn[i][1].dot(pn[j][1]) <= FACING_CUTOFF
            {
                return;
            }
            let half = 0.5 * (pj - pos[i]);
            let (triangle, bary) = walk(
                mesh,
                points[i].triangle,
                points[i].bary,
                half - n * half.dot(n),
            );
            row.push(SurfacePoint { triangle, bary });
        });
    })
    .items
}

/// Random points (two per free point of every component) farther than `fill_gap` spacings
/// from every candidate of their component: the parts thinner than the coarse spacing, where
/// the coarse set has too few points to refine.
fn fillers(
    mesh: &TriMesh,
    params: &RelaxParams,
    plan: &scatter::Plan,
    candidates: &[SurfacePoint],
) -> Vec<SurfacePoint> {
    let gap = params.coarse.fill_gap * plan.spacing;
    if gap <= 0.0 {
        return Vec::new();
    }
    let comps = mesh.components();
    let pos: Vec<Vec3> = candidates
        .iter()
        .map(|p| position(mesh, p.triangle, p.bary))
        .collect();
    let comp: Vec<u32> = candidates
        .iter()
        .map(|p| comps[p.triangle as usize])
        .collect();
    let grid = PointGrid::new(&pos, gap);
    // Without a density, the plan's samplers draw by plain area.
    let drawn = plan.random_candidates(params.seed ^ 0x6669_6c6c_6572, 2, None);
    drawn
        .into_par_iter()
        .filter(|q| {
            let (x, c) = (
                position(mesh, q.triangle, q.bary),
                comps[q.triangle as usize],
            );
            !grid.any_candidate_at(x, gap, |j, pj| {
                comp[j as usize] == c && pj.distance_squared(x) < gap * gap
            })
        })
        .collect()
}
