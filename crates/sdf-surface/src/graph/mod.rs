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
//! 5. **Flips.** An edge whose chord passes farther than 0.4 median edges from the surface
//!    (a fill or split across a part thinner than the spacing) is flipped where the other
//!    diagonal of its two faces passes nearer and the new faces face the way the surface
//!    does.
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
//!
//! The code follows those steps: `build` runs them, `voronoi` labels the refined vertices,
//! `repair` cleans the dual faces, `flip` straightens chords through the air, and `locate`
//! answers the queries.

mod build;
mod flip;
mod locate;
mod repair;
mod voronoi;

use std::sync::Arc;

use glam::Vec3;

use crate::relax::SurfacePoint;
pub(crate) use build::{RoundCache, Steps, warm_refinement};
use locate::{FacePlane, PlaneBlock};
// Named only by the documentation.
#[cfg(doc)]
use {crate::error::Error, crate::mesh::NONE, crate::mesh::TriMesh, locate::LANES};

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
/// The targets' longest graph edge, in median edges: the fitting rounds give a longer one a
/// point at its middle, and the flips never make one.
pub(crate) const LONG_EDGE: f32 = 3.0;
/// Restarts at most of the repair with a wider clearing where it changed the topology of
/// a closed patch.
pub(crate) const MAX_REPAIR_RESTARTS: usize = 3;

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
#[derive(Debug, Clone, PartialEq, Default)]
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
    /// Times the repair started over from the dual faces, clearing wider, because it had
    /// changed the topology of a closed patch (at most 3).
    pub repair_restarts: usize,
    /// `|input − graph|` of the Euler characteristics, summed over the closed patches:
    /// 0 when the graph keeps the topology of every closed patch of the input.
    pub closed_mismatch: i64,
    /// Edges flipped because their chord left the surface (step 5).
    pub flipped_chords: usize,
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
             repair -{} +{} in {} rounds, {} chords flipped; valence 4..8 {:.2} %; chi",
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
            self.flipped_chords,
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
    /// Bisection trees of the refinement (see `refine::Refinement::tree`; shared with
    /// the cached refinement where the fitting rounds made one).
    tree: Arc<Vec<u32>>,
    /// Number of input triangles.
    roots: usize,
    /// Finest-level refined triangles (corner indices into the refined vertices).
    refined: Arc<Vec<[u32; 3]>>,
    /// Refined vertex positions (on the input surface, which refinement does not change).
    refined_pos: Arc<Vec<Vec3>>,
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

impl SurfaceGraph {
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
}

#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

/// The distinct undirected edges of `faces` (sorted, smaller index first) and the median
/// of their lengths at `pos`; `None` without faces.
pub(crate) fn edges_and_median(faces: &[[u32; 3]], pos: &[Vec3]) -> Option<(Vec<(u32, u32)>, f32)> {
    use rayon::prelude::*;
    let mut edges: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
        .collect();
    edges.par_sort_unstable();
    edges.dedup();
    if edges.is_empty() {
        return None;
    }
    let mut lengths: Vec<f32> = edges
        .iter()
        .map(|&(a, b)| pos[a as usize].distance(pos[b as usize]))
        .collect();
    let mid = lengths.len() / 2;
    let median = *lengths.select_nth_unstable_by(mid, f32::total_cmp).1;
    Some((edges, median))
}
