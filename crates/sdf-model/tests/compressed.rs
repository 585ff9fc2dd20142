//! Compressed geometry (Draco, meshopt) decoded by `open` into a plain glTF.

use sdf_io::Access;
use std::path::{Path, PathBuf};

/// `shared/models/NAME`, or `None` (said on stderr) where the shared models are absent.
fn shared_model(name: &str) -> Option<PathBuf> {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models"
    ))
    .join(name);
    if !path.is_file() {
        eprintln!(
            "SKIPPED: {} is absent (shared models not laid out here)",
            path.display()
        );
        return None;
    }
    Some(path)
}

#[test]
fn probe() {
    let Some(path) = shared_model("Box.glb") else {
        return;
    };
    let o = sdf_model::open(&path, Access::Confined).unwrap();
    println!("{}", String::from_utf8_lossy(&o.json));
}
