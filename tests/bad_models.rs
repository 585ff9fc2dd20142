//! Hostile or broken model files (`tests/bad-models`): `sdf-bake` must fail with one clear
//! line naming the problem, a non-zero exit that is not a panic, and no file left behind;
//! or, for the few files that are merely unusual, succeed.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn corpus(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/bad-models")
        .join(file)
}

fn bake(dir: &Path, file: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
        .current_dir(dir)
        .arg(corpus(file))
        .args(["--points", "300", "--size", "64", "-o", "o.glb"])
        .output()
        .expect("binary runs")
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect()
}

/// Runs each case in a fresh folder and checks the failure contract.
fn fails(cases: &[(&str, &str)]) {
    for &(file, needle) in cases {
        let dir = tempfile::tempdir().unwrap();
        let o = bake(dir.path(), file);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{file} should fail: {err}");
        assert_ne!(o.status.code(), Some(101), "{file} panicked: {err}");
        assert!(o.status.code().is_some(), "{file} was killed: {err}");
        assert!(!err.contains("panicked"), "{file}: {err}");
        assert!(
            err.to_lowercase().contains(&needle.to_lowercase()),
            "{file}: error should mention `{needle}`: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{file}: one line: {err}");
        assert!(files_in(dir.path()).is_empty(), "{file} left files behind");
    }
}

#[test]
fn node_cycles_are_reported() {
    fails(&[
        ("node-cycle.gltf", "node 0 is its own ancestor"),
        ("node-own-child.gltf", "node 0 is its own ancestor"),
        ("node-fan-out.gltf", "places more than 1000000 nodes"),
        (
            "triangle-fan-out.gltf",
            "places more than 10000000 triangles",
        ),
    ]);
}

#[test]
fn huge_coordinates_are_reported() {
    fails(&[
        (
            "huge-coordinates.obj",
            "coordinates up to 1e30 are too large",
        ),
        (
            "huge-node-scale.gltf",
            "coordinates up to 1e38 are too large",
        ),
        (
            "large-node-scale.gltf",
            "coordinates up to 1e15 are too large",
        ),
        ("tiny.obj", "scale it up"),
    ]);
}

#[test]
fn bad_accessors_are_reported() {
    fails(&[
        ("float-indices.gltf", "index accessor 1 is Scalar F32"),
        ("short-stride.gltf", "byteStride 4"),
        ("view-past-buffer.gltf", "buffer view 1"),
        (
            "index-count-too-large.gltf",
            "index accessor 1: 1000 elements",
        ),
    ]);
}

#[test]
fn bad_files_name_the_problem() {
    fails(&[
        ("bad-percent-escape.gltf", "percent-escape"),
        ("empty.glb", "the file is empty"),
        ("corrupt-texture.glb", "image 0 (`albedo`)"),
    ]);
}

#[test]
fn percent_escaped_buffer_uri_loads() {
    let dir = tempfile::tempdir().unwrap();
    let o = bake(dir.path(), "percent-escape.gltf");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("o.glb").exists());
}

#[test]
fn nan_texture_coordinates_are_called_not_finite() {
    let dir = tempfile::tempdir().unwrap();
    let o = bake(dir.path(), "nan-uv.gltf");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("not finite"), "{err}");
    assert!(!err.contains("repeating layout"), "{err}");
}
