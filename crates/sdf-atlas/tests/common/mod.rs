//! Shared by the model tests, the bench and the example: where the real models are, and an
//! OBJ loader giving positions and triangles (every object of the file merged).

use glam::Vec3;
use std::path::Path;

/// The shared real models, beside the project.
#[allow(dead_code)] // not every includer needs it
pub const MODELS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/models");

/// Positions and triangles of an OBJ file, all objects merged.
pub fn load_obj(path: &Path) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (models, _) = tobj::load_obj(
        path,
        &tobj::LoadOptions {
            triangulate: true,
            ..Default::default()
        },
    )
    .expect("load obj");
    let (mut pos, mut tris) = (Vec::new(), Vec::new());
    for m in models {
        let base = pos.len() as u32;
        pos.extend(
            m.mesh
                .positions
                .chunks(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        tris.extend(
            m.mesh
                .indices
                .chunks(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    (pos, tris)
}
