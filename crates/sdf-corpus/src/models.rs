//! The public models in `../shared/models/` (beside the repository), read from OBJ.
//!
//! They are not part of the project: when the folder or a file is absent the loaders print a
//! note saying so and return `None`, and tests report the model as skipped.

use crate::soup::Soup;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// The OBJ models of the shared folder this corpus uses, by file stem.
pub const NAMES: [&str; 8] = [
    "giraffe",
    "fandisk",
    "rocker-arm",
    "ogre",
    "beast",
    "bunny",
    "spot",
    "suzanne",
];

/// `../shared/models/`, beside the repository.
pub fn models_dir() -> PathBuf {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models"
    ))
    .to_path_buf()
}

/// Positions and triangles of `path` (all its meshes merged, polygons fanned into
/// triangles), or `None` with a note on stderr if it is absent or unreadable.
pub fn load_obj(path: &Path) -> Option<Soup> {
    if !path.is_file() {
        eprintln!("NOTE: {} not found, skipping it", path.display());
        return None;
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let models = match tobj::load_obj(path, &options) {
        Ok((models, _)) => models,
        Err(e) => {
            eprintln!("NOTE: {} does not load ({e}), skipping it", path.display());
            return None;
        }
    };
    let mut soup = Soup::default();
    for m in models {
        let base = soup.positions.len() as u32;
        soup.positions.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        soup.triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    Some(soup)
}

/// The shared model `name` (a file stem such as `"giraffe"`), or `None` (with a note) when
/// it is not there.
pub fn load(name: &str) -> Option<Soup> {
    load_obj(&models_dir().join(format!("{name}.obj")))
}
