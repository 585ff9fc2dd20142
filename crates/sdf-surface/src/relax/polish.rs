//! The polish that ends the relaxation: its forces settle the bulk of the points, but the
//! smallest distance and the largest hole are each set by a handful of places, which the
//! polish repairs by moving points into holes and pushing close pairs apart.

use glam::Vec3;
use rayon::prelude::*;

use crate::grid::PointGrid;
use crate::mesh::TriMesh;
use crate::surface::{
    FACING_CUTOFF, SurfacePoint, position, positions_normals, smooth_normal, walk,
};

use super::PolishParams;
use super::probe::{Probe, Probes, SurfaceProbes, probes_around};

/// The points' positions, smooth normals and components, kept up to date as the polish
/// moves points one by one (a round moves a few dozen of twenty thousand), and the points
/// moved since the last separation pass.
struct Cloud {
    /// The first `fixed` points (rim rows) never move.
    fixed: usize,
    pn: Vec<[Vec3; 2]>,
    pos: Vec<Vec3>,
    comp: Vec<u32>,
    /// Moved since the last separation pass; `None` before the first (every point is).
    unchecked: Option<Vec<u32>>,
}

impl Cloud {
    fn new(mesh: &TriMesh, points: &[SurfacePoint], fixed: usize) -> Self {
        let pn = positions_normals(mesh, points);
        let components = mesh.components();
        Cloud {
            fixed,
            pos: pn.iter().map(|&[p, _]| p).collect(),
            pn,
            comp: points
                .iter()
                .map(|p| components[p.triangle as usize])
                .collect(),
            unchecked: None,
        }
    }

    /// Records that point `i` is now at `p`.
    fn set(&mut self, mesh: &TriMesh, i: usize, p: SurfacePoint) {
        let (x, n) = (
            position(mesh, p.triangle, p.bary),
            smooth_normal(mesh, p.triangle, p.bary),
        );
        self.pn[i] = [x, n];
        self.pos[i] = x;
        self.comp[i] = mesh.components()[p.triangle as usize];
        if let Some(list) = &mut self.unchecked {
            list.push(i as u32);
        }
    }
}

/// Repairs the worst spots the relaxation leaves: its forces settle the bulk of the points,
/// but the smallest distance and the largest hole are each set by a handful of places
/// (defects of the packing, creases) where forces nearly balance. Alternates pulling points
/// into holes larger than `fill_above · spacing` and pushing apart pairs closer than
/// `separate_below · spacing` (see [`PolishParams`]), with the neighbour rules of
/// [`quality`](crate::quality()).
/// Moves are small (a fraction of the shortfall) and computed from the same positions in
/// each pass, so the result does not depend on threads.
pub(super) fn polish(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    fixed: usize,
    spacing: f32,
    seed: u64,
    tuning: &PolishParams,
) {
    let per_area = (tuning.probes_per_point * points.len()) as f64 / mesh.total_area();
    let surface = SurfaceProbes::new(mesh, per_area);
    let mut cloud = Cloud::new(mesh, points, fixed);
    let mut previous: Option<(f32, usize)> = None;
    for epoch in 0..tuning.epochs {
        let (worst_hole, pairs) = polish_epoch(
            mesh,
            points,
            &mut cloud,
            spacing,
            seed ^ (epoch * tuning.rounds) as u64,
            &surface,
            tuning,
        );
        let good = worst_hole <= tuning.good_hole * spacing && pairs == 0;
        // Close pairs by the thousand are not a few defects but a model's folds, which
        // more epochs would not mend.
        let hopeless = pairs * tuning.hopeless_pairs > points.len();
        if good || hopeless || previous.is_some_and(|before| !progress((worst_hole, pairs), before))
        {
            break;
        }
        previous = Some((worst_hole, pairs));
    }
    // Close pairs are the worse flaw (they show as crowded cells of the pattern): finish
    // with separation alone.
    for _ in 0..tuning.final_separations {
        if separate_close_pairs(mesh, points, &mut cloud, spacing, tuning).is_empty() {
            break;
        }
    }
}

/// Whether a polish round's largest hole and number of close pairs improve on `best`: the
/// hole 2 % smaller, or a tenth fewer pairs.
fn progress((hole, pairs): (f32, usize), (best_hole, best_pairs): (f32, usize)) -> bool {
    hole < 0.98 * best_hole || 10 * pairs < best_pairs.saturating_mul(9)
}

/// One epoch of [`polish`]: a round over the whole surface, then rounds around the points
/// that moved (where holes and pairs are left, or were just made) until they stop making
/// progress. Returns the largest hole and the number of close pairs the first round found.
fn polish_epoch(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    cloud: &mut Cloud,
    spacing: f32,
    seed: u64,
    surface: &SurfaceProbes,
    tuning: &PolishParams,
) -> (f32, usize) {
    let mut global = (0.0, 0);
    let mut moved: Vec<SurfacePoint> = Vec::new();
    // Where moves cannot help (e.g. pairs straddling a fold, whose separation lies out of
    // both tangent planes) the rounds would go on in vain: stop after a few without progress.
    let mut best = (f32::INFINITY, usize::MAX);
    let mut stalled = 0;
    for round in 0..tuning.rounds {
        // Fresh probes every round: a small hole that one set misses, the next may catch.
        let seed = seed ^ round as u64;
        let probes = if round == 0 {
            surface.draw(mesh, seed)
        } else {
            // Where a great many points keep moving (a model whose folds the polish cannot
            // mend), no more than a few probes per point.
            let budget = tuning.local_probes_per_point * points.len();
            let per_centre =
                (budget / moved.len().max(1)).clamp(tuning.min_probes_around, tuning.probes_around);
            let radius = tuning.probe_radius * spacing;
            probes_around(mesh, &moved, per_centre, radius, seed)
        };
        let (worst_hole, worst_at, mut filled) =
            fill_holes(mesh, points, cloud, spacing, &probes, tuning);
        let separated = separate_close_pairs(mesh, points, cloud, spacing, tuning);
        if round == 0 {
            global = (worst_hole, separated.len());
        } else if global.1 * tuning.hopeless_pairs > points.len() && round >= tuning.hopeless_rounds
        {
            break;
        }
        if worst_hole <= tuning.good_hole * spacing && separated.is_empty() {
            break;
        }
        // A hole too large to close by drawing its neighbours in (typically at the tip of a
        // part thinner than the spacing, whose ring of points crowds as they are drawn in):
        // move the most crowded point there instead.
        let mut teleported = false;
        if let Some(hole) = worst_at.filter(|_| worst_hole > tuning.teleport_above * spacing)
            && let Some(j) = most_crowded(mesh, cloud, spacing, hole.triangle)
        {
            points[j] = hole;
            cloud.set(mesh, j, hole);
            filled.push(hole);
            teleported = true;
        }
        if teleported || progress((worst_hole, separated.len()), best) {
            best = (best.0.min(worst_hole), best.1.min(separated.len()));
            stalled = 0;
        } else {
            stalled += 1;
            if stalled == tuning.patience {
                break;
            }
        }
        moved = filled;
        moved.extend(separated);
    }
    global
}

/// The free point of the hole's component closest to its nearest neighbour (same component,
/// facing alike), lowest index on ties; `None` if no free point there has a neighbour.
fn most_crowded(mesh: &TriMesh, cloud: &Cloud, spacing: f32, hole_triangle: u32) -> Option<usize> {
    let fixed = cloud.fixed;
    let c = mesh.components()[hole_triangle as usize];
    let (pn, pos, comp) = (&cloud.pn, &cloud.pos, &cloud.comp);
    let grid = PointGrid::new(pos, spacing);
    (fixed..pos.len())
        .into_par_iter()
        .filter(|&i| comp[i] == c)
        .filter_map(|i| {
            let [p, ni] = pn[i];
            grid.nearest(p, pos, |j| {
                let j = j as usize;
                j != i && comp[j] == c && pn[j][1].dot(ni) > FACING_CUTOFF
            })
            .map(|(_, d)| (d, i))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|(_, i)| i)
}

/// Moves the points `moves` names (in increasing index order) along the surface, each
/// projected into its triangle's plane and at most `max_move` long. Returns where the moved
/// points went.
fn apply_moves(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    cloud: &mut Cloud,
    moves: impl IntoIterator<Item = (usize, Vec3)>,
    max_move: f32,
) -> Vec<SurfacePoint> {
    let mut moved = Vec::new();
    for (i, mv) in moves {
        let point = &mut points[i];
        let n = mesh.normals()[point.triangle as usize];
        let tangent = mv - n * mv.dot(n);
        // Never more than a fraction of the spacing, so that one pass cannot open a hole.
        let len = tangent.length();
        let tangent = if len > max_move {
            tangent * (max_move / len)
        } else {
            tangent
        };
        (point.triangle, point.bary) = walk(mesh, point.triangle, point.bary, tangent);
        moved.push(*point);
        cloud.set(mesh, i, *point);
    }
    moved
}

/// One pass drawing the points around each hole (a probe farther than
/// `fill_above · spacing` from every point) towards it by the excess. A point next to
/// several holes goes towards the largest. Returns the largest distance from a probe to its
/// nearest point (0 when all are within the limit) before the moves, and where the moved
/// points went.
fn fill_holes(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    cloud: &mut Cloud,
    spacing: f32,
    probes: &Probes,
    tuning: &PolishParams,
) -> (f32, Option<SurfacePoint>, Vec<SurfacePoint>) {
    let fixed = cloud.fixed;
    let (pn, pos, comp) = (&cloud.pn, &cloud.pos, &cloud.comp);
    let grid = PointGrid::new(pos, spacing);
    let limit = tuning.fill_above * spacing;
    let holes: Vec<(usize, f32, Probe)> = (0..probes.len())
        .into_par_iter()
        .filter_map(|k| {
            let probe = probes.get(mesh, k);
            let (x, c, n, _) = probe;
            // Nearly every probe has a point well within the limit: look for one first.
            let covered = grid.any_candidate_at(x, limit, |j, pj| {
                let j = j as usize;
                pj.distance_squared(x) <= limit * limit
                    && comp[j] == c
                    && pn[j][1].dot(n) > FACING_CUTOFF
            });
            if covered {
                return None;
            }
            // The hole's radius, up to a cap: an unbounded nearest-point search with the
            // facing test can roam far on thin parts, and beyond the cap the size of a hole
            // no longer matters. As in `quality`, where no point faces alike, the nearest
            // point of the component counts.
            let cap = tuning.hole_search * spacing;
            let (mut facing, mut any) = (cap * cap, cap * cap);
            grid.for_each_candidate(x, cap, |j| {
                let j = j as usize;
                if comp[j] == c {
                    let d2 = pos[j].distance_squared(x);
                    any = any.min(d2);
                    if pn[j][1].dot(n) > FACING_CUTOFF {
                        facing = facing.min(d2);
                    }
                }
            });
            let radius = if facing < cap * cap { facing } else { any }.sqrt();
            (radius > limit).then_some((k, radius, probe))
        })
        .collect();
    // The largest hole (lowest probe index on ties) and where it is.
    let (worst, worst_at) = holes.iter().fold((0.0, None), |(w, at), &(_, r, probe)| {
        if r > w { (r, Some(probe.3)) } else { (w, at) }
    });
    if holes.is_empty() {
        return (worst, worst_at, Vec::new());
    }
    // For every point on the rim of a hole: the largest hole (lowest probe index on ties).
    // (excess, probe index, hole index)
    let mut best: Vec<Option<(f32, usize, usize)>> = vec![None; points.len()];
    for (h, &(k, radius, (x, c, _, _))) in holes.iter().enumerate() {
        let reach = radius + 0.05 * spacing;
        grid.for_each_candidate(x, reach, |j| {
            let j = j as usize;
            if j >= fixed && comp[j] == c && pos[j].distance(x) < reach {
                let excess = radius - limit;
                if best[j].is_none_or(|(e, kk, _)| excess > e || (excess == e && k < kk)) {
                    best[j] = Some((excess, k, h));
                }
            }
        });
    }
    let moves: Vec<(usize, Vec3)> = best
        .iter()
        .enumerate()
        .filter_map(|(j, b)| {
            b.map(|(excess, _, h)| (j, (holes[h].2.0 - pos[j]).normalize_or_zero() * excess))
        })
        .collect();
    (
        worst,
        worst_at,
        apply_moves(mesh, points, cloud, moves, tuning.max_move * spacing),
    )
}

/// One pass pushing apart the pairs closer than `separate_below · spacing`: both points by
/// half the shortfall (the free one by all of it when the other is fixed). Returns where the
/// moved points went.
///
/// Only points that moved since the last pass, and the points near them, can be in a close
/// pair: every free point of a pair found then was moved. So only those are examined, which
/// gives the same moves as examining all.
fn separate_close_pairs(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    cloud: &mut Cloud,
    spacing: f32,
    tuning: &PolishParams,
) -> Vec<SurfacePoint> {
    let (n, fixed) = (points.len(), cloud.fixed);
    let limit = tuning.separate_below * spacing;
    let grid = PointGrid::new(&cloud.pos, limit);
    let examine: Vec<usize> = match cloud.unchecked.take() {
        None => (fixed..n).collect(),
        Some(moved) => {
            let mut near = vec![false; n];
            for &m in &moved {
                near[m as usize] = true;
                grid.for_each_candidate(cloud.pos[m as usize], limit, |j| near[j as usize] = true);
            }
            (fixed..n).filter(|&i| near[i]).collect()
        }
    };
    let (pn, comp) = (&cloud.pn, &cloud.comp);
    let moves: Vec<(usize, Vec3)> = examine
        .into_par_iter()
        .filter_map(|i| {
            let [p, ni] = pn[i];
            let c = comp[i];
            let face_n = mesh.normals()[points[i].triangle as usize];
            let mut push = Vec3::ZERO;
            let mut any = false;
            grid.for_each_candidate_at(p, limit, |j, q| {
                let d = p.distance(q);
                if d >= limit {
                    return;
                }
                let j = j as usize;
                let nj = pn[j][1];
                if j == i || comp[j] != c || ni.dot(nj) <= FACING_CUTOFF {
                    return;
                }
                let share = if j < fixed { 1.0 } else { 0.5 };
                // Apart within the tangent plane at full strength: across a tight curve
                // (a tail, a rim) most of the separation lies out of the plane.
                let away = p - q;
                let tangent = away - face_n * away.dot(face_n);
                let dir = if d > 1e-7 * spacing && tangent.length() > 1e-3 * d {
                    tangent.normalize()
                } else {
                    // Coincident: apart along a fixed edge, opposite ways.
                    let [a, b, _] = mesh.corners(points[i].triangle);
                    let e = (b - a).normalize_or_zero();
                    if i < j { e } else { -e }
                };
                push += dir * (share * (limit - d));
                any = true;
            });
            any.then_some((i, push))
        })
        .collect();
    cloud.unchecked = Some(Vec::new());
    apply_moves(mesh, points, cloud, moves, tuning.max_move * spacing)
}
