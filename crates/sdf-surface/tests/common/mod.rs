//! Shared by the tests and the bench: reading the real models in `../shared/models`.
#![allow(dead_code)] // each test crate uses part of it

use glam::Vec3;
use std::path::{Path, PathBuf};

/// `../shared/models/`, beside the repository.
pub fn models_dir() -> PathBuf {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models/"
    ))
    .to_path_buf()
}

/// Positions and triangles of an OBJ file (all its meshes merged), `None` if it is absent.
pub fn load_obj(path: &Path) -> Option<(Vec<Vec3>, Vec<[u32; 3]>)> {
    if !path.is_file() {
        return None;
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &options).expect("model loads");
    let (mut positions, mut triangles) = (Vec::new(), Vec::new());
    for m in models {
        let base = positions.len() as u32;
        positions.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    Some((positions, triangles))
}
