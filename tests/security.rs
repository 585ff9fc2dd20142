//! The security model end to end: a model, preset or scene file from a stranger reads nothing
//! outside its own folder, special files never block or fill memory, hostile counts are
//! refused before allocation, and outputs never replace an input. Every refusal is one line,
//! a non-zero exit that is not a crash, and no file written.

use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SECRET: &str = "root:x:0:0:secret-marker";

fn bake(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("sdf-bake runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A failed run: one line mentioning `needle`, an exit of 1 (not a panic or a signal).
fn refused(o: &Output, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "should fail cleanly: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "error should mention `{needle}`: {err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

/// A closed tetrahedron as `model.gltf` + `mesh.bin` in `dir`, with extra buffers and images
/// given by URI (each declared 4 bytes long).
fn tetra_gltf(dir: &Path, buffers: &[&str], images: &[&str]) -> PathBuf {
    let p: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]];
    let idx: [u16; 12] = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
    let mut bin: Vec<u8> = p.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("mesh.bin"), &bin).unwrap();
    let mut all_buffers = vec![json!({ "byteLength": bin.len(), "uri": "mesh.bin" })];
    all_buffers.extend(buffers.iter().map(|u| json!({ "byteLength": 4, "uri": u })));
    let mut doc = json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0] },
            { "bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 48 },
            { "buffer": 0, "byteOffset": 48, "byteLength": 24 }
        ],
        "buffers": all_buffers,
    });
    if !images.is_empty() {
        doc["images"] = images.iter().map(|u| json!({ "uri": u })).collect();
    }
    let path = dir.join("model.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    path
}

/// A folder `model/` inside a temporary one, with a secret file beside it.
fn setup() -> (tempfile::TempDir, PathBuf) {
    let top = tempfile::tempdir().unwrap();
    std::fs::write(top.path().join("secret.txt"), SECRET).unwrap();
    let dir = top.path().join("model");
    std::fs::create_dir(&dir).unwrap();
    (top, dir)
}

const SMALL: &[&str] = &["--points", "200", "--size", "64", "-q"];

/// A small bake of the built-in sphere into `out`.
fn bake_sphere(dir: &Path, out: &str) -> Output {
    let mut args = vec!["builtin:sphere", "-o", out];
    args.extend_from_slice(SMALL);
    bake(dir, &args)
}

fn bake_model(dir: &Path, model: &Path, extra: &[&str]) -> Output {
    let mut args = vec![model.to_str().unwrap(), "-o", "out.glb"];
    args.extend_from_slice(SMALL);
    args.extend_from_slice(extra);
    bake(dir, &args)
}

#[test]
fn buffer_and_image_uris_stay_inside_the_models_folder() {
    let (top, dir) = setup();
    let secret = top.path().join("secret.txt");
    let absolute = secret.to_str().unwrap().to_string();
    let file_url = format!("file://{absolute}");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&secret, dir.join("link.bin")).unwrap();
    let cases: Vec<(Vec<&str>, Vec<&str>, &str)> = vec![
        (vec![&absolute], vec![], "is an absolute path"),
        (vec!["/etc/passwd"], vec![], "is an absolute path"),
        (vec![&file_url], vec![], "is an absolute path"),
        (vec!["../secret.txt"], vec![], "lies outside the folder"),
        (vec!["%2e%2e/secret.txt"], vec![], "lies outside the folder"),
        (vec!["../../../../../../etc/passwd"], vec![], "lies outside"),
        #[cfg(unix)]
        (vec!["link.bin"], vec![], "lies outside the folder"),
        (vec![], vec!["../secret.txt"], "lies outside the folder"),
        (vec!["/dev/zero"], vec![], "is an absolute path"),
        (
            vec!["http://example.com/a.bin"],
            vec![],
            "unsupported scheme",
        ),
    ];
    for (buffers, images, needle) in cases {
        let work = tempfile::tempdir().unwrap();
        let model = tetra_gltf(&dir, &buffers, &images);
        let o = bake_model(work.path(), &model, &[]);
        refused(&o, needle);
        assert!(
            names(work.path()).is_empty(),
            "{buffers:?}: nothing written"
        );
    }
    // Allowed on request: the secret then really is read, as the user asked (a missing file
    // there fails); nothing refers to that buffer, so the output prunes it.
    let work = tempfile::tempdir().unwrap();
    let model = tetra_gltf(&dir, &["../secret.txt"], &[]);
    let o = bake_model(work.path(), &model, &["--allow-outside-paths"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let glb = std::fs::read(work.path().join("out.glb")).unwrap();
    assert!(!glb.windows(SECRET.len()).any(|w| w == SECRET.as_bytes()));
    let model = tetra_gltf(&dir, &["../missing.txt"], &[]);
    let o = bake_model(work.path(), &model, &["--allow-outside-paths"]);
    assert!(!o.status.success(), "a missing outside buffer is an error");
    // A special file stays refused even then.
    let model = tetra_gltf(&dir, &["/dev/zero"], &[]);
    let o = bake_model(work.path(), &model, &["--allow-outside-paths"]);
    refused(&o, "not a regular file");
}

#[test]
fn special_files_never_block_or_fill_memory() {
    let (_top, dir) = setup();
    #[cfg(unix)]
    {
        let fifo = dir.join("x.obj");
        let made = Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            // Would block forever on a plain open.
            let o = bake(&dir, &["x.obj", "-q"]);
            refused(&o, "not a regular file");
            let o = bake(&dir, &["builtin:sphere", "--preset", "x.obj", "-q"]);
            refused(&o, "not a regular file");
        }
    }
    let o = bake(&dir, &["builtin:sphere", "--preset", "/dev/zero", "-q"]);
    refused(&o, "not a regular file");
    // A buffer file far larger than its declared length.
    std::fs::write(dir.join("big.bin"), vec![0u8; 1 << 20]).unwrap();
    let model = tetra_gltf(&dir, &["big.bin"], &[]);
    let o = bake_model(&dir, &model, &[]);
    refused(&o, "more than the");
}

#[test]
fn obj_material_libraries_outside_the_folder_are_refused_unread() {
    // The bake reads OBJ files with the viewer's reader, material library included; one
    // outside the folder is refused before anything is read (`/dev/zero` was once read until
    // memory ran out), even with --allow-outside-paths, which still never reads devices.
    let (_top, dir) = setup();
    let obj = "mtllib /dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::fs::write(dir.join("t.obj"), obj).unwrap();
    let args = [
        "t.obj", "-o", "t.glb", "--points", "200", "--size", "64", "-q",
    ];
    let o = bake(&dir, &args);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("material library `/dev/zero`"),
        "{}",
        stderr(&o)
    );
    let o = bake(&dir, &[&args[..], &["--allow-outside-paths"]].concat());
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/dev/zero"), "{}", stderr(&o));
    assert!(!dir.join("t.glb").exists());
}

#[test]
fn preset_image_maps_stay_inside_the_presets_folder() {
    let (top, dir) = setup();
    image::RgbImage::new(8, 8)
        .save(top.path().join("outside.png"))
        .unwrap();
    image::RgbImage::new(8, 8)
        .save(dir.join("inside.png"))
        .unwrap();
    let preset = |map: &str| {
        format!(
            "[points]\nkind = \"poisson\"\nspacing = 0.05\n[labels]\nkind = \"image\"\nmap = {{ kind = \"image\", path = \"{map}\" }}\n[[style]]\nfill = \"#202020\"\n[[style]]\nfill = \"#e0e0e0\"\n"
        )
    };
    std::fs::write(dir.join("in.toml"), preset("inside.png")).unwrap();
    std::fs::write(dir.join("out.toml"), preset("../outside.png")).unwrap();
    let o = bake(
        &dir,
        &[
            "--flat", "--preset", "in.toml", "--size", "32", "-o", "a.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bake(
        &dir,
        &[
            "--flat", "--preset", "out.toml", "--size", "32", "-o", "b.png",
        ],
    );
    refused(&o, "lies outside the folder");
    assert!(!dir.join("b.png").exists());
}

#[test]
fn hostile_counts_and_indices_are_refused_before_allocation() {
    let (_top, dir) = setup();
    let model = tetra_gltf(&dir, &[], &[]);
    let base: serde_json::Value = serde_json::from_slice(&std::fs::read(&model).unwrap()).unwrap();
    let variant = |name: &str, edit: &dyn Fn(&mut serde_json::Value)| {
        let mut doc = base.clone();
        edit(&mut doc);
        let path = dir.join(name);
        std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
        path
    };
    // `"POSITION": 99` made the gltf crate's own validation panic.
    let bad_index = variant("index.gltf", &|d| {
        d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)
    });
    refused(&bake_model(&dir, &bad_index, &[]), "names accessor 99");
    // A sparse accessor needs no data: 2^31 elements from a few bytes asked for 25 GB.
    let sparse = variant("sparse.gltf", &|d| {
        d["accessors"][0] = json!({
            "componentType": 5126, "count": 2147483647u32, "type": "VEC3",
            "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0],
            "sparse": { "count": 1,
                "indices": { "bufferView": 1, "componentType": 5123 },
                "values": { "bufferView": 0 } }
        })
    });
    refused(&bake_model(&dir, &sparse, &[]), "vertices");
    assert_eq!(
        names(&dir).iter().filter(|n| n.ends_with(".glb")).count(),
        0
    );
}

#[test]
fn outputs_never_replace_an_input_or_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("sub")).unwrap();
    let o = bake_sphere(d, "a.gltf");
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(d.join("a.gltf")).unwrap();
    // The input itself, and the input's own buffer (a.bin) as another output's .bin.
    refused(&bake(d, &["a.gltf", "-o", "a.gltf", "-q"]), "is the input");
    refused(
        &bake(d, &["a.gltf", "-o", "sub/../a.gltf", "-q"]),
        "is the input",
    );
    let bin = std::fs::read(d.join("a.bin")).unwrap();
    std::fs::copy(d.join("a.gltf"), d.join("b.gltf")).unwrap();
    let o = bake(
        d,
        &[
            "b.gltf", "-o", "a.gltf", "--points", "200", "--size", "64", "-q",
        ],
    );
    refused(&o, "is the input");
    assert!(stderr(&o).contains("a.bin"), "{}", stderr(&o));
    assert_eq!(std::fs::read(d.join("a.gltf")).unwrap(), before);
    assert_eq!(std::fs::read(d.join("a.bin")).unwrap(), bin);
    // Two outputs that are one file, spelled differently.
    refused(
        &bake(
            d,
            &[
                "builtin:sphere",
                "-o",
                "c.glb",
                "--texture",
                "t.png",
                "--preview",
                "sub/../t.png",
                "-q",
            ],
        ),
        "would both write",
    );
    assert!(!d.join("c.glb").exists() && !d.join("t.png").exists());
}

#[test]
fn temporaries_left_by_killed_runs_are_removed_and_outputs_have_normal_permissions() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // No process has this id (Linux caps ids at 2^22).
    let stale = d.join(".sdf-bake-999999999-Ab12Cd.tmp");
    std::fs::write(&stale, "left by a killed run").unwrap();
    let o = bake_sphere(d, "s.glb");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists());
    assert_eq!(names(d), ["s.glb", "s.sdfstate"]);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::write(d.join("plain"), "").unwrap();
        let want = std::fs::metadata(d.join("plain"))
            .unwrap()
            .permissions()
            .mode()
            & 0o777;
        for f in ["s.glb", "s.sdfstate"] {
            let got = std::fs::metadata(d.join(f)).unwrap().permissions().mode() & 0o777;
            assert_eq!(got, want, "{f}");
        }
    }
}

#[test]
fn far_away_vertices_neither_abort_nor_run_away() {
    // A tetrahedron with one vertex at 1e8 (inside the coordinate limit) used to abort on a
    // 9 GB allocation in the surface graph's refinement.
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 100000000\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::fs::write(dir.path().join("far.obj"), obj).unwrap();
    let o = bake(
        dir.path(),
        &[
            "far.obj", "-o", "far.glb", "--points", "300", "--size", "64", "-q",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.code().is_some_and(|c| c == 0 || c == 1), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{err}"
    );
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_the_old_set_or_the_new_one_never_a_mix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = |seed: &str, out: &str| -> Vec<String> {
        [
            "builtin:sphere",
            "-o",
            out,
            "--points",
            "2000",
            "--size",
            "1024",
            "--seed",
            seed,
            "-q",
        ]
        .map(String::from)
        .to_vec()
    };
    let run = |a: &[String]| {
        let o = Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
            .current_dir(d)
            .args(a)
            .output();
        assert!(o.unwrap().status.success());
    };
    run(&args("1", "old.glb"));
    run(&args("2", "new.glb"));
    let read = |f: &str| std::fs::read(d.join(f)).unwrap();
    let old = (read("old.glb"), read("old.sdfstate"));
    let new = (read("new.glb"), read("new.sdfstate"));
    assert_ne!(old.0, new.0);
    // The invariant holds whenever the signal lands, so the delays need not be exact.
    for delay_ms in [30, 150, 300, 400, 450, 500, 550, 600, 700, 1000] {
        std::fs::write(d.join("out.glb"), &old.0).unwrap();
        std::fs::write(d.join("out.sdfstate"), &old.1).unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
            .current_dir(d)
            .args(args("2", "out.glb"))
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = Command::new("kill")
            .arg("-INT")
            .arg(child.id().to_string())
            .status();
        let status = child.wait().unwrap();
        let now = (read("out.glb"), read("out.sdfstate"));
        assert!(
            now == old || now == new,
            "after {delay_ms} ms ({status}): a mix of old and new outputs"
        );
        eprintln!(
            "{delay_ms} ms: {status}, {} set",
            if now == old { "old" } else { "new" }
        );
        let hidden: Vec<String> = names(d)
            .into_iter()
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(hidden.is_empty(), "after {delay_ms} ms: left {hidden:?}");
    }
}
