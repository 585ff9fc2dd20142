//! Surface graphs: a triangle mesh over relaxed surface points whose edges follow the surface,
//! built as the dual of the (discrete) geodesic Voronoi diagram of the points, plus a fast
//! continuous map from the input surface onto that mesh.
//!
//! Construction ([`SurfaceGraph::new`]):
//!
//! 1. **Refinement.** A copy of the input mesh is refined by longest-edge bisection until no
//!    edge is longer than [`REFINE_EDGE`] times the point spacing and no refined triangle
//!    holds two points. Only coarse parts are refined, so the refined mesh has about the same
//!    number of vertices per point on any input (long slivers included). The bisections form
//!    a binary tree per input triangle, so a point given on the input mesh is found in the
//!    refined mesh by descending its tree.
//! 2. **Voronoi labelling.** A multi-source Dijkstra over refined edges (3D lengths) gives
//!    every refined vertex its nearest point along the surface. Because each vertex inherits
//!    its owner from a neighbour on its shortest-path tree and each point is seeded on the
//!    three (mutually adjacent) corners of its refined triangle, every cell is connected by
//!    construction; a point can only own nothing if other points won all its seed corners.
//! 3. **Dual faces.** Reading the cells as unions of barycentric vertex regions, every cell
//!    corner is the centroid of a refined triangle with three distinct owners, and has degree
//!    exactly three; such a triangle gives the graph face of its owners in corner order (so
//!    orientation follows the input). Equal triples are merged.
//! 4. **Repair.** The discrete cells can still violate the closed-ball property (two cells
//!    touching along two separate arcs, a Voronoi vertex of degree four split into crossing
//!    pairs, a cell squeezed to nothing). Faces on edges with more than two faces, edges whose
//!    two faces disagree in orientation, unexpected open edges, and the minor fans of
//!    non-manifold vertices are removed (edges first; vertex fans once the edges are clean),
//!    and the holes left behind are re-triangulated by a minimum-area dynamic programme that
//!    never duplicates an existing edge. The several boundary loops of one removed region
//!    (an annulus around a thin part, say) are first bridged into one keyhole loop, so that
//!    filling never cuts a part off. This repeats, each round removing a wider
//!    neighbourhood, until the mesh is clean. Points left without a face (cells squeezed out,
//!    or stranded inside a refilled hole) are then inserted by a 1→3 split of the nearest
//!    face, which keeps the Euler characteristic (on an open patch only into a face within
//!    `INSERT_REACH` (3) spacings: a point on a strip narrower than its cell stays without a
//!    face). The input's own boundaries (edges between cells that touch an input border)
//!    are left open, also where a removed region reached them: the filled loops follow the
//!    removed faces there, not the rest of the boundary.
//!
//! [`SurfaceGraph::locate`] then maps any input-surface point onto the graph surface.
//!
//! ```
//! use sdf_surface::{RelaxParams, SurfaceGraph, relax_points, test_shapes};
//!
//! let mesh = test_shapes::icosphere(1.0, 3).weld()?;
//! let relaxed = relax_points(&mesh, &RelaxParams::with_count(400))?;
//! let graph = SurfaceGraph::new(&mesh, &relaxed.points)?;
//! assert_eq!(graph.stats().edges_not_two_faces(), 0);
//! assert!(graph.stats().euler_matches());
//! let hit = graph.locate(0, [0.2, 0.3, 0.5]).expect("on the graph");
//! assert!((hit.bary.iter().sum::<f32>() - 1.0).abs() < 1e-5);
//! # Ok::<(), sdf_surface::Error>(())
//! ```

use std::cmp::Reverse;

use glam::Vec3;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::mesh::{NONE, TriMesh};
use crate::patch::Patches;
use crate::refine::{Refinement, clamp_bary, descend, descend_many, refine};
use crate::relax::SurfacePoint;

/// Longest refined edge as a fraction of the point spacing: 2–3 refined edges across a cell
/// (roughly 7–20 refined vertices per point, depending on how coarse the input is), enough for the discrete Voronoi cells to
/// have the right adjacency in almost all places (the repair handles the rest).
pub const REFINE_EDGE: f32 = 0.6;
/// Refined triangles allowed per point and per input triangle (the models in
/// `../shared/models` take 5–13). Where the target edge would take more (long slivers
/// multiply under bisection, so one vertex far from the rest of a model asks for billions),
/// the target is doubled until it fits; where even the input's own edges do not fit
/// (points piled up by a hostile texture state), [`SurfaceGraph::new`] fails with
/// [`Error::RefinementTooLarge`]. Either way work and memory stay proportional to points and
/// triangles.
pub const REFINE_BUDGET: usize = 64;
/// Most (points without a face × faces) the insertion of left-out points may scan.
const MAX_INSERT_WORK: u64 = 2_000_000_000;
/// A point left without a face on an open patch is inserted into the nearest face of its
/// patch only when that face's corners are at most this many spacings away (the median
/// edge is about 1.1 spacings, and the targets allow 3 medians).
const INSERT_REACH: f32 = 3.0;
/// Rounds of remove-and-refill repair before giving up.
const REPAIR_ROUNDS: usize = 6;
/// Restarts of the repair with wider clearing when it changed the topology.
const MAX_WIDEN: usize = 3;
/// One repair attempt: the faces, and the faces removed and added in how many rounds.
type Attempt = (Vec<[u32; 3]>, usize, usize, usize);
/// Largest hole the minimum-area triangulation fills (its cost is cubic in the size).
const MAX_HOLE: usize = 96;
/// A located point counts as inside a graph face when all its barycentrics are at least
/// `-LOCATE_EPS`.
const LOCATE_EPS: f32 = 1e-4;

/// Where a point of the input surface lands on the graph surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphLocation {
    /// Face of [`SurfaceGraph::mesh`].
    pub face: u32,
    /// Barycentric coordinates in that face (non-negative, summing to 1).
    pub bary: [f32; 3],
    /// The point on the piecewise-flat graph surface.
    pub position: Vec3,
}

/// Euler characteristic of one manifold patch of the input and of the graph over its
/// points. Patches are the components of the input cut at its non-manifold edges and
/// vertices (see the module documentation); on a manifold input they are its components
/// ([`TriMesh::components`]), numbered alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ComponentEuler {
    /// Patch number (the components' numbering on a manifold input).
    pub component: u32,
    /// `V − E + F` of the input patch.
    pub input: i64,
    /// `V − E + F` of the graph over the points of that component (points in no face are
    /// not counted; see [`GraphStats::isolated_points`]).
    pub graph: i64,
}

/// Figures describing a [`SurfaceGraph`] and its construction.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphStats {
    /// Number of points (graph vertices).
    pub points: usize,
    /// Deepest bisection level of the refinement.
    pub refinement_levels: u32,
    /// Vertices of the refined mesh.
    pub refined_vertices: usize,
    /// Triangles of the refined mesh.
    pub refined_triangles: usize,
    /// Points that own no refined vertex (all their seed corners went to other points).
    pub empty_cells: usize,
    /// Distinct dual faces before repair.
    pub dual_faces: usize,
    /// Edges of the dual faces that needed repair (overloaded, flipped or unexpectedly open).
    pub dual_defects: usize,
    /// Faces removed by the repair.
    pub removed_faces: usize,
    /// Faces added by hole filling and point insertion.
    pub added_faces: usize,
    /// Repair rounds that found something to fix.
    pub repair_rounds: usize,
    /// Points in no face of the final graph.
    pub isolated_points: usize,
    /// Graph faces.
    pub faces: usize,
    /// Graph edges.
    pub edges: usize,
    /// Edges with exactly one face.
    pub open_edges: usize,
    /// Edges with more than two faces.
    pub overloaded_edges: usize,
    /// Edges whose two faces run them in the same direction (inconsistent orientation).
    pub flipped_edges: usize,
    /// Euler characteristic per input component that holds points.
    pub components: Vec<ComponentEuler>,
    /// `valence_histogram[k]` points have `k` graph neighbours (the last bin collects all
    /// higher valences).
    pub valence_histogram: Vec<usize>,
}

impl GraphStats {
    /// Edges with a face count other than two (open plus overloaded).
    pub fn edges_not_two_faces(&self) -> usize {
        self.open_edges + self.overloaded_edges
    }

    /// Fraction of points with valence 4 to 8.
    pub fn valence_4_to_8(&self) -> f64 {
        let good: usize = self
            .valence_histogram
            .iter()
            .enumerate()
            .filter(|(k, _)| (4..=8).contains(k))
            .map(|(_, &n)| n)
            .sum();
        good as f64 / self.points.max(1) as f64
    }

    /// Whether every component's Euler characteristic matches the input's.
    pub fn euler_matches(&self) -> bool {
        self.components.iter().all(|c| c.input == c.graph)
    }
}

impl std::fmt::Display for GraphStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} points, {} faces, {} edges ({} open, {} overloaded, {} flipped), {} isolated, \
             {} empty cells; refined {} levels ({} vertices); {} dual faces ({} defect edges), \
             repair -{} +{} in {} rounds; valence 4..8 {:.2} %; chi",
            self.points,
            self.faces,
            self.edges,
            self.open_edges,
            self.overloaded_edges,
            self.flipped_edges,
            self.isolated_points,
            self.empty_cells,
            self.refinement_levels,
            self.refined_vertices,
            self.dual_faces,
            self.dual_defects,
            self.removed_faces,
            self.added_faces,
            self.repair_rounds,
            100.0 * self.valence_4_to_8()
        )?;
        for c in &self.components {
            write!(f, " [{}: {} vs {}]", c.component, c.graph, c.input)?;
        }
        Ok(())
    }
}

/// A triangle mesh over surface points whose edges follow the surface, with a map from the
/// input surface onto it. See the [module documentation](self) for the construction.
#[derive(Debug, Clone)]
pub struct SurfaceGraph {
    mesh: sdf_core::Mesh<Vec3>,
    points: Vec<SurfacePoint>,
    /// Bisection trees of the refinement (see `refine::Refinement::tree`).
    tree: Vec<u32>,
    /// Number of input triangles.
    roots: usize,
    /// Finest-level refined triangles (corner indices into the refined vertices).
    refined: Vec<[u32; 3]>,
    /// Refined vertex positions (on the input surface, which refinement does not change).
    refined_pos: Vec<Vec3>,
    /// Nearest point of every refined vertex ([`NONE`] where no point reaches).
    owner: Vec<u32>,
    /// Per graph face, precomputed projection data for [`SurfaceGraph::locate`].
    planes: Vec<FacePlane>,
    /// The same planes gathered around every graph vertex, [`LANES`] faces to a block:
    /// vertex `v`'s faces are in `fan_blocks[fan_start[v]..fan_start[v + 1]]`.
    fan_start: Vec<u32>,
    fan_blocks: Vec<PlaneBlock>,
    stats: GraphStats,
}

/// Projection of a point onto a face plane in three dot products: for `d = p − origin`,
/// the barycentrics of corners 1 and 2 are `d · gv` and `d · gw`, the plane distance `d · n`.
#[derive(Debug, Clone, Copy)]
struct FacePlane {
    origin: Vec3,
    gv: Vec3,
    gw: Vec3,
    n: Vec3,
}

impl FacePlane {
    /// `None` for a degenerate face (never located into).
    fn new([a, b, c]: [Vec3; 3]) -> Option<FacePlane> {
        let (e1, e2) = (b - a, c - a);
        let n = e1.cross(e2);
        let nn = n.length_squared();
        if nn <= 0.0 || !nn.is_finite() {
            return None;
        }
        // (d × e2) · n = d · (e2 × n) and (e1 × d) · n = d · (n × e1).
        Some(FacePlane {
            origin: a,
            gv: e2.cross(n) / nn,
            gw: n.cross(e1) / nn,
            n: n / nn.sqrt(),
        })
    }

    /// The plane of a degenerate face: every result is NaN, so it never wins.
    const DEGENERATE: FacePlane = FacePlane {
        origin: Vec3::ZERO,
        gv: Vec3::NAN,
        gw: Vec3::NAN,
        n: Vec3::ZERO,
    };

    /// Barycentrics of the projection of `p` and its signed distance to the plane.
    #[inline]
    fn project(&self, p: Vec3) -> ([f32; 3], f32) {
        let d = p - self.origin;
        let (v, w, h) = (d.dot(self.gv), d.dot(self.gw), d.dot(self.n));
        ([1.0 - v - w, v, w], h)
    }

    /// [`locate_key`] of `p` against face `f` (this plane).
    #[inline]
    fn key(&self, f: u32, p: Vec3) -> u64 {
        let (b, h) = self.project(p);
        locate_key(b[0].min(b[1]).min(b[2]), h, f)
    }
}

/// Faces per [`PlaneBlock`]: graph vertices have 4 to 8 faces almost everywhere.
const LANES: usize = 8;

/// The [`FacePlane`]s of up to [`LANES`] faces, component by component, so that
/// [`SurfaceGraph::locate`] tests them together (four at a time with SSE2 on x86-64). Unused
/// lanes hold a degenerate plane and face [`NONE`].
#[derive(Debug, Clone, Copy)]
struct PlaneBlock {
    origin: [[f32; LANES]; 3],
    gv: [[f32; LANES]; 3],
    gw: [[f32; LANES]; 3],
    n: [[f32; LANES]; 3],
    face: [u32; LANES],
}

impl PlaneBlock {
    fn new(faces: &[u32], planes: &[FacePlane]) -> PlaneBlock {
        let mut block = PlaneBlock {
            origin: [[0.0; LANES]; 3],
            gv: [[f32::NAN; LANES]; 3],
            gw: [[f32::NAN; LANES]; 3],
            n: [[0.0; LANES]; 3],
            face: [NONE; LANES],
        };
        for (i, &f) in faces.iter().enumerate() {
            let pl = &planes[f as usize];
            for c in 0..3 {
                block.origin[c][i] = pl.origin[c];
                block.gv[c][i] = pl.gv[c];
                block.gw[c][i] = pl.gw[c];
                block.n[c][i] = pl.n[c];
            }
            block.face[i] = f;
        }
        block
    }

    /// The smallest [`locate_key`] of `p` over the block's faces.
    #[inline]
    fn best_key(&self, p: Vec3) -> u64 {
        #[cfg(target_arch = "x86_64")]
        let rank = self.ranks_sse2(p);
        #[cfg(not(target_arch = "x86_64"))]
        let rank = self.ranks(p);
        let top = rank.iter().copied().min().unwrap_or(u32::MAX);
        let face = (0..LANES)
            .map(|i| if rank[i] == top { self.face[i] } else { NONE })
            .min()
            .unwrap_or(NONE);
        ((top as u64) << 32) | face as u64
    }

    /// [`locate_rank`] of `p` in every lane: the same arithmetic as [`FacePlane::key`], so
    /// the same bits.
    #[cfg(any(not(target_arch = "x86_64"), test))]
    fn ranks(&self, p: Vec3) -> [u32; LANES] {
        std::array::from_fn(|i| {
            let g = |a: &[[f32; LANES]; 3]| Vec3::new(a[0][i], a[1][i], a[2][i]);
            let d = p - g(&self.origin);
            let (v, w, h) = (d.dot(g(&self.gv)), d.dot(g(&self.gw)), d.dot(g(&self.n)));
            locate_rank((1.0 - v - w).min(v).min(w), h)
        })
    }

    /// [`PlaneBlock::ranks`] four lanes at a time with SSE2 (always there on x86-64): the
    /// same operations in the same order, so the same bits. (`f32::min` returns the other
    /// operand where one is NaN; `minps` returns the second, hence the blend.)
    #[cfg(target_arch = "x86_64")]
    #[inline]
    fn ranks_sse2(&self, p: Vec3) -> [u32; LANES] {
        use std::arch::x86_64::*;
        let mut rank = [0u32; LANES];
        // SAFETY: SSE2 is part of x86-64, and every load and store below addresses four
        // lanes `at..at + 4 <= LANES` of an array.
        unsafe {
            let min = |a: __m128, b: __m128| {
                let b_nan = _mm_cmpunord_ps(b, b);
                _mm_or_ps(_mm_and_ps(b_nan, a), _mm_andnot_ps(b_nan, _mm_min_ps(a, b)))
            };
            for at in (0..LANES).step_by(4) {
                let load = |a: &[f32; LANES]| _mm_loadu_ps(a[at..at + 4].as_ptr());
                let d = [0, 1, 2].map(|c| _mm_sub_ps(_mm_set1_ps(p[c]), load(&self.origin[c])));
                let dot = |g: &[[f32; LANES]; 3]| {
                    let xy =
                        _mm_add_ps(_mm_mul_ps(d[0], load(&g[0])), _mm_mul_ps(d[1], load(&g[1])));
                    _mm_add_ps(xy, _mm_mul_ps(d[2], load(&g[2])))
                };
                let (v, w, h) = (dot(&self.gv), dot(&self.gw), dot(&self.n));
                let m = min(min(_mm_sub_ps(_mm_sub_ps(_mm_set1_ps(1.0), v), w), v), w);
                let eps = _mm_set1_ps(-LOCATE_EPS);
                let (inside, outside) = (_mm_cmpge_ps(m, eps), _mm_cmplt_ps(m, eps));
                let h_abs = _mm_andnot_ps(_mm_set1_ps(-0.0), h);
                let all = _mm_castsi128_ps(_mm_set1_epi32(-1));
                let neither = _mm_andnot_ps(_mm_or_ps(inside, outside), all);
                let r = _mm_or_ps(
                    _mm_or_ps(_mm_and_ps(inside, h_abs), _mm_and_ps(outside, m)),
                    neither,
                );
                _mm_storeu_si128(rank[at..at + 4].as_mut_ptr().cast(), _mm_castps_si128(r));
            }
        }
        rank
    }
}

/// Order of candidates in [`SurfaceGraph::locate`] as one integer, smaller is better: faces
/// the point projects into (smallest barycentric `m ≥ −ε`) by distance `|h|` to their plane,
/// then the others by how far outside they are (`−m`, flagged by the top bit), then
/// degenerate faces (`u32::MAX`). Both quantities are non-negative, so their bit patterns
/// order like their values; the face index in the low half breaks ties.
#[inline]
fn locate_rank(m: f32, h: f32) -> u32 {
    // For m < −ε the bits of m are those of −m with the top bit set.
    if m >= -LOCATE_EPS {
        h.abs().to_bits()
    } else if m < -LOCATE_EPS {
        m.to_bits()
    } else {
        u32::MAX
    }
}

/// [`locate_rank`] with the face index below it.
#[inline]
fn locate_key(m: f32, h: f32, f: u32) -> u64 {
    ((locate_rank(m, h) as u64) << 32) | f as u64
}

#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

/// Vertex → triangle incidence in compressed rows.
fn incidence(nv: usize, tris: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>) {
    let mut off = vec![0u32; nv + 1];
    for t in tris {
        for &v in t {
            off[v as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        off[v + 1] += off[v];
    }
    let mut fill = off.clone();
    let mut list = vec![0u32; off[nv] as usize];
    for (i, t) in tris.iter().enumerate() {
        for &v in t {
            list[fill[v as usize] as usize] = i as u32;
            fill[v as usize] += 1;
        }
    }
    (off, list)
}

/// Multi-source Dijkstra: the nearest point (along refined edges, 3D lengths) of every
/// refined vertex. Ties go to the lower point index, so the result is deterministic: it is
/// the least fixed point of `(d, o)(v) = min(seed(v), min_u (d(u) + |uv|, o(u)))`, which any
/// label-correcting order reaches. That is what makes it parallel: the two halves of the
/// mesh either side of a median plane are searched at once, each on its own, and a second
/// search from the cut corrects the vertices that the other half reaches sooner (a band a
/// cell or so wide).
fn voronoi(r: &Refinement, seeds: &[(u32, Vec3)]) -> Vec<u32> {
    let n = r.positions.len();
    // Neighbour rows: every vertex's neighbours (each once) and the edge lengths, in flat
    // arrays, so the inner loop reads neighbours without going through the triangles.
    let mut noff = vec![0u32; n + 1];
    for t in &r.triangles {
        for &v in t {
            noff[v as usize + 1] += 2;
        }
    }
    for v in 0..n {
        noff[v + 1] += noff[v];
    }
    let mut fill = noff.clone();
    let mut twice = vec![0u32; noff[n] as usize];
    for &[a, b, c] in &r.triangles {
        for (v, x, y) in [(a, b, c), (b, c, a), (c, a, b)] {
            let at = fill[v as usize] as usize;
            twice[at] = x;
            twice[at + 1] = y;
            fill[v as usize] += 2;
        }
    }
    // Inside a surface every edge came twice, from both its triangles.
    let (mut off, mut nbr, mut len) = (Vec::with_capacity(n + 1), Vec::new(), Vec::new());
    off.push(0u32);
    let mut row = Vec::new();
    for v in 0..n {
        row.clear();
        row.extend_from_slice(&twice[noff[v] as usize..noff[v + 1] as usize]);
        row.sort_unstable();
        row.dedup();
        let pv = r.positions[v];
        nbr.extend_from_slice(&row);
        len.extend(row.iter().map(|&u| pv.distance(r.positions[u as usize])));
        off.push(nbr.len() as u32);
    }
    drop(twice);
    // Buckets of the search's queue: half the mean edge, so that most relaxations land in
    // a later bucket.
    let mean = len.iter().map(|&l| l as f64).sum::<f64>() / len.len().max(1) as f64;
    let rows = NeighbourRows {
        pos: &r.positions,
        off: &off,
        nbr: &nbr,
        len: &len,
        bucket: (0.5 * mean) as f32,
    };
    let mut label = Labels {
        dist: vec![f32::INFINITY; n],
        owner: vec![NONE; n],
    };
    let mut seeded = Vec::with_capacity(3 * seeds.len());
    for (i, &(ft, p)) in seeds.iter().enumerate() {
        for c in r.triangles[ft as usize] {
            if label.improve(c, r.positions[c as usize].distance(p), i as u32) {
                seeded.push(c);
            }
        }
    }
    let upper = upper_half(&r.positions);
    let halves = [false, true].map(|side| {
        seeded
            .iter()
            .copied()
            .filter(|&v| upper[v as usize] == side)
            .collect::<Vec<u32>>()
    });
    let search_half = |side: bool, starts: &[u32]| {
        let mut own = label.clone();
        rows.settle(&mut own, starts, |v| upper[v as usize] == side);
        own
    };
    let (lower, higher) = rayon::join(
        || search_half(false, &halves[0]),
        || search_half(true, &halves[1]),
    );
    for (v, &up) in upper.iter().enumerate() {
        let from = if up { &higher } else { &lower };
        label.dist[v] = from.dist[v];
        label.owner[v] = from.owner[v];
    }
    // The cut: every vertex that a neighbour across it reaches sooner restarts the search.
    let mut starts = Vec::new();
    for v in 0..n as u32 {
        for &u in rows.row(v) {
            if upper[u as usize] != upper[v as usize] && label.owner[u as usize] != NONE {
                let d = label.dist[u as usize] + rows.length(u, v);
                if label.improve(v, d, label.owner[u as usize]) {
                    starts.push(v);
                }
            }
        }
    }
    rows.settle(&mut label, &starts, |_| true);
    label.owner
}

/// Gives every refined vertex that no search reached (a patch without points: a part
/// smaller than the spacing, a fin, a crumb) the point nearest to it in space, so that the
/// pattern there is the one of the surface around it rather than nothing. Ties go to the
/// lower point.
fn adopt_unreached(owner: &mut [u32], refined: &[Vec3], points: &[Vec3], spacing: f32) {
    if !owner.contains(&NONE) || points.is_empty() {
        return;
    }
    let cell = spacing.max(f32::MIN_POSITIVE);
    let key = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut grid: std::collections::HashMap<glam::IVec3, Vec<u32>> =
        std::collections::HashMap::new();
    let (mut lo, mut hi) = (glam::IVec3::MAX, glam::IVec3::MIN);
    for (i, &p) in points.iter().enumerate() {
        let k = key(p);
        lo = lo.min(k);
        hi = hi.max(k);
        grid.entry(k).or_default().push(i as u32);
    }
    let unreached: Vec<usize> = (0..owner.len()).filter(|&v| owner[v] == NONE).collect();
    let found: Vec<u32> = unreached
        .par_iter()
        .map(|&v| {
            let p = refined[v];
            let home = key(p);
            // Rings of cells around home until the best so far is nearer than any cell left.
            let reach = (hi - home).max(home - lo).max_element().max(0) + 1;
            let mut best = (f32::INFINITY, NONE);
            for r in 0..=reach {
                if best.0 <= (r - 1).max(0) as f32 * cell {
                    break;
                }
                // Far from every point (a vertex a million spacings out): once a ring has
                // visited more cells than there are points, one pass over the points is cheaper.
                if (2 * r as i64 + 1).pow(3) > 8 * points.len() as i64 {
                    for (i, q) in points.iter().enumerate() {
                        let d = p.distance(*q);
                        if d < best.0 || (d == best.0 && (i as u32) < best.1) {
                            best = (d, i as u32);
                        }
                    }
                    break;
                }
                for x in -r..=r {
                    for y in -r..=r {
                        for z in -r..=r {
                            if x.abs().max(y.abs()).max(z.abs()) != r {
                                continue;
                            }
                            let Some(list) = grid.get(&(home + glam::IVec3::new(x, y, z))) else {
                                continue;
                            };
                            for &i in list {
                                let d = p.distance(points[i as usize]);
                                if d < best.0 || (d == best.0 && i < best.1) {
                                    best = (d, i);
                                }
                            }
                        }
                    }
                }
            }
            best.1
        })
        .collect();
    for (&v, o) in unreached.iter().zip(found) {
        owner[v] = o;
    }
}

/// Distances and owners of the Voronoi search.
#[derive(Clone)]
struct Labels {
    dist: Vec<f32>,
    owner: Vec<u32>,
}

impl Labels {
    /// Takes `(d, o)` at `v` if it is lexicographically smaller than what `v` has.
    #[inline]
    fn improve(&mut self, v: u32, d: f32, o: u32) -> bool {
        let v = v as usize;
        if d < self.dist[v] || (d == self.dist[v] && o < self.owner[v]) {
            self.dist[v] = d;
            self.owner[v] = o;
            true
        } else {
            false
        }
    }
}

/// The refined mesh's vertex adjacency, as rows of one flat array, with edge lengths.
struct NeighbourRows<'a> {
    pos: &'a [Vec3],
    off: &'a [u32],
    nbr: &'a [u32],
    /// `len[k]`: distance from the row's vertex to `nbr[k]`.
    len: &'a [f32],
    /// Width of the search queue's distance buckets.
    bucket: f32,
}

impl NeighbourRows<'_> {
    #[inline]
    fn row(&self, v: u32) -> &[u32] {
        &self.nbr[self.off[v as usize] as usize..self.off[v as usize + 1] as usize]
    }

    #[inline]
    fn length(&self, u: u32, v: u32) -> f32 {
        self.pos[u as usize].distance(self.pos[v as usize])
    }

    /// Label-correcting search from `starts` (whose labels are set), over the vertices
    /// `within` accepts, until no label improves. The labels it ends with do not depend on
    /// the order vertices are taken in, so the queue is a bucket queue: vertices roughly in
    /// distance order (by buckets of `bucket`), any order within a bucket, a vertex whose
    /// label improved after it was taken taken again.
    fn settle(&self, label: &mut Labels, starts: &[u32], within: impl Fn(u32) -> bool) {
        // Buckets far out (a seed alone on a large part) share the last one: still correct.
        const MAX_BUCKETS: usize = 1 << 20;
        let inv = 1.0 / self.bucket.max(f32::MIN_POSITIVE);
        let bucket_of = |d: f32| ((d * inv) as usize).min(MAX_BUCKETS - 1);
        // (distance bits, vertex): an entry is stale once the vertex's distance changed.
        let mut buckets: Vec<Vec<(u32, u32)>> = Vec::new();
        let push = |buckets: &mut Vec<Vec<(u32, u32)>>, d: f32, v: u32| {
            let b = bucket_of(d);
            if b >= buckets.len() {
                buckets.resize_with(b + 1, Vec::new);
            }
            buckets[b].push((d.to_bits(), v));
        };
        for &v in starts {
            push(&mut buckets, label.dist[v as usize], v);
        }
        // Pushes never go below the bucket being emptied: a vertex's neighbours get at least
        // its own distance. Starts may lie anywhere, so the scan begins at the first.
        let mut current = 0;
        while current < buckets.len() {
            let Some((bits, v)) = buckets[current].pop() else {
                current += 1;
                continue;
            };
            let (d, o) = (label.dist[v as usize], label.owner[v as usize]);
            if bits != d.to_bits() {
                continue;
            }
            let (lo, hi) = (
                self.off[v as usize] as usize,
                self.off[v as usize + 1] as usize,
            );
            for (&u, &l) in self.nbr[lo..hi].iter().zip(&self.len[lo..hi]) {
                if within(u) && label.improve(u, d + l, o) {
                    push(&mut buckets, d + l, u);
                }
            }
        }
    }
}

/// Which side of the median plane across the longest axis of the bounding box each point
/// lies on (ties by index, so the halves are even and fixed by the input alone).
fn upper_half(pos: &[Vec3]) -> Vec<bool> {
    let (lo, hi) = pos.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let axis = (hi - lo).max_position();
    let mut order: Vec<(f32, u32)> = pos
        .iter()
        .enumerate()
        .map(|(i, p)| (p[axis], i as u32))
        .collect();
    let mut upper = vec![false; pos.len()];
    if order.is_empty() {
        return upper;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for &(_, i) in &order[mid..] {
        upper[i as usize] = true;
    }
    upper
}

/// Rotation of an oriented triangle that puts its smallest vertex first.
#[inline]
fn canonical(f: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| f[k]).unwrap_or(0);
    [f[k], f[(k + 1) % 3], f[(k + 2) % 3]]
}

/// Per-edge face counts of a face list: `(open, overloaded, flipped, edges)`, where open
/// counts only edges that are not allowed to be open (not between two border points) when
/// `border` is given, otherwise all.
struct EdgeCensus {
    edges: usize,
    open: usize,
    /// Open edges between two border points (the input's own boundary).
    allowed_open: usize,
    overloaded: usize,
    flipped: usize,
    /// Faces touching an edge that must be fixed.
    bad_faces: Vec<bool>,
}

fn census(faces: &[[u32; 3]], border: Option<&[bool]>) -> EdgeCensus {
    // (undirected key, forward?, face)
    let mut he: Vec<(u64, bool, u32)> = faces
        .par_iter()
        .enumerate()
        .flat_map_iter(|(f, t)| {
            (0..3).map(move |k| {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                (edge_key(a, b), a < b, f as u32)
            })
        })
        .collect();
    he.par_sort_unstable();
    let mut c = EdgeCensus {
        edges: 0,
        open: 0,
        allowed_open: 0,
        overloaded: 0,
        flipped: 0,
        bad_faces: vec![false; faces.len()],
    };
    for g in he.chunk_by(|x, y| x.0 == y.0) {
        c.edges += 1;
        let bad = match g.len() {
            1 => {
                let (a, b) = ((g[0].0 >> 32) as usize, (g[0].0 as u32) as usize);
                let allowed = border.is_some_and(|bd| bd[a] && bd[b]);
                c.open += 1;
                c.allowed_open += allowed as usize;
                !allowed
            }
            2 => {
                let flipped = g[0].1 == g[1].1;
                c.flipped += flipped as usize;
                flipped
            }
            _ => {
                c.overloaded += 1;
                true
            }
        };
        if bad {
            for &(_, _, f) in g {
                c.bad_faces[f as usize] = true;
            }
        }
    }
    c
}

/// Marks the faces of all fans but the largest at every vertex whose faces do not form a
/// single fan (a cycle or one open chain of faces sharing edges).
fn mark_nonmanifold_vertices(nv: usize, faces: &[[u32; 3]], bad: &mut [bool]) {
    let (off, list) = incidence(nv, faces);
    let marks: Vec<Vec<u32>> = (0..nv)
        .into_par_iter()
        .map(|v| {
            let star = &list[off[v] as usize..off[v + 1] as usize];
            if star.len() < 2 {
                return Vec::new();
            }
            // Link edge of each face: the two other vertices in rotation order.
            let link = |f: u32| {
                let t = faces[f as usize];
                let k = t.iter().position(|&x| x == v as u32).unwrap_or(0);
                (t[(k + 1) % 3], t[(k + 2) % 3])
            };
            // Fans = connected components of faces sharing a link vertex.
            let m = star.len();
            let mut fan = vec![usize::MAX; m];
            let mut sizes = Vec::new();
            for s in 0..m {
                if fan[s] != usize::MAX {
                    continue;
                }
                let id = sizes.len();
                sizes.push(0usize);
                let mut stack = vec![s];
                fan[s] = id;
                while let Some(i) = stack.pop() {
                    sizes[id] += 1;
                    let (a, b) = link(star[i]);
                    for j in 0..m {
                        if fan[j] == usize::MAX {
                            let (c, d) = link(star[j]);
                            if c == a || c == b || d == a || d == b {
                                fan[j] = id;
                                stack.push(j);
                            }
                        }
                    }
                }
            }
            // A fan is also broken if a link vertex starts or ends more than one link edge.
            let links: Vec<(u32, u32)> = star.iter().map(|&f| link(f)).collect();
            let broken = sizes.len() > 1
                || links
                    .iter()
                    .enumerate()
                    .any(|(i, &(a, b))| links[i + 1..].iter().any(|&(c, d)| a == c || b == d));
            if !broken {
                return Vec::new();
            }
            if sizes.len() == 1 {
                // One fan that pinches or folds: remove the whole star.
                return star.to_vec();
            }
            let keep = (0..sizes.len())
                .max_by_key(|&k| (sizes[k], Reverse(k)))
                .unwrap_or(0);
            (0..m)
                .filter(|&i| fan[i] != keep)
                .map(|i| star[i])
                .collect()
        })
        .collect();
    for f in marks.into_iter().flatten() {
        bad[f as usize] = true;
    }
}

/// Closed loops around the holes the `removed` faces leave in `faces` (the faces kept),
/// oriented so that filling triangles `(l_i, l_j, l_k)` with `i < j < k` continue the
/// surrounding orientation. Loops that pass a vertex twice are split there into simple loops.
///
/// A loop is the boundary of the removed region, not of the hole in what is kept: where
/// the region reached the input's boundary (an open edge between border points), the loop
/// follows the removed faces' own edges there, and the rest of that boundary stays out of
/// it. Otherwise a region removed next to a boundary opens its hole into the boundary loop
/// and the loop runs on round the whole boundary (the end of a tube, an input hole, a
/// crack), which its filling would cap with faces across the air.
fn hole_loops(faces: &[[u32; 3]], removed: &[[u32; 3]], border: &[bool]) -> Vec<Vec<u32>> {
    let half_edges = |f: &[[u32; 3]]| {
        let mut he: Vec<(u32, u32)> = f
            .iter()
            .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
            .collect();
        he.sort_unstable();
        he
    };
    let he = half_edges(faces);
    let has = |a: u32, b: u32| he.binary_search(&(a, b)).is_ok();
    // The input's boundary as it was before the removal: edges between border points with
    // one face.
    let mut before: Vec<u64> = he
        .iter()
        .chain(&half_edges(removed))
        .map(|&(a, b)| edge_key(a, b))
        .collect();
    before.sort_unstable();
    let boundary: Vec<u64> = before
        .chunk_by(|x, y| x == y)
        .filter(|g| {
            let (a, b) = ((g[0] >> 32) as usize, (g[0] as u32) as usize);
            g.len() == 1 && border[a] && border[b]
        })
        .map(|g| g[0])
        .collect();
    let on_boundary = |a: u32, b: u32| boundary.binary_search(&edge_key(a, b)).is_ok();
    // Hole half-edges run opposite to the kept half-edges without a twin (the input's
    // boundary left out), and along the removed faces' half-edges on that boundary.
    let mut open: Vec<(u32, u32)> = he
        .iter()
        .filter(|&&(a, b)| !has(b, a) && !on_boundary(a, b))
        .map(|&(a, b)| (b, a))
        .chain(
            removed
                .iter()
                .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
                .filter(|&(a, b)| on_boundary(a, b)),
        )
        .collect();
    open.sort_unstable();
    let mut used = vec![false; open.len()];
    let mut loops = Vec::new();
    for s in 0..open.len() {
        if used[s] {
            continue;
        }
        let mut path = vec![open[s].0];
        used[s] = true;
        let mut cur = open[s].1;
        let mut closed = false;
        for _ in 0..open.len() {
            if let Some(k) = path.iter().position(|&x| x == cur) {
                // Closed a (sub-)loop: cut it off and continue with the rest.
                let sub: Vec<u32> = path.split_off(k);
                loops.push(sub);
                if path.is_empty() {
                    closed = true;
                    break;
                }
            }
            path.push(cur);
            let lo = open.partition_point(|e| e.0 < cur);
            let Some(next) = (lo..open.len())
                .take_while(|&i| open[i].0 == cur)
                .find(|&i| !used[i])
            else {
                break;
            };
            used[next] = true;
            cur = open[next].1;
        }
        let _ = closed;
    }
    // The input's own boundaries stay open: drop loops running only between border points.
    loops.retain(|l| {
        l.len() >= 3
            && (0..l.len())
                .any(|i| !(border[l[i] as usize] && border[l[(i + 1) % l.len()] as usize]))
    });
    loops
}

/// Minimum-area triangulation of a hole loop that adds no edge already in `existing`
/// (sorted undirected keys). `None` if the loop is too large or no such triangulation exists.
fn fill_hole(lp: &[u32], pos: &[Vec3], existing: &[u64]) -> Option<Vec<[u32; 3]>> {
    let n = lp.len();
    if !(3..=MAX_HOLE).contains(&n) {
        return None;
    }
    let p = |i: usize| pos[lp[i] as usize];
    let allowed = |i: usize, j: usize| {
        // Loop edges exist already; chords must be new and join distinct vertices.
        j == i + 1
            || (i == 0 && j == n - 1)
            || (lp[i] != lp[j] && existing.binary_search(&edge_key(lp[i], lp[j])).is_err())
    };
    let inf = f32::INFINITY;
    let mut cost = vec![inf; n * n];
    let mut split = vec![0usize; n * n];
    for i in 0..n - 1 {
        cost[i * n + i + 1] = 0.0;
    }
    for len in 2..n {
        for i in 0..n - len {
            let j = i + len;
            if !allowed(i, j) {
                continue;
            }
            for k in i + 1..j {
                let (a, b) = (cost[i * n + k], cost[k * n + j]);
                if a == inf || b == inf || lp[i] == lp[k] || lp[k] == lp[j] {
                    continue;
                }
                let area = (p(k) - p(i)).cross(p(j) - p(i)).length();
                let c = a + b + area;
                if c < cost[i * n + j] {
                    cost[i * n + j] = c;
                    split[i * n + j] = k;
                }
            }
        }
    }
    if cost[n - 1] == inf {
        return None;
    }
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let k = split[i * n + j];
        out.push([lp[i], lp[k], lp[j]]);
        stack.push((i, k));
        stack.push((k, j));
    }
    Some(out)
}

/// Removes broken faces and refills the holes until the face list is a clean manifold (or
/// the rounds run out). Returns (removed, added, rounds).
fn repair(
    faces: &mut Vec<[u32; 3]>,
    pos: &[Vec3],
    border: &[bool],
    widen: usize,
) -> (usize, usize, usize) {
    let nv = pos.len();
    let (mut removed, mut added, mut rounds) = (0, 0, 0);
    for round in 0..REPAIR_ROUNDS {
        let mut bad = census(faces, Some(border)).bad_faces;
        // Broken edges first: removing only their faces keeps the holes small disks, whose
        // filling cannot change the topology. Vertex fans are checked once the edges are fine.
        if !bad.iter().any(|&b| b) {
            mark_nonmanifold_vertices(nv, faces, &mut bad);
            if !bad.iter().any(|&b| b) {
                break;
            }
        }
        rounds += 1;
        // Later rounds clear a wider area: the faces sharing a vertex with a broken face.
        for _ in 0..round + widen {
            let mut hot = vec![false; nv];
            for (f, t) in faces.iter().enumerate() {
                if bad[f] {
                    for &v in t {
                        hot[v as usize] = true;
                    }
                }
            }
            for (f, t) in faces.iter().enumerate() {
                if t.iter().any(|&v| hot[v as usize]) {
                    bad[f] = true;
                }
            }
        }
        // Removed regions: faces joined by shared vertices. A region whose boundary has
        // several loops (an annulus around a thin part that only a few cells span, say)
        // must stay connected: filling each loop as its own disk would cut the part off and
        // change the Euler characteristic. So the loops of a region are bridged into one
        // (keyhole) loop first, nearest vertices first, and filled as one disk.
        let mut region: Vec<u32> = (0..nv as u32).collect();
        fn root(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                let up = p[p[x as usize] as usize];
                p[x as usize] = up;
                x = up;
            }
            x
        }
        for (f, t) in faces.iter().enumerate() {
            if bad[f] {
                let r0 = root(&mut region, t[0]);
                for &v in &t[1..] {
                    let r = root(&mut region, v);
                    let (lo, hi) = (r0.min(r), r0.max(r));
                    region[hi as usize] = lo;
                }
            }
        }
        let mut gone = Vec::new();
        let mut k = 0;
        faces.retain(|&t| {
            k += 1;
            if bad[k - 1] {
                gone.push(t);
            }
            !bad[k - 1]
        });
        removed += gone.len();
        let mut loops = hole_loops(faces, &gone, border);
        let roots: Vec<u32> = loops.iter().map(|l| root(&mut region, l[0])).collect();
        let mut bridges: Vec<u64> = Vec::new();
        let mut merged: Vec<Vec<u32>> = Vec::new();
        let mut taken = vec![false; loops.len()];
        for a in 0..loops.len() {
            if taken[a] {
                continue;
            }
            taken[a] = true;
            let mut lp = std::mem::take(&mut loops[a]);
            // Join the other loops of the region one by one, nearest first.
            loop {
                let mut best: Option<(f32, usize, usize, usize)> = None;
                for b in (a + 1..loops.len()).filter(|&b| !taken[b] && roots[b] == roots[a]) {
                    for (i, &x) in lp.iter().enumerate() {
                        for (j, &y) in loops[b].iter().enumerate() {
                            let d = pos[x as usize].distance(pos[y as usize]);
                            if x != y && best.is_none_or(|bd| d < bd.0) {
                                best = Some((d, b, i, j));
                            }
                        }
                    }
                }
                let Some((_, b, bi, bj)) = best else {
                    break;
                };
                taken[b] = true;
                let l2 = std::mem::take(&mut loops[b]);
                bridges.push(edge_key(lp[bi], l2[bj]));
                let mut joined: Vec<u32> =
                    (0..=lp.len()).map(|k| lp[(bi + k) % lp.len()]).collect();
                joined.extend((0..=l2.len()).map(|k| l2[(bj + k) % l2.len()]));
                lp = joined;
            }
            merged.push(lp);
        }
        let loops = merged;
        let mut existing: Vec<u64> = faces
            .iter()
            .flat_map(|t| (0..3).map(move |k| edge_key(t[k], t[(k + 1) % 3])))
            .collect();
        existing.extend(&bridges);
        existing.sort_unstable();
        existing.dedup();
        for lp in loops {
            if let Some(new) = fill_hole(&lp, pos, &existing) {
                for t in &new {
                    for k in 0..3 {
                        let key = edge_key(t[k], t[(k + 1) % 3]);
                        if let Err(at) = existing.binary_search(&key) {
                            existing.insert(at, key);
                        }
                    }
                }
                added += new.len();
                faces.extend(new);
            }
        }
    }
    (removed, added, rounds)
}

/// Barycentrics of the projection of `p` onto the plane of triangle `[a, b, c]`, and the
/// signed distance to the plane (`None` for a degenerate triangle).
#[inline]
fn project(p: Vec3, [a, b, c]: [Vec3; 3]) -> Option<([f32; 3], f32)> {
    let (e1, e2, d) = (b - a, c - a, p - a);
    let n = e1.cross(e2);
    let nn = n.length_squared();
    if nn <= 0.0 || !nn.is_finite() {
        return None;
    }
    // Sub-triangle areas against the normal give the barycentrics of the projected point.
    let v = d.cross(e2).dot(n) / nn;
    let w = e1.cross(d).dot(n) / nn;
    let h = d.dot(n) / nn.sqrt();
    Some(([1.0 - v - w, v, w], h))
}

/// The refinement for points `spacing` apart, with a coarser target edge where the
/// budget ([`REFINE_BUDGET`]) needs it.
fn refine_within_budget(
    mesh: &Patches,
    spacing: f32,
    points: &[(u32, [f32; 3])],
) -> Result<Refinement> {
    let max_triangles = REFINE_BUDGET.saturating_mul(points.len() + mesh.triangle_count());
    let longest = mesh
        .triangles
        .iter()
        .flat_map(|t| {
            let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
            [a.distance(b), b.distance(c), c.distance(a)]
        })
        .fold(0.0f32, f32::max);
    let mut edge = REFINE_EDGE * spacing;
    loop {
        if let Some(r) = refine(mesh, edge, points, max_triangles) {
            return Ok(r);
        }
        // Past the longest input edge a longer target changes nothing.
        if edge >= longest || !edge.is_finite() {
            return Err(Error::RefinementTooLarge {
                points: points.len(),
                triangles: mesh.triangle_count(),
                budget: max_triangles,
            });
        }
        edge *= 2.0;
    }
}

impl SurfaceGraph {
    /// Builds the graph of `points` on `mesh`. Errors if there are no points, a point's
    /// triangle is not in the mesh, or the graph cannot be built as a mesh.
    pub fn new(mesh: &TriMesh, points: &[SurfacePoint]) -> Result<SurfaceGraph> {
        if points.is_empty() {
            return Err(Error::TooFewPoints(0));
        }
        if points.len() >= NONE as usize {
            return Err(Error::TooLarge(points.len()));
        }
        let nt = mesh.triangle_count();
        for (i, p) in points.iter().enumerate() {
            if p.triangle as usize >= nt {
                return Err(Error::PointOutOfRange {
                    point: i,
                    triangle: p.triangle,
                    triangle_count: nt,
                });
            }
            if !p.bary.iter().all(|b| b.is_finite()) {
                return Err(Error::InvalidParameter(
                    "surface point barycentrics must be finite",
                ));
            }
        }
        let np = points.len();
        let spacing = crate::hexagonal_spacing(mesh.total_area(), np);
        let on_input: Vec<(u32, [f32; 3])> = points.iter().map(|p| (p.triangle, p.bary)).collect();
        // The input's Euler characteristics on the other core while the refinement runs.
        let patches = Patches::new(mesh);
        let (input, r) = rayon::join(
            || patches.euler(),
            || refine_within_budget(&patches, spacing, &on_input),
        );
        let r = r?;
        let pos: Vec<Vec3> = points
            .iter()
            .map(|p| {
                let [a, b, c] = mesh.corners(p.triangle);
                let w = clamp_bary(p.bary);
                a * w[0] + b * w[1] + c * w[2]
            })
            .collect();
        let seeds: Vec<(u32, Vec3)> = points
            .iter()
            .zip(&pos)
            .map(|(p, &x)| (descend(&r.tree, p.triangle, p.bary).0, x))
            .collect();
        // Dual faces come from the search's owners only; `owner` (what `locate` reads)
        // also covers what the search did not reach.
        let reached = voronoi(&r, &seeds);
        let mut owner = reached.clone();
        adopt_unreached(&mut owner, &r.positions, &pos, spacing);

        let mut owned = vec![false; np];
        let mut border_point = vec![false; np];
        for (v, &o) in reached.iter().enumerate() {
            if o != NONE {
                owned[o as usize] = true;
                border_point[o as usize] |= r.border[v];
            }
        }
        let empty_cells = owned.iter().filter(|&&o| !o).count();

        let mut faces: Vec<[u32; 3]> = r
            .triangles
            .par_iter()
            .filter_map(|t| {
                let o = t.map(|v| reached[v as usize]);
                (o[0] != o[1] && o[1] != o[2] && o[0] != o[2] && !o.contains(&NONE))
                    .then(|| canonical(o))
            })
            .collect();
        drop(reached);
        faces.par_sort_unstable();
        faces.dedup();
        let dual_faces = faces.len();
        let dual_defects = {
            let c = census(&faces, Some(&border_point));
            c.overloaded + c.flipped + c.open - c.allowed_open
        };

        // The repair can still change the topology where several broken spots lie close
        // together on a thin part; then it starts over from the dual faces, clearing a wider
        // neighbourhood of every broken face.
        let dual = faces;
        // Only closed patches count: on an open one, holes smaller than the spacing (a
        // slit, a missing face) cannot appear in the graph, so its Euler characteristic is
        // out of reach and widening the repair would only clear more.
        let mut closed = vec![true; patches.count];
        for (t, adj) in patches.adjacency.iter().enumerate() {
            if adj.contains(&NONE) {
                closed[patches.patch[t] as usize] = false;
            }
        }
        let mut widen = 0;
        // The attempt whose closed patches' Euler characteristics are closest to the
        // input's, first found first: an input whose own characteristic no graph can have (two sheets pinched at
        // one vertex, say) must not be repaired ever wider until little is left.
        let mut best: Option<(i64, Attempt)> = None;
        let (faces, removed, added, rounds) = loop {
            let mut faces = dual.clone();
            let (mut removed, mut added, mut rounds) =
                repair(&mut faces, &pos, &border_point, widen);
            // Points left out: insert each into the nearest face (1→3 split), then tidy up.
            let mut in_face = vec![false; np];
            for t in &faces {
                for &v in t {
                    in_face[v as usize] = true;
                }
            }
            // Each insertion scans the faces: far too many points without one (a hostile
            // state piling points up) would take hours.
            let missing = in_face.iter().filter(|&&x| !x).count();
            if missing as u64 * faces.len() as u64 > MAX_INSERT_WORK {
                return Err(Error::GraphMesh(format!(
                    "{missing} of {np} points have no face (are many points piled up in one place?)"
                )));
            }
            let mut inserted = false;
            for i in 0..np {
                if in_face[i] {
                    continue;
                }
                let comp = patches.patch[points[i].triangle as usize];
                let best = faces
                    .iter()
                    .enumerate()
                    .filter(|(_, t)| patches.patch[points[t[0] as usize].triangle as usize] == comp)
                    .filter_map(|(f, t)| {
                        // Nearest face by true distance to its clamped projection (a plane far
                        // away may pass close to the point).
                        let corners = t.map(|v| pos[v as usize]);
                        let (b, _) = project(pos[i], corners)?;
                        let b = clamp_bary(b);
                        let q = corners[0] * b[0] + corners[1] * b[1] + corners[2] * b[2];
                        Some((f, q.distance(pos[i])))
                    })
                    .min_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
                // On an open patch, a face farther off (from a strip narrower than a cell,
                // whose chain of cells makes no face) would join the point to it by edges
                // across the air: the point stays without a face, for the fitting to drop.
                // Closed patches keep every point (their topology is the target, and thin
                // tubes get points from the fitting instead).
                let reach = INSERT_REACH * spacing;
                let near = |f: usize| {
                    closed[comp as usize]
                        || faces[f]
                            .iter()
                            .all(|&v| pos[v as usize].distance(pos[i]) <= reach)
                };
                if let Some((f, _)) = best.filter(|&(f, _)| near(f)) {
                    let [a, b, c] = faces[f];
                    let v = i as u32;
                    faces[f] = [a, b, v];
                    faces.push([b, c, v]);
                    faces.push([c, a, v]);
                    added += 2;
                    inserted = true;
                }
            }
            if inserted {
                let (r2, a2, n2) = repair(&mut faces, &pos, &border_point, widen);
                removed += r2;
                added += a2;
                rounds += n2;
            }
            let mismatch: i64 = {
                let mut in_face = vec![false; np];
                for t in &faces {
                    for &v in t {
                        in_face[v as usize] = true;
                    }
                }
                component_euler(&patches.patch, &input, points, &faces, &in_face)
                    .iter()
                    .filter(|c| closed[c.component as usize])
                    .map(|c| (c.input - c.graph).abs())
                    .sum()
            };
            let done = mismatch == 0 || !(removed > 0 || inserted);
            if best.as_ref().is_none_or(|(m, _)| mismatch < *m) {
                best = Some((mismatch, (faces, removed, added, rounds)));
            }
            if done || widen == MAX_WIDEN {
                break best.expect("set above").1;
            }
            widen += 1;
        };
        let mut faces = faces;
        // A stable order makes the face numbering independent of how the repair went.
        for f in &mut faces {
            *f = canonical(*f);
        }
        faces.sort_unstable();
        if faces.is_empty() {
            // Seen on a fold whose two sides are wound oppositely: no texture could be
            // evaluated anywhere, so say so here rather than bake nothing.
            return Err(Error::GraphMesh(
                "no triangle of the graph survived its repair (is the model wound consistently?)"
                    .into(),
            ));
        }

        // Valences and per-component Euler characteristics; the mesh is built meanwhile.
        let mut in_face = vec![false; np];
        for t in &faces {
            for &v in t {
                in_face[v as usize] = true;
            }
        }
        let ((c, components), graph) = rayon::join(
            || {
                let c = census(&faces, None);
                (
                    c,
                    component_euler(&patches.patch, &input, points, &faces, &in_face),
                )
            },
            || sdf_core::Mesh::from_faces(pos.clone(), faces.clone()),
        );
        let graph = graph.map_err(|e| Error::GraphMesh(e.to_string()))?;
        let isolated_points = in_face.iter().filter(|&&x| !x).count();
        let mut valence_histogram = vec![0usize; 16];
        for v in 0..np as u32 {
            let k = graph.neighbors(v).len().min(15);
            valence_histogram[k] += 1;
        }

        let stats = GraphStats {
            points: np,
            refinement_levels: r.depth,
            refined_vertices: r.positions.len(),
            refined_triangles: r.triangles.len(),
            empty_cells,
            dual_faces,
            dual_defects,
            removed_faces: removed,
            added_faces: added,
            repair_rounds: rounds,
            isolated_points,
            faces: faces.len(),
            edges: c.edges,
            open_edges: c.open,
            overloaded_edges: c.overloaded,
            flipped_edges: c.flipped,
            components,
            valence_histogram,
        };
        let planes: Vec<FacePlane> = faces
            .par_iter()
            .map(|t| FacePlane::new(t.map(|v| pos[v as usize])).unwrap_or(FacePlane::DEGENERATE))
            .collect();
        let mut fan_start = Vec::with_capacity(np + 1);
        let mut fan_blocks = Vec::with_capacity(np + np / 8);
        fan_start.push(0);
        for v in 0..np as u32 {
            for chunk in graph.vertex_faces(v).chunks(LANES) {
                fan_blocks.push(PlaneBlock::new(chunk, &planes));
            }
            fan_start.push(fan_blocks.len() as u32);
        }
        Ok(SurfaceGraph {
            planes,
            fan_start,
            fan_blocks,
            mesh: graph,
            points: points.to_vec(),
            roots: r.roots(),
            tree: r.tree,
            refined: r.triangles,
            refined_pos: r.positions,
            owner,
            stats,
        })
    }

    /// The graph as a mesh: vertex `i` is point `i` at its position on the input surface.
    pub fn mesh(&self) -> &sdf_core::Mesh<Vec3> {
        &self.mesh
    }

    /// The points the graph was built on.
    pub fn points(&self) -> &[SurfacePoint] {
        &self.points
    }

    /// Construction and topology figures.
    pub fn stats(&self) -> &GraphStats {
        &self.stats
    }

    /// Nearest point (graph vertex) of every refined-mesh vertex, from the Voronoi labelling;
    /// [`NONE`] where no point is reachable.
    pub fn owners(&self) -> &[u32] {
        &self.owner
    }

    /// Maps the input-surface point `(triangle, bary)` to the graph surface: the graph face
    /// holding its projection, barycentrics there and the projected position. `None` if the
    /// triangle is not part of the input mesh or no graph face is near (a component without
    /// points).
    ///
    /// Candidates are the faces around the owners of the point's refined triangle; the first
    /// one whose barycentrics are all `≥ −ε` wins, the nearest plane breaking ties (where a
    /// point projects into two faces over a convex fold). Where it projects into none (a
    /// concave fold) the face neighbours are tried too, then the face with the largest
    /// minimum barycentric wins and the coordinates are clamped onto it. No allocation;
    /// safe to call from many threads.
    pub fn locate(&self, triangle: u32, bary: [f32; 3]) -> Option<GraphLocation> {
        if triangle as usize >= self.roots {
            return None;
        }
        let (ft, fb) = descend(&self.tree, triangle, bary);
        self.locate_refined(ft, fb)
    }

    /// [`locate`](Self::locate) for many points, with the same result for each, faster: the
    /// descents into the refined mesh run interleaved.
    pub fn locate_many(&self, queries: &[(u32, [f32; 3])], out: &mut [Option<GraphLocation>]) {
        assert_eq!(queries.len(), out.len(), "one output per query");
        if self.roots == 0 {
            out.fill(None);
            return;
        }
        // Triangles outside the input go down the first tree and are answered `None` below.
        let valid: Vec<(u32, [f32; 3])> = queries
            .iter()
            .map(|&(t, b)| {
                if (t as usize) < self.roots {
                    (t, b)
                } else {
                    (0, b)
                }
            })
            .collect();
        let mut leaves = vec![(0u32, [0.0f32; 3]); queries.len()];
        descend_many(&self.tree, &valid, &mut leaves);
        for ((o, &(t, _)), &(ft, fb)) in out.iter_mut().zip(queries).zip(&leaves) {
            *o = if (t as usize) < self.roots {
                self.locate_refined(ft, fb)
            } else {
                None
            };
        }
    }

    /// [`locate`](Self::locate) from the refined triangle `ft` holding the point and its
    /// barycentrics `fb` there.
    fn locate_refined(&self, ft: u32, fb: [f32; 3]) -> Option<GraphLocation> {
        let corners = self.refined.get(ft as usize)?;
        let owners = corners.map(|v| self.owner[v as usize]);
        // The input position, rebuilt from the refined triangle (the same flat surface).
        let p = self.refined_point(ft, fb);

        // Candidates are ranked by one integer key (see `locate_rank`), so the winner is the
        // smallest key, whatever order the candidates come in.
        let distinct = |k: usize| owners[k] != NONE && !owners[..k].contains(&owners[k]);
        let mut best = u64::MAX;
        for k in (0..3).filter(|&k| distinct(k)) {
            let o = owners[k] as usize;
            for block in
                &self.fan_blocks[self.fan_start[o] as usize..self.fan_start[o + 1] as usize]
            {
                best = best.min(block.best_key(p));
            }
        }
        if best >> 63 != 0 {
            // Inside none of them: try their neighbours too.
            for k in (0..3).filter(|&k| distinct(k)) {
                for &f in self.mesh.vertex_faces(owners[k]) {
                    for g in self.mesh.face_neighbors(f) {
                        if g != sdf_core::mesh::NO_FACE {
                            best = best.min(self.planes[g as usize].key(g, p));
                        }
                    }
                }
            }
        }
        if best >> 32 == u32::MAX as u64 {
            return None;
        }
        let face = best as u32;
        let b = clamp_bary(self.planes[face as usize].project(p).0);
        let [a, bb, c] = self.mesh.triangle(face);
        Some(GraphLocation {
            face,
            bary: b,
            position: a * b[0] + bb * b[1] + c * b[2],
        })
    }

    fn refined_point(&self, ft: u32, b: [f32; 3]) -> Vec3 {
        // Midpoint refinement keeps the input surface, so this is the input point.
        let t = self.refined[ft as usize];
        let [a, bb, c] = t.map(|v| self.refined_pos[v as usize]);
        a * b[0] + bb * b[1] + c * b[2]
    }
}

/// Euler characteristic of every patch (`comp`: patch of every triangle) holding points,
/// for the input (`input`, from [`Patches::euler`]) and for the graph over its points.
fn component_euler(
    comp: &[u32],
    input: &[i64],
    points: &[SurfacePoint],
    faces: &[[u32; 3]],
    in_face: &[bool],
) -> Vec<ComponentEuler> {
    let nc = input.len();
    // Graph.
    let pc = |v: u32| comp[points[v as usize].triangle as usize];
    let mut graph = vec![0i64; nc];
    let mut has = vec![false; nc];
    for (v, p) in points.iter().enumerate() {
        has[comp[p.triangle as usize] as usize] = true;
        if in_face[v] {
            graph[comp[p.triangle as usize] as usize] += 1;
        }
    }
    for t in faces {
        graph[pc(t[0]) as usize] += 1;
    }
    let mut gedges: Vec<u64> = faces
        .iter()
        .flat_map(|t| (0..3).map(move |k| edge_key(t[k], t[(k + 1) % 3])))
        .collect();
    gedges.sort_unstable();
    gedges.dedup();
    for e in gedges {
        graph[pc((e >> 32) as u32) as usize] -= 1;
    }
    (0..nc)
        .filter(|&c| has[c])
        .map(|c| ComponentEuler {
            component: c as u32,
            input: input[c],
            graph: graph[c],
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two-half bucket-queue search gives the owners a textbook Dijkstra (one binary
    /// heap over the whole refined mesh, ties to the lower seed) gives.
    #[test]
    fn voronoi_matches_a_plain_dijkstra() {
        use std::collections::BinaryHeap;
        let mesh = crate::test_shapes::torus(1.0, 0.35, 40, 16).weld().unwrap();
        let mut state = 0x9e37_79b9u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state
        };
        let points: Vec<(u32, [f32; 3])> = (0..300)
            .map(|_| {
                let t = next() % mesh.triangle_count() as u32;
                let (a, b) = (
                    (next() % 1000) as f32 / 1000.0,
                    (next() % 1000) as f32 / 1000.0,
                );
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                (t, [1.0 - a - b, a, b])
            })
            .collect();
        let r = refine(&Patches::new(&mesh), 0.05, &points, usize::MAX).unwrap();
        let seeds: Vec<(u32, Vec3)> = points
            .iter()
            .map(|&(t, w)| {
                let [a, b, c] = mesh.corners(t);
                (descend(&r.tree, t, w).0, a * w[0] + b * w[1] + c * w[2])
            })
            .collect();
        let owner = voronoi(&r, &seeds);

        let n = r.positions.len();
        let mut nbrs = vec![Vec::new(); n];
        for &[a, b, c] in &r.triangles {
            for (v, x, y) in [(a, b, c), (b, c, a), (c, a, b)] {
                nbrs[v as usize].extend([x, y]);
            }
        }
        let mut label = Labels {
            dist: vec![f32::INFINITY; n],
            owner: vec![NONE; n],
        };
        let mut heap = BinaryHeap::new();
        for (i, &(ft, p)) in seeds.iter().enumerate() {
            for c in r.triangles[ft as usize] {
                if label.improve(c, r.positions[c as usize].distance(p), i as u32) {
                    heap.push(Reverse((label.dist[c as usize].to_bits(), c)));
                }
            }
        }
        while let Some(Reverse((bits, v))) = heap.pop() {
            let (d, o) = (label.dist[v as usize], label.owner[v as usize]);
            if bits != d.to_bits() {
                continue;
            }
            let pv = r.positions[v as usize];
            for &u in &nbrs[v as usize] {
                if label.improve(u, d + pv.distance(r.positions[u as usize]), o) {
                    heap.push(Reverse((label.dist[u as usize].to_bits(), u)));
                }
            }
        }
        assert!(n > 5000, "a refined mesh worth searching: {n} vertices");
        assert_eq!(owner, label.owner);
    }

    /// The lane-wise ranks (portable and SSE2) agree bit for bit with the one-face key, also
    /// for degenerate faces, empty lanes and points far outside.
    #[test]
    fn block_ranks_match_face_keys() {
        let corners = [
            [Vec3::ZERO, Vec3::X, Vec3::Y],
            [Vec3::X, Vec3::new(1.0, 1.0, 0.3), Vec3::Y],
            [Vec3::ZERO, Vec3::Y, Vec3::new(-0.7, 0.4, -0.2)],
            [Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            [
                Vec3::new(0.1, -0.5, 0.2),
                Vec3::new(0.9, -0.4, 0.1),
                Vec3::X,
            ],
        ];
        let planes: Vec<FacePlane> = corners
            .iter()
            .map(|&c| FacePlane::new(c).unwrap_or(FacePlane::DEGENERATE))
            .collect();
        let faces: Vec<u32> = (0..planes.len() as u32).collect();
        let block = PlaneBlock::new(&faces, &planes);
        let mut state = 0x2545_f491u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as f32 / u32::MAX as f32 * 4.0 - 2.0
        };
        for _ in 0..2000 {
            let p = Vec3::new(next(), next(), next() * 0.5);
            let ranks = block.ranks(p);
            #[cfg(target_arch = "x86_64")]
            assert_eq!(ranks, block.ranks_sse2(p), "at {p}");
            for (f, pl) in planes.iter().enumerate() {
                assert_eq!(
                    ((ranks[f] as u64) << 32) | f as u64,
                    pl.key(f as u32, p),
                    "face {f} at {p}"
                );
            }
            assert!(ranks[planes.len()..].iter().all(|&r| r == u32::MAX));
            let best = (0..planes.len() as u32)
                .map(|f| planes[f as usize].key(f, p))
                .min();
            assert_eq!(Some(block.best_key(p)), best);
        }
    }
}
