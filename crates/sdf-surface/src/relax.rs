//! Even point distributions on a mesh by Turk-style point repulsion ("Re-tiling polygonal
//! surfaces", 1992; "Generating textures on arbitrary surfaces using reaction-diffusion",
//! 1991): points are scattered by area, then repeatedly pushed apart by their neighbours,
//! moving *on* the surface by walking across triangle edges.

use std::collections::BinaryHeap;

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::grid::{PointGrid, spatial_order};
use crate::mesh::{NONE, TriMesh};
use crate::rim::{WallHit, Walls, rim_points};

/// A point on a mesh surface: a triangle and barycentric coordinates within it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Index of the triangle in [`TriMesh::triangles`].
    pub triangle: u32,
    /// Barycentric weights of the triangle's three corners (non-negative, summing to 1).
    pub bary: [f32; 3],
}

impl SurfacePoint {
    /// Position in space, or `None` if the triangle is not in `mesh`.
    pub fn position(&self, mesh: &TriMesh) -> Option<Vec3> {
        if (self.triangle as usize) < mesh.triangle_count() {
            Some(position(mesh, self.triangle, self.bary))
        } else {
            None
        }
    }
}

/// Position from barycentric coordinates (the triangle index must be valid).
#[inline]
pub(crate) fn position(mesh: &TriMesh, t: u32, bary: [f32; 3]) -> Vec3 {
    let [a, b, c] = mesh.corners(t);
    a * bary[0] + b * bary[1] + c * bary[2]
}

/// Smooth normal at a point (the triangle index must be valid).
#[inline]
pub(crate) fn smooth_normal(mesh: &TriMesh, t: u32, bary: [f32; 3]) -> Vec3 {
    mesh.smooth_normal(t, bary).unwrap_or(Vec3::Z)
}

/// Draws points uniformly by area over the triangles of the components a filter accepts.
pub(crate) struct AreaSampler {
    /// Cumulative area over all triangles (rejected ones add nothing).
    cdf: Vec<f64>,
}

impl AreaSampler {
    pub(crate) fn new(mesh: &TriMesh, include: impl Fn(u32) -> bool) -> Self {
        let components = mesh.components();
        let mut acc = 0.0f64;
        let cdf = mesh
            .areas()
            .iter()
            .enumerate()
            .map(|(t, &a)| {
                if include(components[t]) {
                    acc += a as f64;
                }
                acc
            })
            .collect();
        Self { cdf }
    }

    /// Total area of the accepted triangles.
    pub(crate) fn area(&self) -> f64 {
        self.cdf.last().copied().unwrap_or(0.0)
    }

    /// Draws from the generator per [`AreaSampler::sample`] (one `f64`, two `f32`, each one
    /// step of a 64-bit generator).
    const DRAWS: usize = 3;

    pub(crate) fn sample(&self, rng: &mut impl Rng) -> SurfacePoint {
        let x = rng.random::<f64>() * self.area();
        let t = self
            .cdf
            .partition_point(|&c| c <= x)
            .min(self.cdf.len().saturating_sub(1));
        let (r1, r2) = (rng.random::<f32>(), rng.random::<f32>());
        let s = r1.sqrt();
        SurfacePoint {
            triangle: t as u32,
            bary: [1.0 - s, s * (1.0 - r2), s * r2],
        }
    }
}

/// Every vertex of the components `include` accepts, once: `(vertex, triangle, corner)` with
/// the first triangle that uses it and the vertex's corner index there.
pub(crate) fn vertex_corners(
    mesh: &TriMesh,
    include: impl Fn(u32) -> bool,
) -> Vec<(u32, u32, usize)> {
    let components = mesh.components();
    let mut seen = vec![false; mesh.positions().len()];
    let mut corners = Vec::new();
    for (t, tri) in mesh.triangles().iter().enumerate() {
        if !include(components[t]) {
            continue;
        }
        for (k, &v) in tri.iter().enumerate() {
            if !std::mem::replace(&mut seen[v as usize], true) {
                corners.push((v, t as u32, k));
            }
        }
    }
    corners
}

/// How many points to place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointTarget {
    /// Exactly this many points (fewer only if it would leave nothing for any component).
    Count(usize),
    /// Points `spacing` apart in a hexagonal packing (at density 1), i.e.
    /// `N = A / (√3/2 · spacing²)`.
    Spacing(f32),
}

/// Parameters of [`relax_points`].
#[derive(Clone, Copy)]
pub struct RelaxParams<'a> {
    /// Number of points or their spacing.
    pub target: PointTarget,
    /// Upper bound on relaxation iterations (0 only scatters the points).
    pub max_iterations: u32,
    /// Stop once the mean movement in one iteration (of all but the 5 % farthest-moving
    /// points) falls below `tolerance · spacing`.
    pub tolerance: f32,
    /// Seed of the scattering; the result depends only on the mesh, the parameters and this.
    pub seed: u64,
    /// Repulsion radius as a multiple of the local spacing (about 2; larger is smoother but
    /// slower).
    pub radius_factor: f32,
    /// Optional relative point density `ρ(x) ≥ 0`: local spacing scales as `1/√ρ`. Negative
    /// or non-finite values count as 0; it is clamped below at 1 % of its surface mean so
    /// that repulsion radii stay bounded.
    pub density: Option<&'a (dyn Fn(Vec3) -> f32 + Sync)>,
}

impl std::fmt::Debug for RelaxParams<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RelaxParams")
            .field("target", &self.target)
            .field("max_iterations", &self.max_iterations)
            .field("tolerance", &self.tolerance)
            .field("seed", &self.seed)
            .field("radius_factor", &self.radius_factor)
            .field("density", &self.density.map(|_| "fn"))
            .finish()
    }
}

impl RelaxParams<'_> {
    /// Defaults for `count` points: 80 iterations at most, tolerance 3e-3, seed 1, radius 2.
    pub fn with_count(count: usize) -> Self {
        Self {
            target: PointTarget::Count(count),
            max_iterations: 80,
            tolerance: 3e-3,
            seed: 1,
            radius_factor: 2.0,
            density: None,
        }
    }

    /// Defaults (as in [`with_count`](Self::with_count)) for points `spacing` apart.
    pub fn with_spacing(spacing: f32) -> Self {
        Self {
            target: PointTarget::Spacing(spacing),
            ..Self::with_count(1)
        }
    }
}

/// Result of [`relax_points`].
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// The relaxed points.
    pub points: Vec<SurfacePoint>,
    /// Hexagonal-packing spacing `√(2W / (√3 N))` of the points, with `W` the
    /// density-weighted area (the plain area without a density).
    pub spacing: f32,
    /// Iterations performed.
    pub iterations: u32,
    /// Mean movement of the last iteration (without the 5 % farthest-moving points),
    /// relative to `spacing`.
    pub last_movement: f32,
    /// Whether the tolerance was reached before the iteration cap.
    pub converged: bool,
}

/// First step size as a fraction of the spacing per unit force. A point displaced by δ from
/// its place in a hexagonal lattice feels a restoring force of about `2.3·δ/spacing` with the
/// default kernel, so steps up to about 0.8 are stable; 0.45 converges local errors fast and
/// the decay to 0.2 damps the remaining jitter.
const STEP_START: f32 = 0.45;
/// Last step size, reached linearly over the first [`STEP_DECAY_ITERATIONS`] iterations.
const STEP_END: f32 = 0.2;
const STEP_DECAY_ITERATIONS: f32 = 100.0;

/// Smallest per-point step factor after repeated reversals.
const MIN_GAIN: f32 = 1.0 / 16.0;

/// Iterations after which crowded pairs are broken up (see [`relocate_crowded`]).
const RELOCATE_AT: [u32; 4] = [12, 24, 36, 48];

/// Random places tried for every crowded point (see [`relocate_crowded`]).
const RELOCATE_CANDIDATES: usize = 48;

/// Pairs closer than this fraction of the hexagonal spacing count as crowded.
const CROWDED: f32 = 0.8;

/// Moves one point of every pair closer than [`CROWDED`]·`spacing` (same component, facing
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
    let limit = CROWDED * spacing;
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
    let n_comp = components
        .iter()
        .map(|&c| c as usize + 1)
        .max()
        .unwrap_or(0);
    let mut tris: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n_comp];
    for (t, &a) in mesh.areas().iter().enumerate() {
        let list = &mut tris[components[t] as usize];
        let acc = list.last().map_or(0.0, |l| l.1) + a as f64;
        list.push((t as u32, acc));
    }
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x7265_6c6f_6361_7465);
    let mut candidates = Vec::with_capacity(crowded.len() * RELOCATE_CANDIDATES);
    for &i in &crowded {
        let list = &tris[components[points[i].triangle as usize] as usize];
        let total = list.last().map_or(0.0, |l| l.1);
        for _ in 0..RELOCATE_CANDIDATES {
            let x = rng.random::<f64>() * total;
            let t = list[list.partition_point(|&(_, c)| c < x).min(list.len() - 1)].0;
            let (u, v): (f32, f32) = (rng.random(), rng.random());
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            candidates.push(SurfacePoint {
                triangle: t,
                bary: [1.0 - u - v, u, v],
            });
        }
    }
    // Every candidate's distance to the nearest point other than the one that would move.
    let clearance: Vec<(Vec3, f32)> = candidates
        .par_iter()
        .enumerate()
        .map(|(k, c)| {
            let i = crowded[k / RELOCATE_CANDIDATES] as u32;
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
    let mut order: Vec<usize> = Vec::with_capacity(RELOCATE_CANDIDATES);
    for (slot, &i) in crowded.iter().enumerate() {
        let base = slot * RELOCATE_CANDIDATES;
        order.clear();
        order.extend(base..base + RELOCATE_CANDIDATES);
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
/// After the relaxation, pairs closer than this fraction of the spacing are pushed apart...
const SEPARATE_BELOW: f32 = 0.78;
/// ... and points around surface spots farther than this from every point are drawn in.
const FILL_ABOVE: f32 = 0.66;
/// [`polish`] stops once no probe is farther than this from every point and no pair needs
/// separating.
const GOOD_HOLE: f32 = 0.70;
/// Rounds of [`polish`] at most (each one pass of both).
const POLISH_ROUNDS: usize = 16;
/// Holes are measured up to this many spacings.
const HOLE_SEARCH: f32 = 2.0;
/// Holes larger than this fraction of the spacing get a point moved into them.
const TELEPORT_ABOVE: f32 = 0.85;
/// [`polish`] gives up after this many rounds that neither shrink the largest hole nor
/// reduce the close pairs.
const POLISH_PATIENCE: usize = 3;
/// Epochs of [`polish`] at most (see [`polish_epoch`]); later ones run only while the
/// previous one made progress.
const POLISH_EPOCHS: usize = 3;
/// No further epochs of [`polish`] when one finds more close pairs than one point in this
/// many.
const HOPELESS_PAIRS: usize = 50;
/// Rounds of [`polish_epoch`] at most after the whole-surface one where that found close
/// pairs by the thousand (see [`HOPELESS_PAIRS`]): each round still shrinks the largest hole
/// a little, but the pairs straddle the model's folds and stay.
const HOPELESS_ROUNDS: usize = 3;
/// Separation passes at most after the last round of [`polish`].
const FINAL_SEPARATIONS: usize = 4;
/// Surface probes per point for finding holes, in the whole-surface rounds of [`polish`].
const PROBES_PER_POINT: usize = 24;
/// Probes per point in all, at most, in a round of [`polish`] around moved points.
const LOCAL_PROBES_PER_POINT: usize = 4;
/// Probes around every moved point in the later rounds, at most (a disc of about 15 points'
/// area; the discs of neighbouring moved points overlap).
const PROBES_AROUND: usize = 64;

/// Repairs the worst spots the relaxation leaves: its forces settle the bulk of the points,
/// but the smallest distance and the largest hole are each set by a handful of places
/// (defects of the packing, creases) where forces nearly balance. Alternates pulling points
/// into holes larger than [`FILL_ABOVE`]·`spacing` and pushing apart pairs closer than
/// [`SEPARATE_BELOW`]·`spacing`, with the neighbour rules of [`quality`](crate::quality()).
/// Moves are small (a fraction of the shortfall) and computed from the same positions in
/// each pass, so the result does not depend on threads.
fn polish(mesh: &TriMesh, points: &mut [SurfacePoint], fixed: usize, spacing: f32, seed: u64) {
    let per_area = (PROBES_PER_POINT * points.len()) as f64 / mesh.total_area();
    let mut previous: Option<(f32, usize)> = None;
    for epoch in 0..POLISH_EPOCHS {
        let (worst_hole, pairs) = polish_epoch(
            mesh,
            points,
            fixed,
            spacing,
            seed ^ (epoch * POLISH_ROUNDS) as u64,
            per_area,
        );
        let good = worst_hole <= GOOD_HOLE * spacing && pairs == 0;
        // Close pairs by the thousand are not a few defects but a model's folds, which
        // more epochs would not mend.
        let hopeless = pairs * HOPELESS_PAIRS > points.len();
        if good || hopeless || previous.is_some_and(|before| !progress((worst_hole, pairs), before))
        {
            break;
        }
        previous = Some((worst_hole, pairs));
    }
    // Close pairs are the worse flaw (they show as crowded cells of the pattern): finish
    // with separation alone.
    for _ in 0..FINAL_SEPARATIONS {
        if separate_close_pairs(mesh, points, fixed, spacing).is_empty() {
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
    fixed: usize,
    spacing: f32,
    seed: u64,
    per_area: f64,
) -> (f32, usize) {
    let mut global = (0.0, 0);
    let mut moved: Vec<SurfacePoint> = Vec::new();
    // Where moves cannot help (e.g. pairs straddling a fold, whose separation lies out of
    // both tangent planes) the rounds would go on in vain: stop after a few without progress.
    let mut best = (f32::INFINITY, usize::MAX);
    let mut stalled = 0;
    for round in 0..POLISH_ROUNDS {
        // Fresh probes every round: a small hole that one set misses, the next may catch.
        let seed = seed ^ round as u64;
        let probes = if round == 0 {
            probes(mesh, per_area, seed)
        } else {
            // Where a great many points keep moving (a model whose folds the polish cannot
            // mend), no more than a few probes per point.
            let budget = LOCAL_PROBES_PER_POINT * points.len();
            let per_centre = (budget / moved.len().max(1)).clamp(4, PROBES_AROUND);
            probes_around(mesh, &moved, per_centre, spacing, seed)
        };
        let (worst_hole, worst_at, mut filled) = fill_holes(mesh, points, fixed, spacing, &probes);
        let separated = separate_close_pairs(mesh, points, fixed, spacing);
        if round == 0 {
            global = (worst_hole, separated.len());
        } else if global.1 * HOPELESS_PAIRS > points.len() && round >= HOPELESS_ROUNDS {
            break;
        }
        if worst_hole <= GOOD_HOLE * spacing && separated.is_empty() {
            break;
        }
        // A hole too large to close by drawing its neighbours in (typically at the tip of a
        // part thinner than the spacing, whose ring of points crowds as they are drawn in):
        // move the most crowded point there instead.
        let mut teleported = false;
        if let Some(hole) = worst_at.filter(|_| worst_hole > TELEPORT_ABOVE * spacing)
            && let Some(j) = most_crowded(mesh, points, fixed, spacing, hole)
        {
            points[j] = hole;
            filled.push(hole);
            teleported = true;
        }
        if teleported || progress((worst_hole, separated.len()), best) {
            best = (best.0.min(worst_hole), best.1.min(separated.len()));
            stalled = 0;
        } else {
            stalled += 1;
            if stalled == POLISH_PATIENCE {
                break;
            }
        }
        moved = filled;
        moved.extend(separated);
    }
    global
}

/// The free point of `hole`'s component closest to its nearest neighbour (same component,
/// facing alike), lowest index on ties; `None` if no free point there has a neighbour.
fn most_crowded(
    mesh: &TriMesh,
    points: &[SurfacePoint],
    fixed: usize,
    spacing: f32,
    hole: SurfacePoint,
) -> Option<usize> {
    let components = mesh.components();
    let c = components[hole.triangle as usize];
    let pn = positions_normals(mesh, points);
    let pos: Vec<Vec3> = pn.iter().map(|&[p, _]| p).collect();
    let grid = PointGrid::new(&pos, spacing);
    (fixed..points.len())
        .into_par_iter()
        .filter(|&i| components[points[i].triangle as usize] == c)
        .filter_map(|i| {
            let [p, ni] = pn[i];
            grid.nearest(p, &pos, |j| {
                let j = j as usize;
                j != i
                    && components[points[j].triangle as usize] == c
                    && pn[j][1].dot(ni) > FACING_CUTOFF
            })
            .map(|(_, d)| (d, i))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|(_, i)| i)
}

/// A place on the surface where holes are looked for: position, component, smooth normal,
/// and the place itself.
type Probe = (Vec3, u32, Vec3, SurfacePoint);

/// Random surface samples, `per_area` of them per unit area, plus the mesh vertices (tips
/// and rims are where holes hide).
fn probes(mesh: &TriMesh, per_area: f64, seed: u64) -> Vec<Probe> {
    let sampler = AreaSampler::new(mesh, |_| true);
    let count = (sampler.area() * per_area).ceil() as usize;
    let rng = Pcg64Mcg::seed_from_u64(seed ^ 0x686f_6c65_7072_6f62);
    // Drawn in parallel runs, each generator jumped ahead to where its run starts in the one
    // sequence (a sample takes exactly three draws): the same places as drawn one by one.
    const RUN: usize = 8192;
    let drawn: Vec<SurfacePoint> = (0..count.div_ceil(RUN))
        .into_par_iter()
        .flat_map_iter(|run| {
            let mut rng = rng.clone();
            rng.advance((AreaSampler::DRAWS * run * RUN) as u128);
            let n = RUN.min(count - run * RUN);
            let sampler = &sampler;
            (0..n).map(move |_| sampler.sample(&mut rng))
        })
        .collect();
    // By triangle (a stable counting sort): the corners, and then the points near each
    // probe, are read nearly in memory order instead of at random.
    let mut start = vec![0usize; mesh.triangle_count() + 1];
    for p in &drawn {
        start[p.triangle as usize + 1] += 1;
    }
    for t in 0..mesh.triangle_count() {
        start[t + 1] += start[t];
    }
    let mut places = drawn.clone();
    for p in drawn {
        places[start[p.triangle as usize]] = p;
        start[p.triangle as usize] += 1;
    }
    let mut probes: Vec<Probe> = places
        .par_iter()
        .map(|p| probe(mesh, p.triangle, p.bary))
        .collect();
    probes.extend(vertex_corners(mesh, |_| true).into_iter().map(|(v, t, k)| {
        let mut bary = [0.0; 3];
        bary[k] = 1.0;
        (
            mesh.positions()[v as usize],
            mesh.components()[t as usize],
            mesh.vertex_normals()[v as usize],
            SurfacePoint { triangle: t, bary },
        )
    }));
    probes
}

/// Probes around each of `centres`: `per_centre` random spots within two spacings,
/// reached by walking along the surface (so that needle triangles cost no more than others).
fn probes_around(
    mesh: &TriMesh,
    centres: &[SurfacePoint],
    per_centre: usize,
    spacing: f32,
    seed: u64,
) -> Vec<Probe> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x6172_6f75_6e64);
    let offsets: Vec<[f32; 2]> = (0..centres.len() * per_centre)
        .map(|_| [rng.random::<f32>(), rng.random::<f32>()])
        .collect();
    offsets
        .par_chunks(per_centre)
        .zip(centres)
        .flat_map_iter(|(offsets, c)| {
            let [a, b, _] = mesh.corners(c.triangle);
            let n = mesh.normals()[c.triangle as usize];
            let u = (b - a).normalize_or_zero();
            let v = n.cross(u);
            offsets.iter().map(move |&[r, phi]| {
                let (sin, cos) = (std::f32::consts::TAU * phi).sin_cos();
                let disp = (u * cos + v * sin) * (2.0 * spacing * r.sqrt());
                let (t, bary) = walk(mesh, c.triangle, c.bary, disp);
                probe(mesh, t, bary)
            })
        })
        .collect()
}

/// The probe at a surface point.
fn probe(mesh: &TriMesh, t: u32, bary: [f32; 3]) -> Probe {
    (
        position(mesh, t, bary),
        mesh.components()[t as usize],
        smooth_normal(mesh, t, bary),
        SurfacePoint { triangle: t, bary },
    )
}

/// Positions and smooth normals of `points`.
fn positions_normals(mesh: &TriMesh, points: &[SurfacePoint]) -> Vec<[Vec3; 2]> {
    points
        .par_iter()
        .map(|p| {
            [
                position(mesh, p.triangle, p.bary),
                smooth_normal(mesh, p.triangle, p.bary),
            ]
        })
        .collect()
}

/// Moves every free point along the surface by `moves[i]` (projected into its triangle's
/// plane, at most a quarter spacing). Returns where the moved points went.
fn apply_moves(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    moves: Vec<Option<Vec3>>,
    spacing: f32,
) -> Vec<SurfacePoint> {
    let mut moved = Vec::new();
    for (point, mv) in points.iter_mut().zip(moves) {
        let Some(mv) = mv else { continue };
        let n = mesh.normals()[point.triangle as usize];
        let tangent = mv - n * mv.dot(n);
        // Never more than a fraction of the spacing, so that one pass cannot open a hole.
        let len = tangent.length();
        let tangent = if len > 0.25 * spacing {
            tangent * (0.25 * spacing / len)
        } else {
            tangent
        };
        (point.triangle, point.bary) = walk(mesh, point.triangle, point.bary, tangent);
        moved.push(*point);
    }
    moved
}

/// One pass drawing the points around each hole (a probe farther than
/// [`FILL_ABOVE`]·`spacing` from every point) towards it by the excess. A point next to
/// several holes goes towards the largest. Returns the largest distance from a probe to its
/// nearest point (0 when all are within the limit) before the moves, and where the moved
/// points went.
fn fill_holes(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    fixed: usize,
    spacing: f32,
    probes: &[Probe],
) -> (f32, Option<SurfacePoint>, Vec<SurfacePoint>) {
    let components = mesh.components();
    let pn = positions_normals(mesh, points);
    let pos: Vec<Vec3> = pn.iter().map(|&[p, _]| p).collect();
    let comp: Vec<u32> = points
        .iter()
        .map(|p| components[p.triangle as usize])
        .collect();
    let grid = PointGrid::new(&pos, spacing);
    let limit = FILL_ABOVE * spacing;
    let holes: Vec<(usize, f32)> = probes
        .par_iter()
        .enumerate()
        .filter_map(|(k, &(x, c, n, _))| {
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
            let cap = HOLE_SEARCH * spacing;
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
            (radius > limit).then_some((k, radius))
        })
        .collect();
    // The largest hole (lowest probe index on ties) and where it is.
    let (worst, worst_at) = holes.iter().fold((0.0, None), |(w, at), &(k, r)| {
        if r > w {
            (r, Some(probes[k].3))
        } else {
            (w, at)
        }
    });
    if holes.is_empty() {
        return (worst, worst_at, Vec::new());
    }
    // For every point on the rim of a hole: the largest hole (lowest probe index on ties).
    let mut best: Vec<Option<(f32, usize)>> = vec![None; points.len()];
    for &(k, radius) in &holes {
        let (x, c, _, _) = probes[k];
        let reach = radius + 0.05 * spacing;
        grid.for_each_candidate(x, reach, |j| {
            let j = j as usize;
            if j >= fixed && comp[j] == c && pos[j].distance(x) < reach {
                let excess = radius - limit;
                if best[j].is_none_or(|(e, kk)| excess > e || (excess == e && k < kk)) {
                    best[j] = Some((excess, k));
                }
            }
        });
    }
    let moves: Vec<Option<Vec3>> = best
        .iter()
        .enumerate()
        .map(|(j, b)| b.map(|(excess, k)| (probes[k].0 - pos[j]).normalize_or_zero() * excess))
        .collect();
    (worst, worst_at, apply_moves(mesh, points, moves, spacing))
}

/// One pass pushing apart the pairs closer than [`SEPARATE_BELOW`]·`spacing`: both points by
/// half the shortfall (the free one by all of it when the other is fixed). Returns where the
/// moved points went.
fn separate_close_pairs(
    mesh: &TriMesh,
    points: &mut [SurfacePoint],
    fixed: usize,
    spacing: f32,
) -> Vec<SurfacePoint> {
    let components = mesh.components();
    let limit = SEPARATE_BELOW * spacing;
    let pn = positions_normals(mesh, points);
    let pos: Vec<Vec3> = pn.iter().map(|&[p, _]| p).collect();
    let grid = PointGrid::new(&pos, limit);
    let moves: Vec<Option<Vec3>> = (0..points.len())
        .into_par_iter()
        .map(|i| {
            if i < fixed {
                return None;
            }
            let [p, ni] = pn[i];
            let c = components[points[i].triangle as usize];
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
                if j == i
                    || components[points[j].triangle as usize] != c
                    || ni.dot(nj) <= FACING_CUTOFF
                {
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
            any.then_some(push)
        })
        .collect();
    apply_moves(mesh, points, moves, spacing)
}

/// Largest move in one iteration as a fraction of the local spacing, so that clumps from the
/// random scattering do not shoot points far across the surface.
const MAX_STEP: f32 = 0.5;
/// Cap on edge crossings in one walk, against ping-pong at vertices.
const MAX_CROSSINGS: usize = 64;

/// Per-triangle weighted areas (area × clamped density at the centroid) and the density
/// floor that keeps radii bounded.
fn weighted_areas(mesh: &TriMesh, params: &RelaxParams) -> Result<(Vec<f64>, Option<f32>)> {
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
    scatter(mesh, params, false).map(|(points, spacing, _)| (points, spacing))
}

/// [`scatter_points`], optionally with a row of points along the rims first (see
/// [`rim_points`]); returns the points, their spacing and how many lie on rims.
fn scatter(
    mesh: &TriMesh,
    params: &RelaxParams,
    with_rims: bool,
) -> Result<(Vec<SurfacePoint>, f32, usize)> {
    let (weights, floor) = weighted_areas(mesh, params)?;
    let total: f64 = weights.iter().sum();
    let n = match params.target {
        PointTarget::Count(n) => n,
        PointTarget::Spacing(s) => {
            if s.is_nan() || s <= 0.0 || !s.is_finite() {
                return Err(Error::InvalidParameter(
                    "spacing must be positive and finite",
                ));
            }
            hexagonal_count(total, s as f64)
        }
    };
    if n == 0 {
        return Err(Error::InvalidParameter(
            "the point count must be at least 1",
        ));
    }
    if n > u32::MAX as usize {
        return Err(Error::TooLarge(n));
    }
    let spacing = (2.0 * total / (3f64.sqrt() * n as f64)).sqrt() as f32;

    // Triangles grouped by component, with a cumulative weight table per group.
    let ncomp = mesh.component_areas().len();
    let mut comp_weight = vec![0.0f64; ncomp];
    let mut by_comp: Vec<Vec<u32>> = vec![Vec::new(); ncomp];
    for (t, &c) in mesh.components().iter().enumerate() {
        comp_weight[c as usize] += weights[t];
        by_comp[c as usize].push(t as u32);
    }
    let mut counts = allocate(n, &comp_weight);

    // Rim rows, where a component's rims would take at most half of its points (a narrow
    // strip is better left to relaxation).
    let mut rim = Vec::new();
    if with_rims {
        let local = |x: Vec3| match (params.density, floor) {
            (Some(density), Some(floor)) => spacing / sanitize(density(x)).max(floor).sqrt(),
            _ => spacing,
        };
        let all = rim_points(mesh, local, |c| counts[c as usize] > 0);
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

    let mut rng = Pcg64Mcg::seed_from_u64(params.seed);
    let mut candidates = Vec::with_capacity(CANDIDATES_PER_POINT * n);
    for (tris, &count) in by_comp.iter().zip(&counts) {
        if count == 0 {
            continue;
        }
        let mut cdf = Vec::with_capacity(tris.len());
        let mut acc = 0.0;
        for &t in tris {
            acc += weights[t as usize];
            cdf.push(acc);
        }
        for _ in 0..CANDIDATES_PER_POINT * count {
            let x = rng.random::<f64>() * acc;
            // First triangle whose cumulative weight exceeds x (zero-weight ones never are).
            let k = cdf.partition_point(|&c| c <= x).min(tris.len() - 1);
            let (r1, r2) = (rng.random::<f32>(), rng.random::<f32>());
            let s = r1.sqrt();
            candidates.push(SurfacePoint {
                triangle: tris[k],
                bary: [1.0 - s, s * (1.0 - r2), s * r2],
            });
        }
    }
    let free = eliminate(mesh, params, candidates, &counts, spacing, floor);
    // In space order (in cells of a few spacings, so that few points sit near a cell border
    // where rounding could order them differently on a scaled copy of the model): the
    // relaxation's neighbour queries then run through memory nearly in order.
    let at: Vec<Vec3> = free
        .iter()
        .map(|p| position(mesh, p.triangle, p.bary))
        .collect();
    let free: Vec<SurfacePoint> = spatial_order(&at, 4.0 * spacing)
        .into_iter()
        .map(|i| free[i as usize])
        .collect();
    let on_rims = rim.len();
    rim.extend(free);
    Ok((rim, spacing, on_rims))
}

/// Random candidates per final point for sample elimination.
const CANDIDATES_PER_POINT: usize = 4;

/// Weighted sample elimination (Yuksel 2015, "Sample elimination for generating Poisson disk
/// sample sets"): repeatedly removes the candidate most crowded by its neighbours until every
/// component holds its share. This gives a blue-noise start without the clumps and holes of
/// plain random scattering, so the relaxation needs far fewer iterations.
fn eliminate(
    mesh: &TriMesh,
    params: &RelaxParams,
    candidates: Vec<SurfacePoint>,
    counts: &[usize],
    spacing: f32,
    floor: Option<f32>,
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
    let radius: Vec<f32> = match (params.density, floor) {
        (Some(density), Some(floor)) => pos
            .iter()
            .map(|&p| spacing / sanitize(density(p)).max(floor).sqrt())
            .collect(),
        _ => vec![spacing; m],
    };
    let r_max = radius.iter().copied().fold(0.0, f32::max);
    let grid = PointGrid::new(&pos, spacing);
    // Neighbour lists once (symmetric radius), reused for the weight updates. Queried in
    // space order (candidates come in random order, and each query reads its neighbours'
    // data), then put back in index order: each list is the same either way.
    let order = spatial_order(&pos, spacing);
    let in_order: Vec<Vec<(u32, f32)>> = order
        .par_iter()
        .map(|&i| {
            let i = i as usize;
            let mut list = Vec::new();
            let reach = 0.5 * (radius[i] + r_max);
            grid.for_each_candidate_at(pos[i], reach, |j, pj| {
                let j = j as usize;
                // The distance first: it rejects most candidates from the grid's own data.
                let d = pos[i].distance(pj);
                if d >= reach || j == i || comp[j] != comp[i] || nrm[i].dot(nrm[j]) <= FACING_CUTOFF
                {
                    return;
                }
                let r = 0.5 * (radius[i] + radius[j]);
                if d < r {
                    // Yuksel's weight (1 − d/r)^8: steep, so the closest pairs dominate.
                    list.push((j as u32, (1.0 - d / r).powi(8)));
                }
            });
            list
        })
        .collect();
    let mut neighbours: Vec<Vec<(u32, f32)>> = vec![Vec::new(); m];
    for (&i, list) in order.iter().zip(in_order) {
        neighbours[i as usize] = list;
    }
    let mut weight: Vec<f32> = neighbours
        .iter()
        .map(|l| l.iter().map(|&(_, w)| w).sum())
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
    let key = |w: f32, i: usize| ((w + 0.0).to_bits() as u64) << 32 | (u32::MAX - i as u32) as u64;
    let mut heap: BinaryHeap<u64> = weight.iter().enumerate().map(|(i, &w)| key(w, i)).collect();
    while let Some(k) = heap.pop() {
        let i = (u32::MAX - k as u32) as usize;
        if k >> 32 != (weight[i] + 0.0).to_bits() as u64 {
            heap.push(key(weight[i], i));
            continue;
        }
        let c = comp[i] as usize;
        if remaining[c] <= counts[c] {
            // This component is done; the candidate stays.
            continue;
        }
        removed[i] = true;
        remaining[c] -= 1;
        for &(j, wj) in &neighbours[i] {
            let j = j as usize;
            if !removed[j] {
                weight[j] = (weight[j] - wj).max(0.0);
            }
        }
    }
    candidates
        .into_iter()
        .zip(removed)
        .filter_map(|(p, r)| (!r).then_some(p))
        .collect()
}

/// Scatters points over `mesh` and relaxes them by mutual repulsion into an even (locally
/// near-hexagonal) distribution.
///
/// Each iteration computes all forces from the previous positions (in parallel), then moves
/// every point along the surface; the result is bit-identical for any number of threads.
/// Points only repel neighbours in the same component whose triangle normals are not
/// opposed (`n_i · n_j ≥ 0`), so the two sides of thin parts do not push each other.
///
/// Open meshes get a fixed row of points along every rim first (see `rim.rs`). Without a
/// density, a final polish draws points into the few holes and pushes apart the few close
/// pairs the forces leave (see [`quality`](crate::quality())'s figures, which it targets).
pub fn relax_points(mesh: &TriMesh, params: &RelaxParams) -> Result<Relaxation> {
    let rf = params.radius_factor;
    if rf.is_nan() || rf <= 0.0 || !rf.is_finite() {
        return Err(Error::InvalidParameter(
            "radius_factor must be positive and finite",
        ));
    }
    if params.tolerance.is_nan() || params.tolerance < 0.0 {
        return Err(Error::InvalidParameter("tolerance must be non-negative"));
    }
    let (_, floor) = weighted_areas(mesh, params)?;
    // Rim points come first and stay where they are.
    let (mut points, spacing, fixed) = scatter(mesh, params, true)?;
    let n = points.len();
    // Unweighted spacing: the grid cell size, and the bound on density-driven radii.
    let plain_spacing = (2.0 * mesh.total_area() / (3f64.sqrt() * n as f64)).sqrt() as f32;
    let cell = params.radius_factor * plain_spacing;

    let components = mesh.components();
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
        SKIN * plain_spacing
    } else {
        0.0
    };
    let mut lists: Option<NeighbourLists> = None;
    // Rims and holes reflect the points near them (see `walls`).
    let walls = Walls::new(mesh, plain_spacing);
    // Per-point step factor (see below) and last displacement.
    let mut gain = vec![1.0f32; n];
    let mut last_move = vec![Vec3::ZERO; n];
    let mut iterations = 0;
    let mut crowded_before = None;
    let mut relocating = true;
    let mut last_movement = f32::INFINITY;
    let mut converged = false;
    while iterations < params.max_iterations {
        let pn: Vec<[Vec3; 2]> = points
            .par_iter()
            .map(|p| {
                // Smooth normals: tangent planes that turn continuously across edges, so that
                // a point on a sharp rim is not pushed back and forth by the two faces'
                // differing planes.
                [
                    position(mesh, p.triangle, p.bary),
                    smooth_normal(mesh, p.triangle, p.bary),
                ]
            })
            .collect();
        // Local spacing of every point (uniform without a density).
        let local: Vec<f32> = match (params.density, floor) {
            (Some(density), Some(floor)) => pn
                .par_iter()
                .map(|&[p, _]| spacing / sanitize(density(p)).max(floor).sqrt())
                .collect(),
            _ => vec![spacing; n],
        };
        // A full rebuild when there are no lists yet, with a density (radii change), or
        // when too many points have left their build positions to be tracked one by one.
        let stale = match &mut lists {
            None => true,
            Some(l) => {
                skin == 0.0 || !l.track_escapes(&pn, &comp, params.radius_factor * spacing, skin)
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
        let t = iterations as f32 / STEP_DECAY_ITERATIONS;
        let step = STEP_START + (STEP_END - STEP_START) * t.min(1.0);

        let moved: Vec<(SurfacePoint, Vec3)> = (0..n)
            .into_par_iter()
            .map(|i| {
                if i < fixed {
                    return (points[i], Vec3::ZERO);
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
                if let Some(hit) = walls
                    .as_ref()
                    .and_then(|w| w.nearest(p, 0.5 * r, comp[i], |c| facing_weight(c) > 0.0, ni))
                {
                    force += wall_force(hit, p, face_n, r);
                }
                // Tangential part only: the walk keeps the point on the surface.
                force -= face_n * force.dot(face_n);
                let mut disp = force * (step * d_i * gain[i]);
                let len = disp.length();
                if len > MAX_STEP * d_i {
                    disp *= MAX_STEP * d_i / len;
                }
                let (t_new, bary) = walk(mesh, points[i].triangle, points[i].bary, disp);
                let q = position(mesh, t_new, bary);
                (
                    SurfacePoint {
                        triangle: t_new,
                        bary,
                    },
                    q - p,
                )
            })
            .collect();
        // Mean movement of all but the farthest-moving twentieth: a few hundred points
        // rocking across the folds of a badly triangulated model must not keep the rest
        // iterating (the polish deals with what they leave). Sorted, then summed in order:
        // the same rounding for any thread count.
        let mut lengths: Vec<f32> = moved.iter().map(|&(_, m)| m.length()).collect();
        lengths.par_sort_unstable_by(f32::total_cmp);
        let kept = &lengths[..n - n / 20];
        let total: f64 = kept.iter().map(|&m| m as f64).sum();
        // A point that turns back has overshot (typically rocking across a crease between
        // two triangles): halve its step. Steps recover while it keeps its direction.
        for ((g, last), &(_, m)) in gain.iter_mut().zip(&mut last_move).zip(&moved) {
            *g = if m.dot(*last) < 0.0 {
                (*g * 0.5).max(MIN_GAIN)
            } else {
                (*g * 1.25).min(1.0)
            };
            *last = m;
        }
        points = moved.into_iter().map(|(p, _)| p).collect();
        iterations += 1;
        // Points can get trapped in pairs on features smaller than the spacing (horn tips,
        // rims), where tangential repulsion cannot separate them. A few times during the run,
        // move one point of every such pair to the largest gap, then keep relaxing; but not
        // where that has stopped helping (pairs straddling the folds of a badly made model
        // form again wherever they are moved, and each move unsettles the points around).
        if params.density.is_none() && RELOCATE_AT.contains(&iterations) && relocating {
            let (moved, crowded) = relocate_crowded(
                mesh,
                &mut points,
                fixed,
                plain_spacing,
                params.seed ^ iterations as u64,
                crowded_before,
            );
            crowded_before = Some(crowded);
            relocating = moved > 0;
            if moved > 0 {
                lists = None;
            }
        }
        last_movement = (total / kept.len() as f64) as f32 / spacing;
        if last_movement < params.tolerance {
            converged = true;
            break;
        }
    }
    if params.density.is_none() {
        polish(mesh, &mut points, fixed, plain_spacing, params.seed);
    }
    Ok(Relaxation {
        points,
        spacing,
        iterations,
        last_movement: if iterations == 0 { 0.0 } else { last_movement },
        converged,
    })
}

/// Repulsion on the point at `p` (radius `r`, triangle normal `face_n`) from its mirror
/// image across the nearest rim, `2h` away for a point `h` from it: as strong as a
/// coincident neighbour on the rim itself, fading to nothing half a radius in, so that free
/// points keep off the rim row without being held away from it.
fn wall_force(hit: WallHit, p: Vec3, face_n: Vec3, r: f32) -> Vec3 {
    let h = (hit.point - p).dot(hit.out).max(0.0);
    let w = (1.0 - 2.0 * h / r).max(0.0);
    let inward = -hit.out - face_n * (-hit.out).dot(face_n);
    inward.normalize_or_zero() * (w * w)
}

/// Extra radius of the neighbour lists, as a fraction of the spacing. Small, since every
/// candidate costs a distance test each iteration, and the few points that outrun half of it
/// (rocking across a crease) are tracked on their own rather than forcing a rebuild.
const SKIN: f32 = 0.5;

/// Per-point neighbour lists in compressed rows, and the positions they were built at.
///
/// Between rebuilds, points that have moved more than half the skin ("escaped", typically a
/// few rocking across a crease) are tracked one by one instead of rebuilding every list:
/// their own rows are searched afresh each iteration, and every other point gets them as
/// extra neighbours. The others' rows stay valid, since two points that have each moved
/// less than half the skin were within the radius plus the skin at the build.
struct NeighbourLists {
    /// Each point's candidates at the build.
    rows: Rows,
    built_at: Vec<Vec3>,
    /// Grid over `built_at`.
    grid: PointGrid,
    /// Escaped points in the order they escaped, and each point's place in that list.
    escaped: Vec<u32>,
    escape_slot: Vec<u32>,
    /// Rows of the escaped points (in `escaped` order), searched at their current positions.
    fresh: Rows,
    /// For every point that has not escaped: the escaped points near it.
    extra: Rows,
}

/// Compressed rows: row `i` is `items[offsets[i]..offsets[i + 1]]`.
#[derive(Default)]
struct Rows {
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl Rows {
    fn new(rows: Vec<Vec<u32>>) -> Self {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0u32);
        for row in &rows {
            offsets.push(offsets[offsets.len() - 1] + row.len() as u32);
        }
        Rows {
            offsets,
            items: rows.into_iter().flatten().collect(),
        }
    }

    #[inline]
    fn row(&self, i: usize) -> &[u32] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
}

/// Not escaped (see [`NeighbourLists`]).
const STAYED: u32 = u32::MAX;

impl NeighbourLists {
    /// Lists of the points in the same component within `radius_factor · local[i] + skin` of
    /// every point `i`, in the order a grid of cell size `cell` visits them.
    fn new(
        pn: &[[Vec3; 2]],
        comp: &[u32],
        local: &[f32],
        radius_factor: f32,
        skin: f32,
        cell: f32,
    ) -> Self {
        let pos: Vec<Vec3> = pn.iter().map(|&[p, _]| p).collect();
        let grid = PointGrid::new(&pos, cell);
        let rows: Vec<Vec<u32>> = (0..pos.len())
            .into_par_iter()
            .map(|i| {
                let p = pos[i];
                let r = radius_factor * local[i] + skin;
                let mut row = Vec::with_capacity(32);
                grid.for_each_candidate_at(p, r, |j, pj| {
                    if pj.distance_squared(p) < r * r
                        && j as usize != i
                        && comp[j as usize] == comp[i]
                    {
                        row.push(j);
                    }
                });
                row
            })
            .collect();
        let n = pos.len();
        NeighbourLists {
            rows: Rows::new(rows),
            built_at: pos,
            grid,
            escaped: Vec::new(),
            escape_slot: vec![STAYED; n],
            fresh: Rows::default(),
            extra: Rows::default(),
        }
    }

    /// Calls `f` with every neighbour candidate of point `i` (a superset of the points
    /// within the repulsion radius), in an order that depends only on the positions.
    #[inline]
    fn for_each(&self, i: usize, mut f: impl FnMut(u32)) {
        let slot = self.escape_slot[i];
        // (row, how much of it lists build-time neighbours, which skip escaped points)
        let (built, rest): (&[u32], &[u32]) = if slot != STAYED {
            (&[], self.fresh.row(slot as usize))
        } else if self.escaped.is_empty() {
            (&[], self.rows.row(i))
        } else {
            (self.rows.row(i), self.extra.row(i))
        };
        // One loop, so that `f` (the force kernel) is inlined once rather than called.
        let n_built = built.len();
        for (k, &j) in built.iter().chain(rest).enumerate() {
            if k < n_built && self.escape_slot[j as usize] != STAYED {
                continue;
            }
            f(j);
        }
    }

    /// Brings the lists up to date with the points at `pn` for a uniform repulsion radius
    /// `r` and the lists' `skin`; returns `false` when so many points have escaped that a
    /// rebuild is cheaper.
    fn track_escapes(&mut self, pn: &[[Vec3; 2]], comp: &[u32], r: f32, skin: f32) -> bool {
        let n = pn.len();
        let limit = 0.25 * skin * skin;
        let newly: Vec<u32> = (0..n as u32)
            .into_par_iter()
            .filter(|&i| {
                self.escape_slot[i as usize] == STAYED
                    && pn[i as usize][0].distance_squared(self.built_at[i as usize]) > limit
            })
            .collect();
        if newly.is_empty() {
            // Escaped points moved: their rows are searched again below all the same.
            if self.escaped.is_empty() {
                return true;
            }
        }
        if self.escaped.len() + newly.len() > MAX_ESCAPED.max(n / 64) {
            return false;
        }
        for i in newly {
            self.escape_slot[i as usize] = self.escaped.len() as u32;
            self.escaped.push(i);
        }
        // Fresh rows: points that stayed, found around the escaped point's current position
        // in the build grid (they are within half the skin of their build positions), then
        // the other escaped points.
        let (grid, built_at, escaped, slot) =
            (&self.grid, &self.built_at, &self.escaped, &self.escape_slot);
        let rows: Vec<Vec<u32>> = escaped
            .par_iter()
            .map(|&e| {
                let e = e as usize;
                let p = pn[e][0];
                let mut row = Vec::with_capacity(32);
                let reach = r + 0.5 * skin;
                grid.for_each_candidate(p, reach, |j| {
                    let j = j as usize;
                    if slot[j] == STAYED
                        && comp[j] == comp[e]
                        && built_at[j].distance_squared(p) < reach * reach
                    {
                        row.push(j as u32);
                    }
                });
                for &o in escaped {
                    let o = o as usize;
                    if o != e && comp[o] == comp[e] && pn[o][0].distance_squared(p) < r * r {
                        row.push(o as u32);
                    }
                }
                row
            })
            .collect();
        // Extra rows: the escaped points near each point that stayed, in escape order.
        let mut counts = vec![0u32; n + 1];
        for row in &rows {
            for &j in row {
                if slot[j as usize] == STAYED {
                    counts[j as usize + 1] += 1;
                }
            }
        }
        for k in 0..n {
            counts[k + 1] += counts[k];
        }
        let mut fill = counts.clone();
        let mut extra = vec![0u32; counts[n] as usize];
        for (row, &e) in rows.iter().zip(escaped) {
            for &j in row {
                if slot[j as usize] == STAYED {
                    extra[fill[j as usize] as usize] = e;
                    fill[j as usize] += 1;
                }
            }
        }
        self.extra = Rows {
            offsets: counts,
            items: extra,
        };
        self.fresh = Rows::new(rows);
        true
    }
}

/// Escaped points tracked one by one at most (or a sixty-fourth of the points, if more)
/// before the neighbour lists are rebuilt (see [`NeighbourLists`]).
const MAX_ESCAPED: usize = 64;

/// Below this cosine between two triangle normals, points do not interact at all: they are on
/// opposite sides of a thin part (the two faces of a slab, across a leg).
pub(crate) const FACING_CUTOFF: f32 = -0.75;
/// From this cosine up, points interact fully. Between the two the weight rises linearly, so
/// that points crossing a sharp rim (e.g. a hoof's sole, at about 110°) see their neighbours
/// fade in and out instead of jumping, which would make them oscillate across the rim.
const FACING_FULL: f32 = -0.25;

/// Weight of the interaction between points on triangles whose normals have cosine `dot`.
#[inline]
pub(crate) fn facing_weight(dot: f32) -> f32 {
    ((dot - FACING_CUTOFF) / (FACING_FULL - FACING_CUTOFF)).clamp(0.0, 1.0)
}

/// Barycentric change for a displacement `v` in the plane of the triangle `[a, b, c]` (the
/// out-of-plane part of `v` is ignored by the least-squares solve).
#[inline]
fn bary_delta([a, b, c]: [Vec3; 3], v: Vec3) -> Option<[f32; 3]> {
    let (e1, e2) = (b - a, c - a);
    let (d00, d01, d11) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let denom = d00 * d11 - d01 * d01;
    if denom.is_nan() || denom <= 0.0 {
        return None;
    }
    let (v1, v2) = (v.dot(e1), v.dot(e2));
    let beta = (d11 * v1 - d01 * v2) / denom;
    let gamma = (d00 * v2 - d01 * v1) / denom;
    Some([-beta - gamma, beta, gamma])
}

/// Clamps barycentric weights to be non-negative and sum to one.
#[inline]
fn normalize_bary(b: [f32; 3]) -> [f32; 3] {
    let b = b.map(|x| x.max(0.0));
    let s = b[0] + b[1] + b[2];
    if s > 0.0 {
        b.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// Moves a surface point by the displacement `disp` (tangent to its triangle) along the
/// surface: straight within a triangle up to an edge, then on in the neighbouring triangle
/// with the remaining displacement rotated about the shared edge into that triangle's plane
/// (unfolding). Stops at boundary and non-manifold edges.
pub(crate) fn walk(mesh: &TriMesh, mut t: u32, bary: [f32; 3], mut disp: Vec3) -> (u32, [f32; 3]) {
    let mut lambda = normalize_bary(bary);
    let tris = mesh.triangles();
    let adjacency = mesh.adjacency();
    let positions = mesh.positions();
    for _ in 0..MAX_CROSSINGS {
        let corners = mesh.corners(t);
        let Some(dl) = bary_delta(corners, disp) else {
            break;
        };
        // Earliest edge crossing along the move: the first weight to reach zero.
        let mut exit = None;
        let mut s_exit = 1.0f32;
        for k in 0..3 {
            if dl[k] < 0.0 {
                let s = (-lambda[k] / dl[k]).max(0.0);
                if s < s_exit {
                    s_exit = s;
                    exit = Some(k);
                }
            }
        }
        let Some(k) = exit else {
            lambda = normalize_bary([0, 1, 2].map(|m| lambda[m] + dl[m]));
            break;
        };
        let mut at_edge = [0, 1, 2].map(|m| lambda[m] + s_exit * dl[m]);
        at_edge[k] = 0.0;
        lambda = normalize_bary(at_edge);
        let next = adjacency[t as usize][k];
        if next == NONE {
            break;
        }
        disp *= 1.0 - s_exit;
        // The shared edge runs from u to w; carry their weights over to the next triangle.
        let tri = tris[t as usize];
        let (u, w) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let (lu, lw) = (lambda[(k + 1) % 3], lambda[(k + 2) % 3]);
        let ntri = tris[next as usize];
        let mut nl = [0.0f32; 3];
        let mut opposite = 0;
        for m in 0..3 {
            if ntri[m] == u {
                nl[m] = lu;
            } else if ntri[m] == w {
                nl[m] = lw;
            } else {
                opposite = m;
            }
        }
        // Rotate the rest of the move about the edge: keep the along-edge part, and turn the
        // across-edge part to point into the next triangle, preserving length.
        let (pu, pw) = (positions[u as usize], positions[w as usize]);
        let e = (pw - pu).normalize_or_zero();
        let along = disp.dot(e);
        let across = (disp - along * e).length();
        let to_opp = positions[ntri[opposite] as usize] - pu;
        let inward = (to_opp - to_opp.dot(e) * e).normalize_or_zero();
        disp = along * e + across * inward;
        t = next;
        lambda = nl;
    }
    (t, lambda)
}

/// How many points of spacing `spacing` cover `area` in hexagonal packing (each takes
/// √0.75 · spacing²): the count a spacing target asks for.
pub fn hexagonal_count(area: f64, spacing: f64) -> usize {
    (area / (0.75f64.sqrt() * spacing.powi(2))).round() as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`probes`] draws its places in runs from jumped-ahead generators: that is the one
    /// sequence only if a sample takes exactly [`AreaSampler::DRAWS`] steps.
    #[test]
    fn samples_take_a_fixed_number_of_draws() {
        let mesh = crate::test_shapes::torus(1.0, 0.35, 24, 12).weld().unwrap();
        let sampler = AreaSampler::new(&mesh, |_| true);
        let mut one_by_one = Pcg64Mcg::seed_from_u64(5);
        let all: Vec<SurfacePoint> = (0..100).map(|_| sampler.sample(&mut one_by_one)).collect();
        for k in [0, 1, 37, 99] {
            let mut jumped = Pcg64Mcg::seed_from_u64(5);
            jumped.advance((AreaSampler::DRAWS * k) as u128);
            let p = sampler.sample(&mut jumped);
            assert_eq!((p.triangle, p.bary), (all[k].triangle, all[k].bary));
        }
    }
}
