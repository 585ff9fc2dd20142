//! Even point distributions on a mesh by Turk-style point repulsion ("Re-tiling polygonal
//! surfaces", 1992; "Generating textures on arbitrary surfaces using reaction-diffusion",
//! 1991): points are scattered by area, then repeatedly pushed apart by their neighbours,
//! moving *on* the surface by walking across triangle edges.
//!
//! | stage | module |
//! |---|---|
//! | what is asked and returned, tuned numbers | `params`: [`RelaxParams`], [`RepulsionParams`], [`PolishParams`], [`Relaxation`] |
//! | scattering by area, rim rows, sample elimination | `scatter`: [`scatter_points`] |
//! | the start from a relaxed coarse set | `coarse` |
//! | the repulsion loop and relocation of crowded points | `repulse`, with its neighbour lists in `neighbours` |
//! | the final polish of holes and close pairs | `polish`, with its probes in `probe` |
//!
//! Points on the surface and walking them across edges live in the crate's `surface`
//! module, the area sampler in `sample`, since the rims and the quality figures use them too.

mod coarse;
mod neighbours;
mod params;
mod polish;
mod probe;
mod repulse;
mod scatter;

pub use crate::sample::{hexagonal_count, hexagonal_spacing};
pub use crate::surface::SurfacePoint;
pub use params::{
    CoarseParams, PointTarget, PolishParams, RelaxParams, Relaxation, RepulsionParams,
};
pub use scatter::scatter_points;

use crate::error::Result;
use crate::mesh::TriMesh;
use crate::sample::hexagonal_spacing as spacing_of;

/// Scatters points over `mesh` and relaxes them by mutual repulsion into an even (locally
/// near-hexagonal) distribution.
///
/// Each iteration computes all forces from the previous positions (in parallel), then moves
/// every point along the surface; the result is bit-identical for any number of threads.
/// Points only repel neighbours in the same component whose smooth normals are not nearly
/// opposed, so the two sides of thin parts do not push each other.
///
/// Open meshes get a fixed row of points along every rim first (see `rim.rs`). Without a
/// density, a final polish draws points into the few holes and pushes apart the few close
/// pairs the forces leave (see [`quality`](crate::quality())'s figures, which it targets).
pub fn relax_points(mesh: &TriMesh, params: &RelaxParams) -> Result<Relaxation> {
    params.validate()?;
    // Rim points come first and stay where they are.
    let plan = scatter::plan(mesh, params, true)?;
    let mut params = *params;
    let candidates = match coarse::candidates(mesh, &params, &plan)? {
        Some(candidates) => {
            params.repulsion.relocate_at = params.coarse.relocate_at;
            params.repulsion.min_iterations = params.coarse.min_iterations;
            candidates
        }
        None => plan.random_candidates(params.seed, params.repulsion.candidates_per_point, None),
    };
    let params = &params;
    let scattered = plan.finish(mesh, candidates);
    let (mut points, spacing, fixed) = (scattered.points, scattered.spacing, scattered.on_rims);
    // Unweighted spacing: the grid cell size, and the bound on density-driven radii.
    let plain_spacing = spacing_of(mesh.total_area(), points.len());
    let run = repulse::repulse(
        mesh,
        params,
        &mut points,
        fixed,
        spacing,
        plain_spacing,
        &scattered.local,
    );
    if params.density.is_none() {
        polish::polish(
            mesh,
            &mut points,
            fixed,
            plain_spacing,
            params.seed,
            &params.polish,
        );
    }
    Ok(Relaxation {
        points,
        spacing,
        iterations: run.iterations,
        last_movement: if run.iterations == 0 {
            0.0
        } else {
            run.last_movement
        },
        converged: run.converged,
    })
}
