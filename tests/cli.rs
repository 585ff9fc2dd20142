//! End-to-end tests of the `sdf-bake` binary: good input makes the right files, bad input
//! makes one clear error, a non-zero exit and no output file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
}

fn run(dir: &Path, args: &[&str]) -> Output {
    bin()
        .current_dir(dir)
        .args(args)
        .output()
        .expect("binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// No file of the folder is left behind, temporary or not.
fn files_in(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect()
}

#[test]
fn flat_png_has_requested_size_and_pattern() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            "--flat",
            "--preset",
            "spots",
            "--size",
            "96",
            "-o",
            "spots.png",
            "--seed",
            "5",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(dir.path().join("spots.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (96, 96));
    let distinct: std::collections::HashSet<_> = img.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 10, "a pattern, not a flat image");
    assert_eq!(files_in(dir.path()).len(), 1, "no temporary files left");
}

#[test]
fn same_seed_same_bytes_different_seed_different_bytes() {
    let dir = tempfile::tempdir().unwrap();
    for (name, seed) in [("a.png", "3"), ("b.png", "3"), ("c.png", "4")] {
        let o = run(
            dir.path(),
            &[
                "--flat",
                "--preset",
                "giraffe",
                "--size",
                "64",
                "--tileable",
                "-o",
                name,
                "--seed",
                seed,
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let read = |n: &str| std::fs::read(dir.path().join(n)).unwrap();
    assert_eq!(read("a.png"), read("b.png"));
    assert_ne!(read("a.png"), read("c.png"));
}

#[test]
fn exr_has_colour_and_field_channels() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            "--flat",
            "--preset",
            "random-binary",
            "--size",
            "40",
            "-o",
            "t.png",
            "--exr",
            "t.exr",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let image = exr::prelude::read_all_flat_layers_from_file(dir.path().join("t.exr")).unwrap();
    let layer = &image.layer_data[0];
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for want in ["R", "G", "B", "field", "region", "label", "weight"] {
        assert!(
            names.iter().any(|n| n == want),
            "missing channel {want} in {names:?}"
        );
    }
    let field = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == "field")
        .unwrap();
    let values: Vec<f32> = field.sample_data.values_as_f32().collect();
    assert_eq!(values.len(), 40 * 40);
    // Signed field: negative inside the dominant region, near zero at boundaries.
    assert!(values.iter().all(|v| v.is_finite() && *v <= 0.01));
    assert!(
        values.iter().any(|v| *v > -0.002),
        "some pixels lie near a boundary"
    );
}

#[test]
fn naive_evaluator_runs() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            "--flat",
            "--preset",
            "rounded-spots",
            "--size",
            "32",
            "-o",
            "n.png",
            "--evaluator",
            "naive",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn list_presets_prints_one_per_line_name_first() {
    let o = bin().arg("--list-presets").output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let names: Vec<&str> = text
        .lines()
        .map(|l| l.split('\t').next().unwrap())
        .collect();
    assert!(names.len() >= 14);
    for want in [
        "giraffe",
        "random-binary",
        "spots",
        "stripes",
        "smooth-voronoi",
        "maze",
    ] {
        assert!(names.contains(&want), "{want} missing");
    }
}

#[test]
fn preset_files_and_overrides_work() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("mine.toml"),
        "description = \"test\"\n[points]\nkind = \"poisson\"\nspacing = 0.1\n[labels]\nkind = \"random\"\np = 0.5\n[[style]]\nfill = \"#000000\"\n[[style]]\nfill = \"#ffffff\"\n",
    )
    .unwrap();
    let o = run(
        dir.path(),
        &[
            "--flat",
            "--preset",
            "mine.toml",
            "--size",
            "16",
            "-o",
            "m.png",
            "--set",
            "labels.p=0.2",
            "--set",
            "style.1.fill=#ff0000",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(dir.path().join("m.png")).unwrap().to_rgb8();
    assert!(
        img.pixels().any(|p| p.0 == [255, 0, 0]),
        "override of style.1.fill applied"
    );
}

/// Every bad invocation: non-zero exit, one line on stderr naming the problem, no output.
#[test]
fn bad_input_gives_one_clear_error_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("broken.toml"), "[points\nkind = ").unwrap();
    std::fs::write(dir.path().join("typo.toml"), "[points]\nkind = \"poisson\"\nspacin = 0.1\n[labels]\nkind = \"random\"\np = 0.5\n[[style]]\nfill = \"#000000\"\n").unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--flat", "--preset", "no-such-preset", "-o", "x.png"],
            "no such preset",
        ),
        (
            &["--flat", "--preset", "broken.toml", "-o", "x.png"],
            "broken",
        ),
        (
            &["--flat", "--preset", "typo.toml", "-o", "x.png"],
            "spacin",
        ),
        (
            &["--flat", "--preset", "missing.toml", "-o", "x.png"],
            "missing.toml",
        ),
        (&["--flat", "--size", "0", "-o", "x.png"], "--size"),
        (&["--flat", "--size", "100000", "-o", "x.png"], "--size"),
        (&["--flat", "--set", "labels.nope=3", "-o", "x.png"], "nope"),
        (
            &["--flat", "--set", "nosection.x=3", "-o", "x.png"],
            "nosection",
        ),
        (
            &["--flat", "--set", "points.spacing=-1", "-o", "x.png"],
            "spacing",
        ),
        (
            &["--flat", "--set", "points.spacing=0.00001", "-o", "x.png"],
            "spacing",
        ),
        (
            &["--flat", "--set", "style.1.fill=#zz0000", "-o", "x.png"],
            "colour",
        ),
        (
            &["--flat", "--set", "style.9.fill=#000000", "-o", "x.png"],
            "out of range",
        ),
        (
            &["--flat", "--set", "labels.site-spacing", "-o", "x.png"],
            "KEY=VALUE",
        ),
        (&["--flat", "--set", "field.m=0", "-o", "x.png"], "m"),
        (
            &["--flat", "--size", "8", "-o", "no/such/dir/x.png"],
            "does not exist",
        ),
        (&["--preset", "giraffe", "-o", "x.png"], "--flat"),
        // Every output is checked before the first is written: none may be left behind.
        (
            &[
                "--flat",
                "--size",
                "8",
                "-o",
                "a.png",
                "--exr",
                "nodir/x.exr",
            ],
            "nodir",
        ),
        (
            &[
                "--flat", "--size", "8", "-o", "same.png", "--exr", "same.png",
            ],
            "must end in .exr",
        ),
        (
            &["--flat", "--size", "8", "-o", "x.jpg"],
            "must end in .png",
        ),
        (&["--flat", "--size", "8", "-o", "."], "must end in .png"),
    ];
    for (args, needle) in cases {
        let o = run(dir.path(), args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(
            err.contains(needle),
            "{args:?}: error should mention `{needle}`: {err}"
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{args:?}: one line, got: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        let left: Vec<_> = files_in(dir.path())
            .into_iter()
            .filter(|p| p.extension().is_none_or(|e| e != "toml"))
            .collect();
        assert!(left.is_empty(), "{args:?} left files: {left:?}");
    }
}

/// A closed UV sphere as OBJ text, made by the test (the project ships no third-party models).
fn sphere_obj(segments: usize, rings: usize) -> String {
    let mut s = String::from("# sphere made by tests/cli.rs\n");
    s.push_str("v 0 1 0\n");
    for r in 1..rings {
        let phi = std::f32::consts::PI * r as f32 / rings as f32;
        for k in 0..segments {
            let th = std::f32::consts::TAU * k as f32 / segments as f32;
            s.push_str(&format!(
                "v {} {} {}\n",
                phi.sin() * th.cos(),
                phi.cos(),
                phi.sin() * th.sin()
            ));
        }
    }
    s.push_str("v 0 -1 0\n");
    let ring = |r: usize, k: usize| 2 + (r - 1) * segments + k % segments;
    let bottom = 2 + (rings - 1) * segments;
    for k in 0..segments {
        s.push_str(&format!("f 1 {} {}\n", ring(1, k + 1), ring(1, k)));
        s.push_str(&format!(
            "f {bottom} {} {}\n",
            ring(rings - 1, k),
            ring(rings - 1, k + 1)
        ));
    }
    for r in 1..rings - 1 {
        for k in 0..segments {
            let (a, b, c, d) = (
                ring(r, k),
                ring(r, k + 1),
                ring(r + 1, k + 1),
                ring(r + 1, k),
            );
            s.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
        }
    }
    s
}

#[test]
fn model_graph_dump_and_stats() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ball.obj"), sphere_obj(48, 24)).unwrap();
    let o = run(
        dir.path(),
        &[
            "ball.obj",
            "--preset",
            "giraffe",
            "--points",
            "600",
            "--dump-graph",
            "g.ply",
            "--stats",
            "--size",
            "64",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    for want in ["quality", "graph", "600 points"] {
        assert!(err.contains(want), "--stats should print {want}: {err}");
    }
    let ply = std::fs::read_to_string(dir.path().join("g.ply")).unwrap();
    assert!(ply.starts_with("ply\nformat ascii 1.0"));
    assert!(ply.contains("element vertex 600"), "{}", &ply[..300]);
    let faces: usize = ply
        .lines()
        .find_map(|l| l.strip_prefix("element face "))
        .unwrap()
        .parse()
        .unwrap();
    // A closed genus-0 graph: F = 2V − 4.
    assert_eq!(faces, 2 * 600 - 4);
}

#[test]
fn bad_models_give_one_clear_error_and_no_file() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad-models");
    let cases = [
        ("garbage.obj", "garbage.obj"),
        ("index-out-of-range.obj", "index-out-of-range.obj"),
        ("nan-position.obj", "non-finite"),
        ("no-triangles.obj", "no triangles"),
        ("zero-area.obj", "degenerate"),
        ("missing-buffer.gltf", "missing.bin"),
        ("truncated.gltf", "malformed glTF"),
        ("truncated.glb", "truncated.glb"),
        ("model.stl", "unsupported model format"),
        ("does-not-exist.obj", "no such file"),
        ("missing-image.gltf", "missing-image.png"),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (file, needle) in cases {
        let model = corpus.join(file);
        let o = run(
            dir.path(),
            &[
                model.to_str().unwrap(),
                "--preset",
                "giraffe",
                "--points",
                "200",
                "--dump-graph",
                "g.ply",
                "--texture",
                "t.png",
                "--size",
                "64",
            ],
        );
        let err = stderr(&o);
        assert!(!o.status.success(), "{file} should fail");
        assert!(
            err.to_lowercase().contains(&needle.to_lowercase()),
            "{file}: error should mention `{needle}`: {err}"
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{file}: one line, got: {err}"
        );
        assert!(!err.contains("panicked"), "{file}: {err}");
        assert!(files_in(dir.path()).is_empty(), "{file} left files behind");
    }
}

#[test]
fn model_preview_and_texture_bake() {
    let dir = tempfile::tempdir().unwrap();
    // A UV-mapped quad pair (a thin box's top) so the bake has a layout to fill, and a sphere
    // without UVs to check the error.
    let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
    std::fs::write(dir.path().join("quad.obj"), obj).unwrap();
    std::fs::write(dir.path().join("ball.obj"), sphere_obj(32, 16)).unwrap();
    let o = run(
        dir.path(),
        &[
            "quad.obj",
            "--preset",
            "spots",
            "--points",
            "400",
            "--texture",
            "t.png",
            "--size",
            "64",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(dir.path().join("t.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (64, 64));
    let distinct: std::collections::HashSet<_> = img.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 4, "the bake shows the pattern");
    let o = run(
        dir.path(),
        &[
            "ball.obj",
            "--preset",
            "spots",
            "--points",
            "400",
            "--preview",
            "p.png",
            "--size",
            "96",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        image::open(dir.path().join("p.png"))
            .unwrap()
            .to_rgb8()
            .dimensions(),
        (96, 96)
    );
    let o = run(
        dir.path(),
        &[
            "ball.obj",
            "--preset",
            "spots",
            "--points",
            "400",
            "--uv",
            "keep",
            "--texture",
            "none.png",
        ],
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--uv keep: the model has no texture coordinates"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("none.png").exists());
}

/// Runs the Khronos glTF validator (tools/gltf-validator, installed by `.ci/run`) on `file`.
/// Where node or the validator is missing this says so and passes, unless
/// `SDF_REQUIRE_VALIDATOR` is set (as CI sets it).
fn validate_gltf(file: &Path) {
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/gltf-validator");
    let installed = tools.join("node_modules/gltf-validator").is_dir();
    let node = Command::new("node").arg("--version").output().is_ok();
    if !(installed && node) {
        let msg = "glTF validator not installed (run `npm ci --prefix tools/gltf-validator`)";
        assert!(std::env::var_os("SDF_REQUIRE_VALIDATOR").is_none(), "{msg}");
        eprintln!("skipping validation of {}: {msg}", file.display());
        return;
    }
    let o = Command::new("node")
        .arg(tools.join("validate.mjs"))
        .arg(file)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && report.contains("\"errors\":0"),
        "validator: {report} {}",
        stderr(&o)
    );
    // What the bake replaced (the old base colour, re-indexed accessors) is pruned.
    assert!(report.contains("\"unused\":0"), "unused objects: {report}");
}

/// The model's materials, UV sets and image, as a glTF reader sees them.
fn read_gltf(file: &Path) -> (gltf::Document, Vec<gltf::image::Data>) {
    let (doc, _, images) = gltf::import(file).unwrap();
    (doc, images)
}

#[test]
fn builtin_model_bakes_to_a_valid_textured_glb_with_a_state_file() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "builtin:pebble",
        "--preset",
        "leopard",
        "--points",
        "1500",
        "--size",
        "256",
    ];
    let o = run(dir.path(), &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    for want in ["points", "regions", "utilisation", "bake"] {
        assert!(err.contains(want), "the summary names {want}: {err}");
    }
    let glb = dir.path().join("pebble_leopard.glb");
    let state = dir.path().join("pebble_leopard.sdfstate");
    assert!(state.is_file(), "the texture state sits beside the model");
    validate_gltf(&glb);
    let (doc, images) = read_gltf(&glb);
    // The default maps: base colour, normal, metallic-roughness.
    assert_eq!(images.len(), 3);
    assert_eq!((images[0].width, images[0].height), (256, 256));
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let info = prim
                .material()
                .pbr_metallic_roughness()
                .base_color_texture()
                .expect("the baked texture is the base colour");
            assert_eq!(info.tex_coord(), 0);
            assert!(prim.get(&gltf::Semantic::TexCoords(0)).is_some());
            assert!(prim.get(&gltf::Semantic::Normals).is_some());
        }
    }
    // The same seed gives the same files on any thread count.
    let again = tempfile::tempdir().unwrap();
    let o = bin()
        .current_dir(again.path())
        .env("RAYON_NUM_THREADS", "1")
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["pebble_leopard.glb", "pebble_leopard.sdfstate"] {
        assert!(
            std::fs::read(dir.path().join(f)).unwrap()
                == std::fs::read(again.path().join(f)).unwrap(),
            "{f} differs between 1 thread and the default"
        );
    }
}

#[test]
fn gltf_output_writes_bin_and_png_beside_it_and_exr_has_coverage() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            "builtin:torus",
            "--preset",
            "zebra",
            "--points",
            "1200",
            "--size",
            "128",
            "--samples",
            "4",
            "-o",
            "out.gltf",
            "--exr",
            "field.exr",
            "--texture",
            "copy.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["out.gltf", "out.bin", "out.png", "out.sdfstate", "copy.png"] {
        assert!(dir.path().join(f).is_file(), "{f} is written");
    }
    assert_eq!(
        std::fs::read(dir.path().join("out.png")).unwrap(),
        std::fs::read(dir.path().join("copy.png")).unwrap()
    );
    validate_gltf(&dir.path().join("out.gltf"));
    let image = exr::prelude::read_all_flat_layers_from_file(dir.path().join("field.exr")).unwrap();
    let layer = &image.layer_data[0];
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for want in ["R", "G", "B", "field", "region", "label", "coverage"] {
        assert!(names.iter().any(|n| n == want), "{want} in {names:?}");
    }
    let coverage = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == "coverage")
        .unwrap();
    let values: Vec<f32> = coverage.sample_data.values_as_f32().collect();
    let inside = values.iter().filter(|&&v| v == 1.0).count();
    let gutter = values.iter().filter(|&&v| v == 0.0).count();
    assert_eq!(inside + gutter, values.len(), "coverage is a mask");
    assert!(inside > values.len() / 3 && gutter > 0, "{inside} {gutter}");
}

#[test]
fn uv_layouts_that_cannot_hold_a_texture_get_a_new_atlas() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad-models");
    let dir = tempfile::tempdir().unwrap();
    let model = corpus.join("overlapping-uvs.obj");
    let o = run(
        dir.path(),
        &[model.to_str().unwrap(), "--points", "100", "--size", "64"],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("overlaps itself") && err.contains("generating a new UV atlas"),
        "{err}"
    );
    validate_gltf(&dir.path().join("overlapping-uvs_giraffe.glb"));
    // Mirrored charts alone still map every texel to one surface point: kept.
    let model = corpus.join("mirrored-uvs.obj");
    let o = run(
        dir.path(),
        &[model.to_str().unwrap(), "--points", "100", "--size", "64"],
    );
    let err = stderr(&o);
    assert!(
        o.status.success() && err.contains("the model's own UVs"),
        "{err}"
    );
}

#[test]
fn bad_bake_arguments_give_one_clear_error_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 13] = [
        (&["-o", "out.png"], "must end in .glb or .gltf"),
        // The flat check allows it; on a surface it asks for billions of points.
        (&["--set", "points.spacing=1e-4"], "points.spacing"),
        (&["--preview", "p.png", "--azimuth", "nan"], "--azimuth"),
        (&["--exr", "nodir/x.exr"], "does not exist"),
        (&["-o", "o.glb", "--texture", "o.glb"], "must end in .png"),
        // A .gltf writes its .png beside it.
        (&["-o", "o.gltf", "--texture", "o.png"], "would both write"),
        (&["--dump-graph", "graph.txt"], "must end in .ply"),
        (&["--samples", "0"], "--samples"),
        (&["--size=100000"], "out of range"),
        (&["--spacing", "0"], "--spacing"),
        (&["-o", "no/such/folder/out.glb"], "does not exist"),
        (&["--preset", "unicorn"], "no such preset"),
        (&["--set", "labels.nope=1"], "nope"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["builtin:sphere"];
        // --points would override the spacing under test.
        if extra[0] != "--spacing" && !extra.iter().any(|a| a.starts_with("points.spacing")) {
            args.extend_from_slice(&["--points", "200"]);
        }
        if !extra[0].starts_with("--size") {
            args.extend_from_slice(&["--size", "64"]);
        }
        args.extend_from_slice(extra);
        let o = run(dir.path(), &args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{extra:?} should fail");
        assert!(err.contains(needle), "{extra:?}: want `{needle}` in {err}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: one line: {err}");
        assert!(files_in(dir.path()).is_empty(), "{extra:?} left files");
    }
}

#[test]
fn options_of_the_other_mode_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [&[&str]; 4] = [
        &["--flat", "--points", "5", "-o", "x.png"],
        &["--flat", "--texture", "t.png", "-o", "x.png"],
        &["builtin:sphere", "--tileable", "-o", "x.glb"],
        &["builtin:sphere", "--azimuth", "10", "-o", "x.glb"],
    ];
    for args in cases {
        let o = run(dir.path(), args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("--"), "{args:?}: names the options: {err}");
        assert!(files_in(dir.path()).is_empty(), "{args:?} left files");
    }
    let o = run(dir.path(), &["builtin:sphere", "--tileable"]);
    assert!(stderr(&o).contains("it needs --flat"), "{}", stderr(&o));
}

#[test]
fn generated_atlases_smaller_than_a_packing_tile_bake() {
    // The packer's tiles are 64 texels: smaller atlases once tripped `clamp(64, size)`.
    let dir = tempfile::tempdir().unwrap();
    for size in ["9", "16", "48", "63"] {
        let o = run(
            dir.path(),
            &[
                "builtin:sphere",
                "--points",
                "200",
                "--size",
                size,
                "--uv",
                "generate",
                "-o",
                "s.glb",
                "-q",
            ],
        );
        assert!(o.status.success(), "--size {size}: {}", stderr(&o));
    }
}

#[test]
fn a_real_gltf_keeps_its_nodes_and_materials() {
    let duck = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/models/Duck.glb");
    if !duck.exists() {
        eprintln!(
            "skipping: {} is absent (the shared models folder)",
            duck.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            duck.to_str().unwrap(),
            "--preset",
            "poison-dart-frog",
            "--points",
            "1500",
            "--size",
            "256",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("Duck_poison-dart-frog.glb");
    validate_gltf(&out);
    let (input, _, _) = gltf::import(&duck).unwrap();
    let (output, images) = read_gltf(&out);
    assert_eq!(input.nodes().count(), output.nodes().count());
    assert_eq!(input.materials().count(), output.materials().count());
    assert_eq!(
        input
            .nodes()
            .map(|n| n.name().map(str::to_string))
            .collect::<Vec<_>>(),
        output
            .nodes()
            .map(|n| n.name().map(str::to_string))
            .collect::<Vec<_>>()
    );
    // The duck's own texture, which the baked base colour replaces, is pruned: the file
    // holds the three baked maps (base colour, normal, metallic-roughness) and no more.
    assert_eq!(images.len(), 3);
    assert_eq!(output.textures().count(), 3);
    let json = output.as_json();
    let generator = json.asset.generator.as_deref().unwrap_or("");
    assert!(generator.starts_with("sdf-bake "), "{generator}");
}

/// Bake → render → compare on the built-in model: the viewer's albedo through the baked
/// texture must match the pattern evaluated at every ray hit from the texture-state file.
#[test]
fn baked_texture_matches_the_reference_in_the_viewer() {
    use sdf_view::compare::{DisplayImage, compare};
    use sdf_view::{
        BakedAlbedo, Camera, LoadOptions, Model, ReferenceAlbedo, Scene, render_albedo,
    };
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            "builtin:pebble",
            "--preset",
            "giraffe",
            "--points",
            "3000",
            "--size",
            "1024",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let glb = dir.path().join("pebble_giraffe.glb");
    let model = Model::load(&glb, &LoadOptions::default()).unwrap();
    let scene = Scene::new(model);
    let camera = Camera::framed(&scene.bounds, 30.0, 25.0, 35.0, 160, 160).unwrap();
    let baked = render_albedo(&scene, &camera, &BakedAlbedo, None);
    let reference = ReferenceAlbedo::load(&dir.path().join("pebble_giraffe.sdfstate")).unwrap();
    let exact = render_albedo(&scene, &camera, &reference, None);
    let m = compare(
        &DisplayImage::from_linear(&baked),
        &DisplayImage::from_linear(&exact),
    )
    .unwrap();
    let covered = baked
        .pixels
        .iter()
        .filter(|p| **p != glam::Vec3::ZERO)
        .count();
    assert!(
        covered > 160 * 160 / 5,
        "the model fills the frame: {covered}"
    );
    eprintln!("baked vs reference albedo: {m:?}");
    assert!(m.psnr > 38.0, "baked vs reference albedo: {m:?}");
}

/// Bakes `obj` (written as `ball.obj`) with the spots preset and `--stats`; returns the folder
/// and the summary, after checking that the bake succeeded.
fn bake_ball_with_stats(obj: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ball.obj"), obj).unwrap();
    let o = run(
        dir.path(),
        &[
            "ball.obj", "--preset", "spots", "--points", "800", "--size", "128", "--stats",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    (dir, err)
}

#[test]
fn inconsistently_wound_obj_bakes_and_comes_out_consistently_wound() {
    // The test sphere with every third face written the other way round.
    let obj: String = sphere_obj(32, 16)
        .lines()
        .enumerate()
        .map(|(i, l)| match l.strip_prefix("f ") {
            Some(f) if i % 3 == 0 => {
                let v: Vec<&str> = f.split(' ').collect();
                format!("f {} {} {}\n", v[0], v[2], v[1])
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let (dir, err) = bake_ball_with_stats(&obj);
    assert!(err.contains("0 isolated"), "the graph is whole: {err}");
    assert!(
        err.contains("320 triangles were wound against their neighbours"),
        "{err}"
    );
    let glb = dir.path().join("ball_spots.glb");
    validate_gltf(&glb);
    let (doc, buffers, _) = gltf::import(&glb).unwrap();
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
            let nrm: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
            let idx: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            for t in idx.chunks(3) {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| glam::Vec3::from(pos[i as usize]));
                let face = (b - a).cross(c - a);
                // Every face turns outwards, as the majority did, and its vertex normals agree
                // (they would cancel where neighbours disagreed).
                assert!(face.dot(a + b + c) > 0.0, "face {t:?} turns inwards");
                for &i in t {
                    assert!(glam::Vec3::from(nrm[i as usize]).dot(face) > 0.0);
                }
            }
        }
    }
}

#[test]
fn duplicated_faces_are_dropped_from_the_surface_and_keep_their_twins_texture() {
    // The test sphere with every fifth face written twice, the second time turned round (a
    // double-sided face): before, every edge of those faces was non-manifold.
    let mut faces = 0;
    let obj: String = sphere_obj(32, 16)
        .lines()
        .map(|l| match l.strip_prefix("f ") {
            Some(f) => {
                faces += 1;
                let v: Vec<&str> = f.split(' ').collect();
                if faces % 5 == 0 {
                    format!("{l}\nf {} {} {}\n", v[0], v[2], v[1])
                } else {
                    format!("{l}\n")
                }
            }
            None => format!("{l}\n"),
        })
        .collect();
    let (dir, err) = bake_ball_with_stats(&obj);
    assert!(
        err.contains(&format!("{} duplicates dropped", faces / 5)),
        "{err}"
    );
    assert!(
        err.contains("0 non-manifold") && err.contains("0 isolated"),
        "{err}"
    );
    let utilisation: f32 = err
        .split("utilisation ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.trim_end_matches('%').parse().ok())
        .expect("the summary gives the utilisation");
    assert!(utilisation >= 50.0, "{err}");
    validate_gltf(&dir.path().join("ball_spots.glb"));
}

#[test]
fn a_printed_preset_renders_as_the_preset_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let set = ["--set", "field.blend=0.002"];
    let o = run(
        d,
        &[&["--print-preset", "--preset", "leopard"][..], &set].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(d.join("mine.toml"), &o.stdout).unwrap();
    let flat = ["--flat", "--size", "96"];
    let a = run(
        d,
        &[&flat[..], &["--preset", "leopard", "-o", "a.png"], &set].concat(),
    );
    let b = run(
        d,
        &[&flat[..], &["--preset", "mine.toml", "-o", "b.png"]].concat(),
    );
    assert!(a.status.success() && b.status.success(), "{}", stderr(&b));
    assert_eq!(
        std::fs::read(d.join("a.png")).unwrap(),
        std::fs::read(d.join("b.png")).unwrap()
    );
    // A preset file's syntax error names its line.
    std::fs::write(
        d.join("bad.toml"),
        "[points]\nkind = \"poisson\"\nspacing = = 3\n",
    )
    .unwrap();
    let o = run(d, &["--flat", "--preset", "bad.toml", "-o", "c.png"]);
    assert!(stderr(&o).contains("line 3"), "{}", stderr(&o));
}

#[test]
fn flat_only_preset_features_are_named_on_a_model() {
    let dir = tempfile::tempdir().unwrap();
    let bake = |preset: &str| {
        let o = run(
            dir.path(),
            &[
                "builtin:sphere",
                "--preset",
                preset,
                "--points",
                "400",
                "--size",
                "64",
                "-q",
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    assert!(bake("density-spots").contains("points.density"));
    assert!(bake("ring-boundary").contains("points.rings"));
    assert!(!bake("leopard").contains("no effect"));
}

/// Reads a float accessor's elements (tightly packed or strided) from an imported glTF.
fn floats<const N: usize>(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data]) -> Vec<[f32; N]> {
    let view = acc.view().unwrap();
    let data = &buffers[view.buffer().index()];
    let stride = view.stride().unwrap_or(4 * N);
    let start = view.offset() + acc.offset();
    (0..acc.count())
        .map(|i| {
            std::array::from_fn(|k| {
                let at = start + i * stride + 4 * k;
                f32::from_le_bytes(data[at..at + 4].try_into().unwrap())
            })
        })
        .collect()
}

#[test]
fn model_maps_are_valid_gltf_with_tangents_unit_normals_and_bounded_heights() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "builtin:pebble",
        "--preset",
        "giraffe",
        "--points",
        "3000",
        "--size",
        "256",
        "--maps",
        "basecolor,height,normal,roughness,metallic,id",
        "-o",
        "p.gltf",
        "--exr",
        "p.exr",
    ];
    let o = run(dir.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "p.gltf",
        "p.bin",
        "p.png",
        "p_normal.png",
        "p_metallicRoughness.png",
        "p_height.png",
        "p_id.png",
        "p.exr",
        "p.sdfstate",
    ] {
        assert!(dir.path().join(f).is_file(), "{f} written");
    }
    let gltf = dir.path().join("p.gltf");
    validate_gltf(&gltf);
    let (doc, buffers, _) = gltf::import(&gltf).unwrap();
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let mat = prim.material();
            let normal = mat.normal_texture().expect("a normal map");
            assert_eq!(normal.scale(), 1.0);
            let pbr = mat.pbr_metallic_roughness();
            assert!(pbr.metallic_roughness_texture().is_some());
            assert_eq!((pbr.metallic_factor(), pbr.roughness_factor()), (1.0, 1.0));
            let t = floats::<4>(&prim.get(&gltf::Semantic::Tangents).unwrap(), &buffers);
            let n = floats::<3>(&prim.get(&gltf::Semantic::Normals).unwrap(), &buffers);
            assert_eq!(t.len(), n.len());
            for (t, n) in t.iter().zip(&n) {
                let len = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
                let dot = t[0] * n[0] + t[1] * n[1] + t[2] * n[2];
                assert!((len - 1.0).abs() < 1e-4 && dot.abs() < 1e-3, "{t:?} {n:?}");
                assert!(t[3] == 1.0 || t[3] == -1.0);
            }
        }
    }
    // The normal map: unit normals (to 8-bit rounding), facing out, some tilted.
    let nm = image::open(dir.path().join("p_normal.png"))
        .unwrap()
        .to_rgb8();
    let mut tilted = 0;
    for p in nm.pixels() {
        let v = p.0.map(|c| c as f32 / 255.0 * 2.0 - 1.0);
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        assert!((len - 1.0).abs() < 0.02 && v[2] > 0.0, "{v:?}");
        tilted += usize::from(v[2] < 0.98);
    }
    assert!(tilted > 500, "{tilted} tilted texels");
    // Height: 16-bit, raised patches reach the plateau.
    let h = image::open(dir.path().join("p_height.png")).unwrap();
    let h = h.as_luma16().expect("a 16-bit grey height map");
    assert!(h.pixels().any(|p| p.0[0] == 65535) && h.pixels().any(|p| p.0[0] == 0));
    // EXR: the field is finite and bounded, heights in [0, 1], normals unit length.
    let exr = exr::prelude::read_all_flat_layers_from_file(dir.path().join("p.exr")).unwrap();
    let layer = &exr.layer_data[0];
    let channel = |name: &str| -> Vec<f32> {
        let c = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no {name} channel"));
        c.sample_data.values_as_f32().collect()
    };
    let (field, height) = (channel("field"), channel("height"));
    assert!(field.iter().all(|f| f.is_finite() && f.abs() < 1.0));
    assert!(height.iter().all(|h| (0.0..=1.0).contains(h)));
    let (x, y, z) = (
        channel("normal.X"),
        channel("normal.Y"),
        channel("normal.Z"),
    );
    for i in 0..x.len() {
        let len = (x[i] * x[i] + y[i] * y[i] + z[i] * z[i]).sqrt();
        assert!((len - 1.0).abs() < 1e-4);
    }
    // Bit-identical on one thread.
    let again = tempfile::tempdir().unwrap();
    let o = bin()
        .current_dir(again.path())
        .env("RAYON_NUM_THREADS", "1")
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "p.bin",
        "p_normal.png",
        "p_metallicRoughness.png",
        "p_height.png",
        "p_id.png",
        "p.exr",
    ] {
        assert!(
            std::fs::read(dir.path().join(f)).unwrap()
                == std::fs::read(again.path().join(f)).unwrap(),
            "{f} differs between 1 thread and the default"
        );
    }
}

#[test]
fn flat_maps_tile_and_take_samples() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        dir.path(),
        &[
            "--flat",
            "--preset",
            "tortoise-shell",
            "--size",
            "64",
            "--tileable",
            "--samples",
            "4",
            "--maps",
            "height,normal,roughness,metallic,id",
            "-o",
            "t.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for m in ["", "_height", "_normal", "_roughness", "_metallic", "_id"] {
        let f = dir.path().join(format!("t{m}.png"));
        let img = image::open(&f).unwrap();
        assert_eq!((img.width(), img.height()), (64, 64), "{m}");
    }
    assert!(
        image::open(dir.path().join("t_height.png"))
            .unwrap()
            .as_luma16()
            .is_some()
    );
    assert_eq!(files_in(dir.path()).len(), 6);
}

#[test]
fn unknown_map_names_give_one_clear_error_and_no_file() {
    for args in [
        &["builtin:pebble", "--maps", "basecolor,gloss"][..],
        &["--flat", "--maps", "bump", "-o", "x.png"][..],
    ] {
        let dir = tempfile::tempdir().unwrap();
        let o = run(dir.path(), args);
        assert!(!o.status.success());
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("unknown map") && err.contains("normal"),
            "{err}"
        );
        assert!(files_in(dir.path()).is_empty(), "no file written");
    }
}

/// Issue #17: `contact-sheet --help` explains its arguments (its parsing was hand-rolled and
/// printed an error), and a bad column count is one clear error.
#[test]
fn contact_sheet_has_help_and_checks_its_arguments() {
    let sheet = || Command::new(env!("CARGO_BIN_EXE_contact-sheet"));
    let o = sheet().arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    for word in [
        "Usage:",
        "<OUT>",
        "<COLUMNS>",
        "<IMAGES>...",
        "Images per row",
    ] {
        assert!(help.contains(word), "{word}: {help}");
    }
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    image::RgbImage::from_pixel(4, 3, image::Rgb([200, 10, 10]))
        .save(&a)
        .unwrap();
    let out = dir.path().join("sheet.png");
    let o = sheet().arg(&out).arg("0").arg(&a).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("COLUMNS"), "{}", stderr(&o));
    assert!(!out.exists());
    let o = sheet().arg(&out).arg("2").arg(&a).arg(&a).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // Two images of 4 × 3 and gaps of 8 around them.
    assert_eq!(image::open(&out).unwrap().width(), 2 * (4 + 8) + 8);
}

/// The largest angle (degrees) between the normals of neighbouring texels of a tangent-space
/// normal map (8-bit, `(n + 1)/2`).
fn largest_neighbour_angle(path: &Path) -> f32 {
    let img = image::open(path).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    let n = |x: u32, y: u32| {
        let p = img.get_pixel(x, y).0.map(|c| c as f32 / 255.0 * 2.0 - 1.0);
        glam::Vec3::from_array(p).normalize()
    };
    let mut worst = 0.0f32;
    for y in 0..h {
        for x in 0..w {
            let a = n(x, y);
            for b in [
                (x + 1 < w).then(|| n(x + 1, y)),
                (y + 1 < h).then(|| n(x, y + 1)),
            ]
            .into_iter()
            .flatten()
            {
                worst = worst.max(a.angle_between(b).to_degrees());
            }
        }
    }
    worst
}

/// A flat texture is one chart: between neighbouring texels of its normal map the normal
/// turns by at most curvature × texel (the height is C1) plus 8-bit rounding (under 0.7°).
/// At 2048² the turn is at most 22° (giraffe), 20° (tortoise shell) and 31° (coral maze,
/// whose ridges are narrowest), and it shrinks with the texel: by 0.6–0.8 from 1024², on
/// the way to halving once the narrowest band spans several texels (giraffe: 0.58 from
/// 2048² to 4096²). A crease would keep its angle at any size (sdf-core's
/// `the_region_field_has_no_creases_and_the_strawman_does` shows one).
#[test]
fn normal_maps_turn_smoothly_between_neighbouring_texels() {
    for preset in ["giraffe", "tortoise-shell", "coral-maze"] {
        let dir = tempfile::tempdir().unwrap();
        let mut worst = Vec::new();
        for size in ["1024", "2048"] {
            let o = run(
                dir.path(),
                &[
                    "--flat", "--preset", preset, "--size", size, "--maps", "normal", "-o", "t.png",
                ],
            );
            assert!(o.status.success(), "{}", stderr(&o));
            worst.push(largest_neighbour_angle(&dir.path().join("t_normal.png")));
        }
        eprintln!("{preset}: largest neighbour-normal angle at 1024² and 2048²: {worst:?}°");
        assert!(worst[1] <= 0.8 * worst[0] + 0.7, "{preset}: {worst:?}");
        assert!(worst[1] <= 32.0, "{preset}: {worst:?}");
    }
}
