//! Typed errors for mesh construction, relaxation and quality measurement.

use thiserror::Error;

/// Everything that can go wrong in this crate. No function panics on bad input; it returns
/// one of these instead.
#[derive(Debug, Error)]
pub enum Error {
    /// An input position has a NaN or infinite coordinate.
    #[error("vertex {index} has a non-finite position")]
    NonFinitePosition {
        /// Index of the offending vertex in the input positions.
        index: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {vertex}, but there are only {vertex_count} vertices"
    )]
    IndexOutOfRange {
        /// Index of the offending triangle in the input.
        triangle: usize,
        /// The out-of-range vertex index.
        vertex: u32,
        /// Number of input vertices.
        vertex_count: usize,
    },
    /// The input has more vertices or triangles than 32-bit indices can address.
    #[error("the mesh has too many elements for 32-bit indices ({0})")]
    TooLarge(usize),
    /// No non-degenerate triangle is left after welding (or the input had none).
    #[error("the mesh has no non-degenerate triangles ({degenerate} degenerate ones dropped)")]
    EmptyMesh {
        /// How many degenerate triangles were dropped.
        degenerate: usize,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(&'static str),
    /// The density function is zero (or negative / non-finite, which counts as zero)
    /// everywhere, so there is nowhere to put points.
    #[error("the density is zero on the whole surface")]
    ZeroDensity,
    /// A surface point refers to a triangle that is not in the mesh.
    #[error(
        "surface point {point} refers to triangle {triangle}, but the mesh has {triangle_count}"
    )]
    PointOutOfRange {
        /// Index of the point.
        point: usize,
        /// Its triangle index.
        triangle: u32,
        /// Number of triangles in the mesh.
        triangle_count: usize,
    },
    /// The surface graph could not be built as an `sdf_core` mesh (the message says why).
    #[error("surface graph: {0}")]
    GraphMesh(String),
    /// The graph's faces did not make an `sdf_core` mesh.
    #[error("surface graph: {0}")]
    GraphFaces(#[source] sdf_core::Error),
    /// The texture on the surface could not be built (a preset problem; the message says which).
    #[error("{0}")]
    Texture(String),
    /// The texture's mesh, labels, styles or regions failed in `sdf_core`.
    #[error(transparent)]
    Core(#[from] sdf_core::Error),
    /// A texture-state file is unreadable, damaged or inconsistent (the message says how).
    #[error("{0}")]
    State(String),
    /// The surface graph's refinement would pass its budget (refined triangles per point and
    /// input triangle) even at the input's own edge lengths: points piled up in one place.
    #[error(
        "the surface graph of {points} points on {triangles} triangles needs more than {budget} refined triangles (are many points piled up in one place?)"
    )]
    RefinementTooLarge {
        /// Number of points.
        points: usize,
        /// Number of input triangles.
        triangles: usize,
        /// Most refined triangles allowed.
        budget: usize,
    },
    /// Quality figures need at least two points.
    #[error("quality needs at least two points, got {0}")]
    TooFewPoints(usize),
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
