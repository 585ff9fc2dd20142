//! `SurfaceTexture`: a preset's pattern living on a model's surface. Points are relaxed over the
//! mesh, joined into a surface graph, labelled by the same code as flat textures, and the same
//! `sdf_core::Texture` evaluates it in 3D (THESIS-NOTES §5).

use crate::error::{Error, Result};
use crate::graph::SurfaceGraph;
use crate::mesh::TriMesh;
use crate::relax::{PointTarget, RelaxParams, Relaxation, relax_points};
use glam::Vec3;
use sdf_core::{Evaluator, LabelGraph, Mesh, PresetSpec, Sample, Texture};

/// Options that are not part of a preset.
#[derive(Copy, Clone, Debug, Default)]
pub struct SurfaceOptions {
    /// Random seed.
    pub seed: u64,
    /// Point count; `None`: from the preset's spacing relative to the model's size.
    pub points: Option<usize>,
}

/// A texture on a surface. Lengths are in units of `sqrt(surface area)`, so a preset looks the
/// same on a model of any size or unit; the texture's own mesh is the surface graph scaled
/// into those units.
pub struct SurfaceTexture {
    graph: SurfaceGraph,
    texture: Texture<Vec3>,
    unit: f32,
    relaxation: Relaxation,
}

impl SurfaceTexture {
    /// Builds `preset`'s pattern on `mesh`.
    pub fn build(
        mesh: &TriMesh,
        preset: &PresetSpec,
        options: &SurfaceOptions,
    ) -> Result<SurfaceTexture> {
        if preset.is_flat_only() {
            return Err(Error::InvalidParameter(
                "this preset builds its own flat mesh (voronoi cells or point rows) and has no surface version",
            ));
        }
        let unit = (mesh.total_area() as f32).sqrt();
        let target = match options.points {
            Some(n) => PointTarget::Count(n),
            None => PointTarget::Spacing(preset.spacing() * unit),
        };
        let mut params = RelaxParams::with_count(1);
        params.target = target;
        params.seed = options.seed;
        let relaxation = relax_points(mesh, &params)?;
        let graph = SurfaceGraph::new(mesh, &relaxation.points)?;
        let scaled: Vec<Vec3> = graph.mesh().positions().iter().map(|&p| p / unit).collect();
        let texture_mesh = Mesh::from_faces(scaled, graph.mesh().faces().to_vec())
            .map_err(|e| Error::Texture(e.to_string()))?;
        let label_graph = LabelGraph::from_mesh(&texture_mesh, texture_mesh.num_vertices());
        let maps = |_: &sdf_core::MapSpec| -> sdf_core::Result<Vec<f32>> {
            Err(sdf_core::Error::InvalidParameter {
                name: "map".into(),
                reason: "scalar maps are images of the flat domain and have no surface version yet"
                    .into(),
            })
        };
        let mut rng = PresetSpec::label_rng(options.seed);
        let labels = preset
            .label_graph(&label_graph, None, &maps, &|_| true, &mut rng)
            .map_err(|e| Error::Texture(e.to_string()))?;
        let (styles, background) = preset.styles().map_err(|e| Error::Texture(e.to_string()))?;
        let texture = Texture::new(
            texture_mesh,
            labels,
            styles,
            background,
            preset.texture_params(),
            options.seed,
        )
        .map_err(|e| Error::Texture(e.to_string()))?;
        Ok(SurfaceTexture {
            graph,
            texture,
            unit,
            relaxation,
        })
    }

    /// Evaluates the pattern at a point of the input surface, given as (triangle, barycentric).
    /// Returns `None` only for points the graph does not cover (components too small to hold a
    /// point).
    pub fn evaluate(&self, triangle: u32, bary: [f32; 3]) -> Option<Sample> {
        let loc = self.graph.locate(triangle, bary)?;
        Some(
            self.texture
                .sample(loc.position / self.unit, loc.face, Evaluator::Fast),
        )
    }

    /// The signed fields `[dI, dE, dN]` of region `r` at an input-surface point (in units of
    /// `sqrt(area)`), or `None` where the region does not reach.
    pub fn region_fields(&self, triangle: u32, bary: [f32; 3], r: u32) -> Option<[f32; 3]> {
        let loc = self.graph.locate(triangle, bary)?;
        self.texture
            .region_fields(loc.position / self.unit, loc.face, r)
    }

    /// The surface graph.
    pub fn graph(&self) -> &SurfaceGraph {
        &self.graph
    }

    /// The texture on the (scaled) graph mesh.
    pub fn texture(&self) -> &Texture<Vec3> {
        &self.texture
    }

    /// The length unit: `sqrt(surface area)` in model units.
    pub fn unit(&self) -> f32 {
        self.unit
    }

    /// How the point relaxation went.
    pub fn relaxation(&self) -> &Relaxation {
        &self.relaxation
    }
}
