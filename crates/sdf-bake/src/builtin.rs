//! Built-in models, generated on the fly so the tool runs with no files at all:
//! `sdf-bake builtin:pebble --preset giraffe`. None has texture coordinates, so baking one
//! also exercises atlas generation.

use crate::document::{self, ObjObject};
use crate::load::Model;
use anyhow::{Result, bail};
use glam::Vec3;
use sdf_surface::test_shapes;

/// The names `builtin:NAME` accepts, with a line each.
pub const BUILTIN_MODELS: &[(&str, &str)] = &[
    (
        "pebble",
        "a smooth bean-shaped pebble, 20k triangles (the default demo)",
    ),
    ("sphere", "an icosphere, 20k triangles"),
    ("torus", "a torus, 13k triangles (genus one)"),
];

/// Generates built-in model `name`.
pub fn model(name: &str) -> Result<Model> {
    let raw = match name {
        "pebble" => pebble(),
        "sphere" => welded(&test_shapes::icosphere(1.0, 5)),
        "torus" => test_shapes::torus(1.0, 0.4, 96, 48),
        _ => bail!(
            "no built-in model `{name}` (built-in models: {})",
            BUILTIN_MODELS
                .iter()
                .map(|(n, _)| format!("builtin:{n}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut model = Model {
        positions: raw.positions,
        triangles: raw.triangles,
        ..Model::default()
    };
    model.normals = crate::load::smooth_normals(&model.positions, &model.triangles);
    model.document = document::from_obj(
        &[ObjObject {
            positions: &model.positions,
            normals: &model.normals,
            uvs: None,
            triangles: &model.triangles,
        }],
        name,
    )?;
    Ok(model)
}

/// The soup with shared vertices (the generators emit split faces).
fn welded(raw: &sdf_surface::RawMesh) -> sdf_surface::RawMesh {
    let mesh = raw.weld().expect("generated meshes are valid");
    sdf_surface::RawMesh {
        positions: mesh.positions().to_vec(),
        triangles: mesh.triangles().to_vec(),
    }
}

/// A bean: an elongated sphere bent along its length, with a few gentle bumps so the
/// surface is not symmetric.
fn pebble() -> sdf_surface::RawMesh {
    let mut m = welded(&test_shapes::icosphere(1.0, 5));
    for p in &mut m.positions {
        let d = *p;
        let bumps = 1.0
            + 0.06 * (3.0 * d.x + 1.0).sin() * (2.0 * d.z).cos()
            + 0.04 * (4.0 * d.y - 0.5).sin();
        let mut q = d * bumps * Vec3::new(1.6, 0.85, 0.95);
        q.y += 0.22 * (q.x * q.x) - 0.2;
        *p = q;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_is_a_closed_mesh() {
        for (name, _) in BUILTIN_MODELS {
            let m = model(name).unwrap();
            let mesh = sdf_surface::TriMesh::new(&m.positions, &m.triangles).unwrap();
            let r = mesh.report();
            assert_eq!(r.boundary_edges, 0, "{name}");
            assert_eq!(r.non_manifold_edges, 0, "{name}");
            assert_eq!(m.document.parts.len(), 1);
        }
        assert!(model("teapot").is_err());
    }
}
