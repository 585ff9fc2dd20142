//! Inputs that used to make the BVH build quadratic (and overflow the stack) render, and
//! camera and scene-file mistakes are reported by what is wrong.

use std::path::Path;
use std::process::{Command, Output};

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sdf-view"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn tiny(model: &str) -> Vec<&str> {
    let mut a = vec!["render", model, "-o", "out.png"];
    a.extend(["--spp", "1", "--width", "8", "--height", "8"]);
    a
}

fn assert_renders(dir: &Path, args: &[&str]) -> String {
    let out = run(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    assert!(dir.join("out.png").exists());
    std::fs::remove_file(dir.join("out.png")).unwrap();
    stderr
}

#[test]
fn thirty_thousand_copies_of_one_triangle_render() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    obj.push_str(&"f 1 2 3\n".repeat(30_000));
    std::fs::write(dir.path().join("copies.obj"), obj).unwrap();
    let stderr = assert_renders(dir.path(), &tiny("copies.obj"));
    assert!(stderr.contains("29999 duplicate triangles"), "{stderr}");
    assert!(stderr.contains(" 1 triangles"), "{stderr}");
}

#[test]
fn many_distinct_triangles_with_one_bounding_box_render() {
    // (0,0,0), (1,1,1), (t,0,1): every one spans the unit cube, none is a duplicate.
    let dir = tempfile::tempdir().unwrap();
    let n = 20_000;
    let mut obj = String::from("v 0 0 0\nv 1 1 1\n");
    for i in 0..n {
        obj.push_str(&format!("v {} 0 1\n", i as f32 / n as f32));
    }
    for i in 0..n {
        obj.push_str(&format!("f 1 2 {}\n", i + 3));
    }
    std::fs::write(dir.path().join("box.obj"), obj).unwrap();
    let stderr = assert_renders(dir.path(), &tiny("box.obj"));
    assert!(stderr.contains(&format!("{n} triangles")), "{stderr}");
    assert!(!stderr.contains("duplicate"), "{stderr}");
}

#[test]
fn one_mesh_placed_by_thousands_of_gltf_nodes_renders() {
    let dir = tempfile::tempdir().unwrap();
    // Two triangles (a quad), not indexed; 5,000 nodes place it at the same spot.
    let p: [[f32; 3]; 6] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let bytes: Vec<u8> = p.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    std::fs::write(dir.path().join("quad.bin"), &bytes).unwrap();
    let nodes = vec![r#"{"mesh":0}"#; 5000].join(",");
    let roots = (0..5000)
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let gltf = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[{roots}]}}],
        "nodes":[{nodes}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":6,"type":"VEC3",
            "min":[0,0,0],"max":[1,1,0]}}],
        "bufferViews":[{{"buffer":0,"byteLength":{len}}}],
        "buffers":[{{"uri":"quad.bin","byteLength":{len}}}]}}"#,
        len = bytes.len()
    );
    std::fs::write(dir.path().join("many.gltf"), gltf).unwrap();
    let stderr = assert_renders(dir.path(), &tiny("many.gltf"));
    assert!(stderr.contains("9998 duplicate triangles"), "{stderr}");
}

#[test]
fn camera_too_far_out_is_not_called_coincident() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let mut args = tiny("tri.obj");
    args.extend(["--look-from", "1e38,0,0"]);
    let out = run(dir.path(), &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("too far out"), "{stderr}");
    assert!(!stderr.contains("coincide"), "{stderr}");
    assert!(!dir.path().join("out.png").exists());
}

#[test]
fn bad_scene_toml_names_line_and_problem_on_the_first_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    for (text, line, problem) in [
        (
            "model = \"tri.obj\"\nwidth = \"wide\"\n",
            "line 2",
            "invalid type",
        ),
        ("model = \"tri.obj\"\n\nspp = = 3\n", "line 3", "extra `=`"),
    ] {
        std::fs::write(dir.path().join("bad.toml"), text).unwrap();
        let out = run(
            dir.path(),
            &["render", "--scene", "bad.toml", "-o", "out.png"],
        );
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        let first = stderr.lines().next().unwrap_or("");
        assert!(first.contains("bad.toml"), "{stderr}");
        assert!(first.contains(line), "{stderr}");
        assert!(first.contains(problem), "{stderr}");
        assert!(!first.contains("TOML parse error"), "{stderr}");
    }
}
