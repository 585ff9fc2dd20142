//! # sdf-atlas
//!
//! UV atlases for models without a usable layout: charts, a low-distortion parameterisation,
//! packing with padding. The baker needs every surface point to own its texels, so the
//! atlas guarantees no flipped triangles, no overlaps and at least `padding` empty texels
//! between charts at the target resolution.
//!
//! ## Pipeline
//!
//! 1. **Weld and connect.** Vertices are welded by exact position (input meshes are often
//!    split at old seams or normals). Two triangles are neighbours only across a manifold,
//!    consistently oriented edge; non-manifold and inconsistent edges become chart cuts.
//!    Degenerate (zero or near-zero area) triangles stay out of the charts.
//! 2. **Segment** ([variational shape approximation](https://doi.org/10.1145/1186562.1015817)
//!    with the L2,1 normal metric): regions grown over edges from seeds, Lloyd-relaxed, and
//!    new regions seeded wherever a smoothed normal strays more than
//!    [`AtlasParams::max_normal_deviation`] from its chart's mean normal. Growth favours
//!    triangles already bordered on two sides, and single-triangle "teeth" are moved across
//!    afterwards: straighter boundaries pack tighter. Meshes above 131k triangles are
//!    segmented on about 16k connected clusters of triangles first; the triangles of
//!    clusters on a region boundary are then grown again, and regions split into
//!    connected pieces.
//! 3. **Parameterise** each chart (in parallel) with least-squares conformal maps, two
//!    pinned vertices, solved directly (sparse `L D Lᴴ` in a nested-dissection order from
//!    the planar projection; Jacobi-preconditioned conjugate gradients where the system is
//!    not positive definite). Charts above 32,768 triangles are cut first. A chart with a flipped or collapsed triangle, a self-crossing boundary or
//!    a mean area stretch above [`AtlasParams::max_chart_stretch`] is split in two and laid
//!    out again, recursively (a single triangle always succeeds).
//! 4. **Pack**: charts are scaled to true size, one global texel density for all, rotated to
//!    their minimum-area bounding rectangle and rasterised conservatively. Largest first (by
//!    the half-perimeter of that rectangle), each goes to the lowest, then leftmost, free
//!    spot of a texel bitmap in the best of four quarter-turns (so small charts fill the
//!    holes big ones leave), with `padding` empty texels to every other chart. The density
//!    is searched so the packing fills the `resolution`² square; fitting is not monotonic in
//!    the density, so a few slightly higher ones are tried too and the highest that fits is
//!    kept. Beyond 2048 charts the smallest are first grouped into tiles, which bounds the
//!    cost (at some loss of utilisation on triangle soups).
//! 5. **Output**: a vertex per (chart vertex, input vertex), so each output vertex comes from
//!    exactly one input vertex; degenerate triangles are collapsed onto a point of a
//!    neighbouring chart.
//!
//! UVs follow glTF: u right, v down, in `[0,1]`. Measured with v pointing *up*, every
//! triangle has positive signed area (the texture is not mirrored seen from the front face).
//!
//! Set `SDF_ATLAS_TRACE=1` to print stage timings and the texel-density search to stderr.
//!
//! ## Mean area stretch
//!
//! For each triangle `t`,
//! `a_t = (uv_area_t / total_uv_area) / (area3d_t / total_area3d)` and
//! `stretch = Σ_t area3d_t · max(a_t, 1/a_t) / total_area3d`, ignoring triangles with zero
//! 3D area (and the degenerate triangles collapsed to zero UV area). 1 means every triangle
//! gets texels in proportion to its area. [`Atlas::l2_stretch`] is Sander et al.'s L2
//! stretch, normalised so that 1 is ideal.
//!
//! ## Example
//!
//! ```
//! use glam::Vec3;
//! use sdf_atlas::{AtlasParams, generate};
//!
//! # fn main() -> Result<(), sdf_atlas::Error> {
//! // A unit quad made of two triangles.
//! let positions = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
//! let triangles = [[0, 1, 2], [0, 2, 3]];
//! let atlas = generate(&positions, &triangles, &AtlasParams::default())?;
//! assert_eq!(atlas.triangles.len(), 2);
//! assert_eq!(atlas.charts, 1);
//! assert!(atlas.stretch < 1.001);
//! # Ok(())
//! # }
//! ```

mod charts;
mod concave;
mod ldl;
mod lscm;
mod mesh;
pub mod metrics;
mod pack;
mod simd;

use glam::{DVec2, Vec2, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;

use lscm::{ChartUv, Reject};
use mesh::{Mesh, NONE};

/// What the atlas is for.
#[derive(Debug, Clone, PartialEq)]
pub struct AtlasParams {
    /// Side in texels of the texture the atlas is for, e.g. 2048 (at most 32767).
    pub resolution: u32,
    /// Empty texels between any two charts at that resolution.
    pub padding: u32,
    /// Largest angle in degrees between a triangle's (smoothed) normal and its chart's mean
    /// normal during segmentation. Larger means fewer, more distorted charts.
    pub max_normal_deviation: f32,
    /// A chart whose own mean area stretch exceeds this is split and laid out again.
    pub max_chart_stretch: f32,
}

impl Default for AtlasParams {
    fn default() -> Self {
        AtlasParams {
            resolution: 2048,
            padding: 4,
            max_normal_deviation: 65.0,
            max_chart_stretch: 1.12,
        }
    }
}

/// A UV layout for a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Atlas {
    /// Per output vertex UV in glTF convention: u right, v DOWN, in `[0, 1]`.
    pub uvs: Vec<Vec2>,
    /// Output vertex -> input vertex index it was split from (so other attributes like normals can be copied).
    pub vertex_source: Vec<u32>,
    /// Same count and order as the input triangles, indexing output vertices.
    pub triangles: Vec<[u32; 3]>,
    /// Number of charts (each a connected UV island, so one seam loop each).
    pub charts: usize,
    /// Fraction of the `[0, 1]²` square covered by chart triangles.
    pub utilisation: f32,
    /// Mean area stretch (see the crate documentation), >= 1.
    pub stretch: f32,
    /// Sander's L2 stretch, normalised (1 is ideal).
    pub l2_stretch: f32,
    /// Chart of each output triangle, or `u32::MAX` for a degenerate triangle collapsed to
    /// a point.
    pub triangle_chart: Vec<u32>,
}

/// Why no atlas could be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// The mesh has no triangles or no vertices.
    #[error("empty mesh: no triangles or no vertices")]
    EmptyMesh,
    /// A position is NaN or infinite.
    #[error("non-finite position at vertex {vertex}")]
    NonFinitePosition {
        /// The vertex.
        vertex: usize,
    },
    /// A triangle names a vertex that does not exist.
    #[error("index out of range: triangle {triangle} uses vertex {index} of {vertices}")]
    IndexOutOfRange {
        /// The triangle.
        triangle: usize,
        /// The index it holds.
        index: u32,
        /// How many vertices there are.
        vertices: usize,
    },
    /// A parameter is out of its range (the message names it).
    #[error("invalid parameters: {0}")]
    InvalidParams(&'static str),
    #[error(
        "charts do not fit: {charts} charts with padding {padding} need more than {resolution}x{resolution} texels"
    )]
    /// The charts cannot be packed at the resolution with that padding.
    DoesNotFit {
        /// Number of charts.
        charts: usize,
        /// Atlas side in texels.
        resolution: u32,
        /// Gutter in texels.
        padding: u32,
    },
}

/// Exact layout of a single triangle (the fallback that cannot fail).
fn single_triangle(mesh: &Mesh, t: u32) -> ChartUv {
    let [a, b, c] = mesh.tris[t as usize].map(|i| mesh.pos[i as usize]);
    let ab = (b - a).length();
    let x = (c - a).dot(b - a) / ab;
    let y = 2.0 * mesh.area[t as usize] / ab;
    ChartUv {
        tris: vec![t],
        corners: vec![[0, 1, 2]],
        uv: vec![DVec2::ZERO, DVec2::new(ab, 0.0), DVec2::new(x, y)],
    }
}

/// Largest chart handed to LSCM, in triangles: the direct solve costs about `n^1.5` on a
/// chart of `n` (and its factor's memory about `n log n`), so larger charts are cut across
/// their longest extent first. The shared models' charts stay well below it; it splits
/// only a few charts of meshes of a million triangles (at 4,096, bunny ×2 had twice the
/// charts for no gain in time).
const MAX_CHART_TRIANGLES: usize = 32768;

fn parameterise_or_split(mesh: &Mesh, tris: &[u32], max_stretch: f64) -> Vec<ChartUv> {
    let solved = if tris.len() > MAX_CHART_TRIANGLES {
        Err(Reject::TooLarge)
    } else {
        lscm::parameterise(mesh, tris, max_stretch)
    };
    match solved {
        Ok(c) => vec![c],
        Err(_) if tris.len() == 1 => vec![single_triangle(mesh, tris[0])],
        Err(why) => {
            let parts = charts::split(mesh, tris, why == Reject::Stretch);
            if parts.len() < 2 {
                return tris.iter().map(|&t| single_triangle(mesh, t)).collect();
            }
            // The parts in parallel, collected in order (independent of the thread count).
            parts
                .par_iter()
                .map(|p| parameterise_or_split(mesh, p, max_stretch))
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect()
        }
    }
}

/// CPU time of the whole process so far in ms (all threads), for the trace: on a shared
/// machine it says more than wall time. 0 where unknown.
fn process_cpu_ms() -> f64 {
    sdf_core::report::process_cpu_time().map_or(0.0, |t| t.as_secs_f64() * 1e3)
}

/// Builds a UV atlas for the mesh. See the crate documentation for the pipeline.
pub fn generate(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    params: &AtlasParams,
) -> Result<Atlas, Error> {
    if params.resolution == 0 || params.resolution > 32767 {
        return Err(Error::InvalidParams("resolution must be in 1..=32767"));
    }
    if params.padding >= params.resolution {
        return Err(Error::InvalidParams(
            "padding must be smaller than the resolution",
        ));
    }
    if !(params.max_normal_deviation > 0.0 && params.max_normal_deviation <= 180.0) {
        return Err(Error::InvalidParams(
            "max_normal_deviation must be in (0, 180] degrees",
        ));
    }
    if params.max_chart_stretch.is_nan() || params.max_chart_stretch < 1.0 {
        return Err(Error::InvalidParams("max_chart_stretch must be at least 1"));
    }
    let trace = std::env::var_os("SDF_ATLAS_TRACE").is_some();
    let clock = std::time::Instant::now();
    let cpu0 = process_cpu_ms();
    let lap = |what: &str, n: usize| {
        if trace {
            eprintln!(
                "sdf-atlas: {what} {n} at {:.1} ms (cpu {:.0} ms)",
                clock.elapsed().as_secs_f64() * 1e3,
                process_cpu_ms() - cpu0
            );
        }
    };
    let mesh = Mesh::build(positions, triangles)?;
    lap("mesh", mesh.tris.len());
    let cos_max = (params.max_normal_deviation as f64).to_radians().cos();
    let segments = charts::segment(&mesh, cos_max);
    lap("segments", segments.len());
    let max_stretch = params.max_chart_stretch as f64;
    // Collected in order, so the result does not depend on the thread count.
    let charts: Vec<ChartUv> = segments
        .par_iter()
        .map(|c| parameterise_or_split(&mesh, c, max_stretch))
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect();
    lap("charts", charts.len());
    let charts = concave::cut_concave(charts);
    lap("cut", charts.len());
    let placed = pack::pack(&charts, params.resolution, params.padding)?;
    lap("packed", placed.len());

    // Which chart (and slot) each triangle landed in, and the global id of chart vertices.
    let mut slot = vec![(NONE, 0u32); triangles.len()];
    let mut offset = Vec::with_capacity(charts.len());
    let mut n_local = 0u32;
    for (ci, c) in charts.iter().enumerate() {
        offset.push(n_local);
        n_local += c.uv.len() as u32;
        for (k, &t) in c.tris.iter().enumerate() {
            slot[t as usize] = (ci as u32, k as u32);
        }
    }
    let local_uv: Vec<DVec2> = placed.iter().flatten().copied().collect();
    // A chart vertex at each welded position, for collapsing degenerate triangles onto.
    let mut at_welded = vec![NONE; mesh.pos.len()];
    for (ci, c) in charts.iter().enumerate() {
        for (k, corner) in c.corners.iter().enumerate() {
            let welded = mesh.tris[c.tris[k] as usize];
            for j in 0..3 {
                let w = welded[j] as usize;
                if at_welded[w] == NONE {
                    at_welded[w] = offset[ci] + corner[j];
                }
            }
        }
    }
    // Nothing to collapse onto if every triangle is degenerate: use a fixed point.
    let fallback_uv = DVec2::new(0.5, 0.5);
    let uv_of = |g: u32| {
        if g == NONE {
            fallback_uv
        } else {
            local_uv[g as usize]
        }
    };

    // Output vertex of each (chart vertex, input vertex) pair, numbered in order of first
    // use: the first pair of each input vertex in a flat table, the others (seams) hashed.
    let mut first_pair = vec![(NONE, NONE); positions.len()];
    let mut more: HashMap<(u32, u32), u32> = HashMap::new();
    let mut uvs = Vec::new();
    let mut vertex_source = Vec::new();
    let mut out_tris = Vec::with_capacity(triangles.len());
    let mut triangle_chart = Vec::with_capacity(triangles.len());
    let mut vertex = |g: u32, input: u32| -> u32 {
        let mut new = || {
            let p = uv_of(g);
            // v flips to point down; clamping only removes rounding outside the square.
            uvs.push(Vec2::new(p.x as f32, (1.0 - p.y) as f32).clamp(Vec2::ZERO, Vec2::ONE));
            vertex_source.push(input);
            (uvs.len() - 1) as u32
        };
        let first = &mut first_pair[input as usize];
        if first.1 == NONE {
            *first = (g, new());
            first.1
        } else if first.0 == g {
            first.1
        } else {
            *more.entry((g, input)).or_insert_with(new)
        }
    };
    let f32_uv = |g: u32| {
        let p = uv_of(g);
        DVec2::new(p.x as f32 as f64, (1.0 - p.y) as f32 as f64)
    };
    // Chart corners of each triangle in its own corner order: its twin's for a duplicate.
    let twin_corners = |t: usize| {
        let u = mesh.twin[t] as usize;
        let (ci, k) = slot[u];
        let c = &charts[ci as usize];
        let g = c.corners[k as usize].map(|v| offset[ci as usize] + v);
        let at = |w: u32| {
            mesh.tris[u]
                .iter()
                .position(|&x| x == w)
                .expect("same vertices")
        };
        (ci, mesh.tris[t].map(|w| g[at(w)]))
    };
    for (t, input) in triangles.iter().enumerate() {
        let (ci, k) = slot[t];
        let twin = mesh.twin[t] != NONE && slot[mesh.twin[t] as usize].0 != NONE;
        let (ci, globals) = if twin {
            // Reversed twins are mirrored in UV space by design: no flip test.
            let (ci, g) = twin_corners(t);
            (ci, Some(g))
        } else if ci == NONE {
            (ci, None)
        } else {
            let c = &charts[ci as usize];
            let g = c.corners[k as usize].map(|v| offset[ci as usize] + v);
            // f32 rounding could still flip a sliver; such a triangle is collapsed instead.
            let q = g.map(f32_uv);
            let flipped = (q[1] - q[0]).perp_dot(q[2] - q[0]) >= 0.0;
            (ci, (!flipped).then_some(g))
        };
        match globals {
            Some(g) => {
                out_tris.push([0, 1, 2].map(|j| vertex(g[j], input[j])));
                triangle_chart.push(ci);
            }
            None => {
                let anchor = mesh.tris[t]
                    .iter()
                    .map(|&w| at_welded[w as usize])
                    .find(|&g| g != NONE)
                    .unwrap_or(if n_local > 0 { 0 } else { NONE });
                out_tris.push([0, 1, 2].map(|j| vertex(anchor, input[j])));
                triangle_chart.push(NONE);
            }
        }
    }
    // Duplicates lie on their twins and would count twice.
    let measured: Vec<[u32; 3]> = (out_tris.iter().zip(&mesh.twin))
        .filter(|(_, twin)| **twin == NONE)
        .map(|(t, _)| *t)
        .collect();
    let m = metrics::measure(positions, &measured, &uvs, &vertex_source);
    lap("output vertices", uvs.len());
    Ok(Atlas {
        uvs,
        vertex_source,
        triangles: out_tris,
        charts: charts.len(),
        utilisation: m.utilisation as f32,
        stretch: m.stretch as f32,
        l2_stretch: m.l2_stretch as f32,
        triangle_chart,
    })
}

#[cfg(test)]
mod tests;
