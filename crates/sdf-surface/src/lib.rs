//! # sdf-surface
//!
//! Smooth SDF textures (Choy 2016) on the surface of triangle meshes. This crate provides the
//! surface side of the pipeline:
//!
//! | step | module | main items |
//! |---|---|---|
//! | welded mesh and topology | [`mesh`] | [`TriMesh`], [`MeshReport`], [`test_shapes`] |
//! | even points on the surface | [`relax`] | [`SurfacePoint`], [`RelaxParams`] (tuned by [`RepulsionParams`], [`PolishParams`], [`CoarseParams`]), [`relax_points`], [`hexagonal_count`] / [`hexagonal_spacing`] |
//! | quality of the points | [`quality`](mod@quality) | [`Quality`], [`quality()`] |
//! | surface graph and point location | [`graph`] | [`SurfaceGraph`], [`GraphLocation`] |
//! | the pattern on the surface | [`texture`] | [`SurfaceTexture`] |
//! | closest point on the mesh | [`locate`] | [`TriangleLocator`] |
//! | texture-state files | [`state`] | [`TextureState`] |
//! | a renderer's triangles on the surface | `triangles` | [`ModelTriangles`] |
//!
//! Meshes come as raw positions and triangles (as loaded from OBJ or glTF, split at UV
//! seams); [`TriMesh::new`] welds them and finds components, boundaries and adjacency.
//! [`relax_points`] scatters points by area and relaxes them by Turk-style repulsion, moving
//! them along the surface, deterministically for any thread count.
//!
//! ```
//! use sdf_surface::{RelaxParams, quality, relax_points, test_shapes};
//!
//! let mesh = test_shapes::icosphere(1.0, 4).weld()?;
//! assert_eq!(mesh.report().boundary_edges, 0);
//! let relaxed = relax_points(&mesh, &RelaxParams::with_count(500))?;
//! let q = quality(&mesh, &relaxed.points)?;
//! assert!(q.relative_radius > 0.6, "{q}");
//! # Ok::<(), sdf_surface::Error>(())
//! ```

#![warn(missing_docs)]

mod adjacency;
pub mod error;
mod fit;
pub mod graph;
mod grid;
pub mod locate;
pub mod mesh;
mod patch;
pub mod quality;
mod refine;
pub mod relax;
mod rim;
mod rows;
mod sample;
mod simd;
pub mod state;
mod surface;
#[cfg(test)]
mod test_rng;
pub mod texture;
mod triangles;
pub mod winding;

pub use error::{Error, Result};
pub use fit::Fit;
pub use graph::{ComponentEuler, GraphLocation, GraphStats, SurfaceGraph};
pub use locate::TriangleLocator;
pub use mesh::{MeshReport, RawMesh, TriMesh, test_shapes};
pub use quality::{Quality, quality};
pub use relax::{
    CoarseParams, PointTarget, PolishParams, RelaxParams, Relaxation, RepulsionParams,
    SurfacePoint, hexagonal_count, hexagonal_spacing, relax_points, scatter_points,
};
pub use sdf_core::Sample;
pub use state::TextureState;
pub use texture::{MIN_SPACING, SurfaceOptions, SurfaceTexture};
pub use triangles::ModelTriangles;
