//! The committed seeds are what `seeds::all` generates, and every one of them is accepted by
//! the readers it is for: a seed the readers refuse would only exercise their error paths.

use sdf_fuzz::{seeds, targets};
use std::path::Path;

#[test]
fn seeds_are_valid_inputs() {
    for (target, name, bytes) in seeds::all() {
        match target {
            "gltf" | "obj" => {
                let case = if target == "obj" {
                    "case.obj"
                } else if bytes.starts_with(b"glTF") {
                    "case.glb"
                } else {
                    "case.gltf"
                };
                let path = targets::write_case(case, &bytes);
                let viewed = sdf_view::Model::load(&path, &Default::default())
                    .unwrap_or_else(|e| panic!("{target}/{name}: sdf-view: {e}"));
                assert!(!viewed.triangles.is_empty(), "{target}/{name}");
                assert!(
                    viewed.warnings.is_empty(),
                    "{target}/{name}: {:?}",
                    viewed.warnings
                );
                if name.contains("textured") || name.starts_with("sibling-bin.") {
                    assert!(!viewed.textures.is_empty(), "{target}/{name}: no texture");
                }
                // Both tools read through sdf_model::read: the same triangles, strips and
                // fans included.
                let baked = sdf_bake::load::load(&path, sdf_io::Access::Confined)
                    .unwrap_or_else(|e| panic!("{target}/{name}: sdf-bake: {e:#}"));
                assert_eq!(
                    baked.triangles.len(),
                    viewed.triangles.len(),
                    "{target}/{name}"
                );
            }
            "preset" => {
                let text = std::str::from_utf8(&bytes).unwrap();
                sdf_core::Preset::parse("seed", text, None)
                    .unwrap_or_else(|e| panic!("{target}/{name}: {e}"));
            }
            "state" | "plugin" => {
                let state = sdf_surface::TextureState::from_bytes(&bytes).unwrap();
                let texture = sdf_surface::SurfaceTexture::from_state(&state)
                    .unwrap_or_else(|e| panic!("{target}/{name}: {e}"));
                let p = glam::Vec3::from(state.positions[0]);
                assert!(texture.evaluate_point(p).is_some(), "{target}/{name}");
            }
            _ => unreachable!(),
        }
    }
}

#[test]
fn committed_seeds_are_current() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus");
    for (target, name, bytes) in seeds::all() {
        let path = root.join(target).join(&name);
        let committed = std::fs::read(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; run `cargo run -p sdf-fuzz --example seeds`",
                path.display()
            )
        });
        assert!(
            committed == bytes,
            "{} differs from the generated seed; run `cargo run -p sdf-fuzz --example seeds`",
            path.display()
        );
    }
}
