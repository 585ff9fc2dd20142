//! The repulsion loop of the relaxation: every iteration pushes each point away from its
//! neighbours along the surface, with a few relocations of crowded points on the way.

use glam::Vec3;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::grid::PointGrid;
use crate::mesh::TriMesh;
use crate::rim::{WallHit, Walls};
use crate::sample::AreaSampler;
use crate::surface::{
    SurfacePoint, facing_weight, position, positions_normals, smooth_normal, walk,
};

use super::neighbours::NeighbourLists;
use super::scatter::LocalSpacing;
use super::{RelaxParams, RepulsionParams};

/// How the repulsion loop ended.
pub(super) struct Repulsion {
    /// Iterations performed.
    pub(super) iterations: u32,
    /// Mean movement of the last iteration (without the 5 % farthest-moving points),
    /// relative to the spacing; infinite before the first.
    pub(super) last_movement: f32,
    /// Whether the tolerance was reached before the iteration cap.
    pub(super) converged: bool,
}

/// Relaxes the free `points` (all but the first `fixed`) by repulsion. `spacing` is the
/// hexagonal spacing over the density-weighted area, `plain_spacing` over the plain area
/// (the grid cell size, and the bound on density-driven radii).
///
/// Each iteration computes all forces from the previous positions (in parallel), then moves
/// every point along the surface, so the result is the same for any number of threads.
pub(super) fn repulse(
    mesh: &TriMesh,
    params: &RelaxParams,
    points: &mut Vec<SurfacePoint>,
    fixed: usize,
    spacing: f32,
    plain_spacing: f32,
    local_spacing: &LocalSpacing,
) -> Repulsion {
    let tuning = &params.repulsion;
    let n = points.len();
    let cell = params.radius_factor * plain_spacing;

    let (components, sheets) = (mesh.components(), mesh.sheets());
    let comp: Vec<u32> = points
        .iter()
        .map(|p| components[p.triangle as usize])
        .collect();
    // Verlet neighbour lists: every pair within the repulsion radius plus a skin at the last
    // build, which holds every pair within the repulsion radius as long as no point has moved
    // more than half the skin since. Rows are in the grid's visiting order at the build
    // (rebuilds depend only on the positions, so this is the same for any thread count). With
    // a density, radii change with position and the lists are rebuilt every iteration.
    let skin = if params.density.is_none() {
        tuning.skin * plain_spacing
    } else {
        0.0
    };
    let mut lists: Option<NeighbourLists> = None;
    // Rims and holes reflect the points near them (see `walls`). Their search radius is
    // half the repulsion radius; without a density, only triangles that near a rim search.
    let walls = Walls::new(mesh, plain_spacing);
    let near_wall: Option<Vec<bool>> = walls
        .as_ref()
        .filter(|_| local_spacing.is_uniform())
        .map(|w| w.near_triangles(mesh, 0.5 * params.radius_factor * spacing));
    // Per-point step factor (see below) and last displacement.
    let mut gain = vec![1.0f32; n];
    let mut last_move = vec![Vec3::ZERO; n];
    let mut iterations = 0;
    let mut crowded_before = None;
    let mut relocating = true;
    let mut last_movement = f32::INFINITY;
    let mut converged = false;
    // Positions and smooth normals of the points, kept from the moves of the last iteration.
    // Smooth normals: tangent planes that turn continuously across edges, so that a point on
    // a sharp rim is not pushed back and forth by the two faces' differing planes.
    let mut pn: Vec<[Vec3; 2]> = positions_normals(mesh, points);
    while iterations < params.max_iterations {
        // Local spacing of every point (uniform without a density).
        let local: Vec<f32> = if local_spacing.is_uniform() {
            vec![spacing; n]
        } else {
            pn.par_iter().map(|&[p, _]| local_spacing.at(p)).collect()
        };
        // A full rebuild when there are no lists yet, with a density (radii change), or
        // when too many points have left their build positions to be tracked one by one.
        let stale = match &mut lists {
            None => true,
            Some(l) => {
                let r = params.radius_factor * spacing;
                skin == 0.0 || !l.track_escapes(&pn, &comp, r, skin, tuning.max_escaped)
            }
        };
        if stale {
            lists = Some(NeighbourLists::new(
                &pn,
                &comp,
                &local,
                params.radius_factor,
                skin,
                cell,
            ));
        }
        let nl = lists.as_ref().expect("lists built");
        let t = iterations as f32 / tuning.step_decay_iterations as f32;
        let step = tuning.step_start + (tuning.step_end - tuning.step_start) * t.min(1.0);

        let moved: Vec<(SurfacePoint, [Vec3; 2], Vec3)> = (0..n)
            .into_par_iter()
            .map(|i| {
                if i < fixed {
                    return (points[i], pn[i], Vec3::ZERO);
                }
                let [p, ni] = pn[i];
                let tri = points[i].triangle as usize;
                // Moves happen in the plane of the point's triangle; directions are taken there.
                let face_n = mesh.normals()[tri];
                let d_i = local[i];
                let r = params.radius_factor * d_i;
                let inv_r = 1.0 / r;
                let mut force = Vec3::ZERO;
                nl.for_each(i, |j| {
                    let j = j as usize;
                    let [pj, nj] = pn[j];
                    let delta = p - pj;
                    let d2 = delta.length_squared();
                    if d2 >= r * r {
                        return;
                    }
                    let facing = facing_weight(nj.dot(ni));
                    if facing == 0.0 {
                        return;
                    }
                    let d = d2.sqrt();
                    let w = 1.0 - d * inv_r;
                    // Smooth falloff: (1 − d/r)² vanishes with zero slope at d = r, so
                    // points entering or leaving the radius cause no jolt.
                    // Push along the neighbour's direction within the tangent plane at full
                    // strength: on curved parts the Euclidean direction points partly out of
                    // the plane, and projecting it would weaken repulsion exactly where points
                    // crowd.
                    let tangent = delta - face_n * delta.dot(face_n);
                    let tl = tangent.length();
                    if d > 1e-7 * r && tl > 1e-7 * r {
                        force += tangent * (facing * w * w / tl);
                    } else {
                        // Coincident points: separate along a fixed edge direction, opposite
                        // ways for the two, so that the result stays deterministic.
                        let [a, b, _] = mesh.corners(tri as u32);
                        let dir = (b - a).normalize_or_zero();
                        force += if i < j { dir } else { -dir };
                    }
                });
                let near = near_wall.as_ref().is_none_or(|near| near[tri]);
                if let Some(hit) = walls.as_ref().filter(|_| near).and_then(|w| {
                    w.nearest(p, 0.5 * r, sheets[tri], |c| facing_weight(c) > 0.0, ni)
                }) {
                    force += wall_force(hit, p, face_n, r);
                }
                // Tangential part only: the walk keeps the point on the surface.
                force -= face_n * force.dot(face_n);
                let mut disp = force * (step * d_i * gain[i]);
                let len = disp.length();
                if len > tuning.max_step * d_i {
                    disp *= tuning.max_step * d_i / len;
                }
                let (t_new, bary) = walk(mesh, points[i].triangle, points[i].bary, disp);
                let q = position(mesh, t_new, bary);
                (
                    SurfacePoint {
                        triangle: t_new,
                        bary,
                    },
                    [q, smooth_normal(mesh, t_new, bary)],
                    q - p,
                )
            })
            .collect();
        // Mean movement of all but the farthest-moving twentieth: a few hundred points
        // rocking across the folds of a badly triangulated model must not keep the rest
        // iterating (the polish deals with what they leave). Sorted, then summed in order:
        // the same rounding for any thread count.
        let mut lengths: Vec<f32> = moved.iter().map(|&(_, _, m)| m.length()).collect();
        lengths.par_sort_unstable_by(f32::total_cmp);
        let kept = &lengths[..n - n / 20];
        let total: f64 = kept.iter().map(|&m| m as f64).sum();
        // A point that turns back has overshot (typically rocking across a crease between
        // two triangles): halve its step. Steps recover while it keeps its direction.
        for ((g, last), &(_, _, m)) in gain.iter_mut().zip(&mut last_move).zip(&moved) {
            *g = if m.dot(*last) < 0.0 {
                (*g * tuning.reversal_gain).max(tuning.min_gain)
            } else {
                (*g * tuning.recovery_gain).min(1.0)
            };
            *last = m;
        }
        (*points, pn) = moved.into_iter().map(|(p, x, _)| (p, x)).unzip();
        iterations += 1;
        // Points can get trapped in pairs on features smaller than the spacing (horn tips,
        // rims), where tangential repulsion cannot separate them. A few times during the run,
        // move one point of every such pair to the largest gap, then keep relaxing; but not
        // where that has stopped helping (pairs straddling the folds of a badly made model
        // form again wherever they are moved, and each move unsettles the points around).
        if params.density.is_none() && tuning.relocate_at.contains(&iterations) && relocating {
            let (moved, crowded) = relocate_crowded(
                mesh,
                points,
                fixed,
                plain_spacing,
                params.seed ^ iterations as u64,
                crowded_before,
                tuning,
            );
            crowded_before = Some(crowded);
            relocating = moved > 0;
            if moved > 0 {
                lists = None;
                pn = positions_normals(mesh, points);
            }
        }
        last_movement = (total / kept.len() as f64) as f32 / spacing;
        if last_movement < params.tolerance && iterations >= tuning.min_iterations {
            converged = true;
            break;
        }
    }
    Repulsion {
        iterations,
        last_movement,
        converged,
    }
}

/// Repulsion on the point at `p` (radius `r`, triangle normal `face_n`) from its mirror
/// image across the nearest rim point, `2h` away for a point `h` from it: as strong as a
/// coincident neighbour on the rim itself, fading to nothing half a radius in, so that free
/// points keep off the rim row without being held away from it.
///
/// Distance and direction are to the rim's nearest point, not along the edge's outward
/// normal: that distance is zero for a point coming up to an edge's end along its line,
/// which then felt the full push at once (points round a hole crept in and jumped back,
/// and the torus with holes took 61 iterations instead of 47).
fn wall_force(hit: WallHit, p: Vec3, face_n: Vec3, r: f32) -> Vec3 {
    let away = p - hit.point;
    let h = away.length();
    let w = (1.0 - 2.0 * h / r).max(0.0);
    // On the rim itself (or behind it) straight in.
    let dir = if away.dot(hit.out) < -1e-6 * r {
        away
    } else {
        -hit.out
    };
    let inward = dir - face_n * dir.dot(face_n);
    inward.normalize_or_zero() * (w * w)
}

/// Moves one point of every pair closer than `crowded · spacing` (same component, facing
/// alike) to the candidate surface position farthest from all points, among a few dozen random
/// ones, unless there are not a quarter fewer such points than `crowded_before` (the count
/// at the last call, if any). Seeded, and the same for any thread count. Returns how many points moved
/// and how many were crowded.
fn relocate_crowded(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    fixed: usize,
    spacing: f32,
    seed: u64,
    crowded_before: Option<usize>,
    tuning: &RepulsionParams,
) -> (usize, usize) {
    let n = points.len();
    let pos: Vec<Vec3> = points
        .iter()
        .map(|p| position(mesh, p.triangle, p.bary))
        .collect();
    let nrm: Vec<Vec3> = points
        .iter()
        .map(|p| smooth_normal(mesh, p.triangle, p.bary))
        .collect();
    let grid = PointGrid::new(&pos, 2.0 * spacing);
    let components = mesh.components();
    let limit = tuning.crowded * spacing;
    // The later point of each crowded pair moves.
    let mut crowded: Vec<usize> = (fixed..n)
        .into_par_iter()
        .filter(|&i| {
            grid.any_candidate(pos[i], limit, |j| {
                let j = j as usize;
                j < i
                    && components[points[j].triangle as usize]
                        == components[points[i].triangle as usize]
                    && facing_weight(nrm[i].dot(nrm[j])) > 0.0
                    && pos[i].distance_squared(pos[j]) < limit * limit
            })
        })
        .collect();
    let count = crowded.len();
    if count == 0 || crowded_before.is_some_and(|before| 4 * count > 3 * before) {
        return (0, count);
    }
    crowded.truncate(n / 20 + 1);
    // Area-weighted random candidates within the point's own component, so that every
    // component keeps its share of points. Drawn up front from one seeded stream, so that
    // their distances to the points can be found in parallel.
    let samplers = AreaSampler::per_component(mesh, |t| mesh.areas()[t as usize] as f64);
    let candidates_per = tuning.relocate_candidates;
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x7265_6c6f_6361_7465);
    let mut candidates = Vec::with_capacity(crowded.len() * candidates_per);
    for &i in &crowded {
        let sampler = &samplers[components[points[i].triangle as usize] as usize];
        candidates.extend((0..candidates_per).map(|_| sampler.sample_folded(&mut rng)));
    }
    // Every candidate's distance to the nearest point other than the one that would move,
    // on a grid of spacing-sized cells: the nearest point is usually within one, so a
    // search looks at about a quarter of the points of one on the coarse grid above.
    let grid = PointGrid::new(&pos, spacing);
    let clearance: Vec<(Vec3, f32)> = candidates
        .par_iter()
        .enumerate()
        .map(|(k, c)| {
            let i = crowded[k / candidates_per] as u32;
            let q = position(mesh, c.triangle, c.bary);
            let d = grid
                .nearest(q, &pos, |j| j != i)
                .map_or(f32::MAX, |(_, d)| d);
            (q, d)
        })
        .collect();
    // In order, each point goes to its candidate farthest from the points and from the
    // places taken before it (first candidate on ties). A candidate can only lose clearance
    // to those places, so they are measured only for candidates that could still win.
    let mut moved_to: Vec<Vec3> = Vec::new();
    let mut order: Vec<usize> = Vec::with_capacity(candidates_per);
    for (slot, &i) in crowded.iter().enumerate() {
        let base = slot * candidates_per;
        order.clear();
        order.extend(base..base + candidates_per);
        order.sort_by(|&a, &b| clearance[b].1.total_cmp(&clearance[a].1).then(a.cmp(&b)));
        let mut best: Option<(f32, usize)> = None;
        for &k in &order {
            let (q, mut nearest) = clearance[k];
            if best.is_some_and(|(b, _)| nearest < b) {
                break;
            }
            for &m in &moved_to {
                nearest = nearest.min(q.distance(m));
            }
            if best.is_none_or(|(b, bk)| nearest > b || (nearest == b && k < bk)) {
                best = Some((nearest, k));
            }
        }
        if let Some((_, k)) = best {
            points[i] = candidates[k];
            moved_to.push(clearance[k].0);
        }
    }
    (crowded.len(), count)
}
