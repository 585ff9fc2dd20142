//! Loading real files (OBJ + MTL with the v flip, glTF), reference mode, and the binary's
//! behaviour on good and bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use sdf_core::srgb_to_linear;
use sdf_view::{BakedAlbedo, Camera, LoadOptions, Model, ReferenceAlbedo, Scene, render_albedo};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sdf-view"))
}

/// Runs `command` and asserts that it succeeds, showing its stderr otherwise.
fn succeed(command: &mut Command) {
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn shared_model(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/models")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("SKIPPED: {} not found (shared models absent)", p.display());
        None
    }
}

/// A 4x2 PNG and an OBJ quad filling a 90° head-on view; OBJ vt (0,0) is the bottom-left.
fn write_obj_quad(dir: &Path) -> image::RgbaImage {
    let mut img = image::RgbaImage::new(4, 2);
    for (x, y, p) in img.enumerate_pixels_mut() {
        p.0 = [
            (x * 60) as u8,
            (y * 200) as u8,
            30 + (x * 40 + y * 10) as u8,
            255,
        ];
    }
    img.save(dir.join("quad.png")).unwrap();
    std::fs::write(
        dir.join("quad.mtl"),
        "newmtl m\nKd 0.8 0.8 0.8\nmap_Kd quad.png\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("quad.obj"),
        "mtllib quad.mtl\nv -2 -1 0\nv 2 -1 0\nv 2 1 0\nv -2 1 0\n\
         vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3 4/4\n",
    )
    .unwrap();
    img
}

/// The albedo of `write_obj_quad`'s quad, seen head-on at the image's resolution, is the
/// image itself (sRGB decoded), texel for texel.
fn assert_shows_image(scene: &Scene, img: &image::RgbaImage) {
    let cam = Camera::look_at(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::Y, 90.0, 4, 2).unwrap();
    let film = render_albedo(scene, &cam, &BakedAlbedo, None);
    for (x, y, p) in img.enumerate_pixels() {
        let expect = Vec3::from_array([0, 1, 2].map(|c| srgb_to_linear(p.0[c] as f32 / 255.0)));
        let got = film.get(x, y);
        assert!(
            (got - expect).abs().max_element() < 1e-4,
            "({x},{y}) {got} vs {expect}"
        );
    }
}

#[test]
fn obj_with_mtl_texture_is_upright() {
    let dir = tempfile::tempdir().unwrap();
    let img = write_obj_quad(dir.path());
    let model = Model::load(&dir.path().join("quad.obj"), &LoadOptions::default()).unwrap();
    assert_eq!(model.triangles.len(), 2);
    // No normals in the file: computed, pointing +Z.
    assert!(
        model
            .triangles
            .iter()
            .all(|t| t.n.iter().all(|n| (*n - Vec3::Z).length() < 1e-6))
    );
    let scene = Scene::new(model);
    assert_shows_image(&scene, &img);
}

#[test]
fn gltf_samples_load() {
    let Some(duck) = shared_model("Duck.glb") else {
        return;
    };
    let model = Model::load(&duck, &LoadOptions::default()).unwrap();
    assert_eq!(model.triangles.len(), 4212);
    assert!(
        model
            .materials
            .iter()
            .any(|m| m.base_colour_texture.is_some())
    );
    let Some(bt) = shared_model("BoxTextured.glb") else {
        return;
    };
    // This copy is Draco-compressed: `sdf_model::open` decodes it.
    let model = Model::load(&bt, &LoadOptions::default()).unwrap();
    assert_eq!(model.triangles.len(), 12);
}

#[test]
fn gltf_node_transform_material_and_sampler() {
    // One triangle, TEXCOORD_1 used by the base colour texture, a mirrored-repeat sampler, and
    // a node that scales by 2 and translates by (1, 2, 3).
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Vec::new();
    for v in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for uv in [[0f32, 0.0], [2.0, 0.0], [0.0, 1.0]] {
        for c in uv {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    std::fs::write(dir.path().join("t.bin"), &bin).unwrap();
    image::RgbaImage::from_pixel(2, 2, image::Rgba([255, 128, 0, 255]))
        .save(dir.path().join("t.png"))
        .unwrap();
    let json = r#"{
      "asset": {"version": "2.0"},
      "extensionsUsed": ["KHR_texture_transform"],
      "scene": 0,
      "scenes": [{"nodes": [0]}],
      "nodes": [{"children": [1], "translation": [1, 2, 3]}, {"mesh": 0, "scale": [2, 2, 2]}],
      "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_1": 1}, "material": 0}]}],
      "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 1, 1, 1],
          "baseColorTexture": {"index": 0, "texCoord": 1,
            "extensions": {"KHR_texture_transform": {"offset": [0.25, 0.5], "rotation": 1.5707964, "scale": [2, 3]}}}, "metallicFactor": 0.0, "roughnessFactor": 0.7}}],
      "textures": [{"source": 0, "sampler": 0}],
      "samplers": [{"wrapS": 33648, "wrapT": 33071}],
      "images": [{"uri": "t.png"}],
      "buffers": [{"uri": "t.bin", "byteLength": 60}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}],
      "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}
      ]
    }"#;
    let path = dir.path().join("t.gltf");
    std::fs::write(&path, json).unwrap();
    let model = Model::load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(model.triangles.len(), 1);
    let t = &model.triangles[0];
    assert_eq!(
        t.p,
        [
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(3.0, 2.0, 3.0),
            Vec3::new(1.0, 4.0, 3.0)
        ]
    );
    assert!(
        t.n.iter().all(|n| (*n - Vec3::Z).length() < 1e-6),
        "computed normals"
    );
    assert_eq!(t.uv[1][1], glam::Vec2::new(2.0, 0.0));
    let m = &model.materials[t.material as usize];
    assert_eq!(m.base_colour.x, 0.5);
    assert_eq!((m.metallic, m.roughness), (0.0, 0.7));
    assert!(m.wants_ggx());
    let slot = m.base_colour_texture.unwrap();
    // The material reads TEXCOORD_1: slot 0 holds that set.
    assert_eq!((slot.texcoord, m.uv_sets[0]), (0, 1));
    assert_eq!(t.uv[0][1], glam::Vec2::new(2.0, 0.0));
    // KHR_texture_transform: scale (2, 3), rotate 90°, offset (0.25, 0.5).
    let t = slot.transform.expect("texture transform");
    let uv = t.apply(glam::Vec2::new(1.0, 0.0));
    assert!((uv - glam::Vec2::new(0.25, -1.5)).length() < 1e-5, "{uv}");
    let tex = &model.textures[slot.texture];
    assert_eq!(tex.wrap_s, sdf_view::WrapMode::MirroredRepeat);
    assert_eq!(tex.wrap_t, sdf_view::WrapMode::ClampToEdge);
    assert!((tex.image.texels[0].y - srgb_to_linear(128.0 / 255.0)).abs() < 1e-6);
}

#[test]
fn reference_mode_evaluates_the_pattern() {
    use sdf_surface::{SurfaceOptions, SurfaceTexture, test_shapes};
    let raw = test_shapes::icosphere(1.0, 3);
    let mesh = raw.weld().unwrap();
    let preset = sdf_core::Preset::builtin("random-binary").unwrap();
    let options = SurfaceOptions {
        seed: 2,
        points: Some(300),
        ..SurfaceOptions::default()
    };
    let tex = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("sphere.state");
    std::fs::write(&state, tex.state(&preset).to_bytes()).unwrap();
    let reference = ReferenceAlbedo::load(&state).unwrap();

    let triangles = raw
        .triangles
        .iter()
        .map(|t| sdf_view::Triangle {
            p: t.map(|i| raw.positions[i as usize]),
            n: [Vec3::ZERO; 3],
            uv: [[glam::Vec2::ZERO; 3]; sdf_view::UV_SLOTS],
            t: Default::default(),
            material: 0,
        })
        .collect::<Vec<_>>();
    let mut model = Model {
        triangles,
        ..Model::default()
    };
    sdf_view::compute_normals(&mut model.triangles);
    let scene = Scene::new(model);
    let cam = Camera::framed(&scene.bounds, 10.0, 10.0, 40.0, 24, 24).unwrap();
    let film = render_albedo(&scene, &cam, &reference, None);
    let hit: Vec<Vec3> = film
        .pixels
        .iter()
        .copied()
        .filter(|p| *p != Vec3::ZERO)
        .collect();
    assert!(hit.len() > 50);
    assert!(hit.iter().all(|p| p.is_finite()));
    let distinct = hit
        .iter()
        .filter(|p| (**p - hit[0]).length() > 0.05)
        .count();
    assert!(distinct > 5, "a pattern, not a flat colour");

    // A state fits the model it was made for, not another one (here: the same sphere moved).
    reference.check_fits(&scene, &state).unwrap();
    let moved = Model {
        triangles: scene
            .model
            .triangles
            .iter()
            .map(|t| sdf_view::Triangle {
                p: t.p.map(|p| p + Vec3::new(3.0, 0.0, 0.0)),
                ..*t
            })
            .collect(),
        ..Model::default()
    };
    let err = reference
        .check_fits(&Scene::new(moved), &state)
        .unwrap_err();
    assert!(err.to_string().contains("another model"), "{err}");

    assert!(ReferenceAlbedo::load(&dir.path().join("missing.state")).is_err());
    std::fs::write(dir.path().join("bad.state"), b"not a state").unwrap();
    assert!(ReferenceAlbedo::load(&dir.path().join("bad.state")).is_err());
}

#[test]
fn cli_render_and_compare() {
    let dir = tempfile::tempdir().unwrap();
    write_obj_quad(dir.path());
    let obj = dir.path().join("quad.obj");
    // The same render (same seed) to PNG and to EXR.
    let render = |to: &std::path::Path| {
        succeed(
            bin()
                .args(["render", obj.to_str().unwrap(), "-o", to.to_str().unwrap()])
                .args([
                    "--width", "32", "--height", "16", "--spp", "4", "--quiet", "--sun", "0,45,2",
                ]),
        );
    };
    let a = dir.path().join("a.png");
    render(&a);
    let b = dir.path().join("b.exr");
    render(&b);
    // Same seed, PNG vs EXR: equal up to 8-bit quantisation.
    let diff = dir.path().join("diff.png");
    let out = bin()
        .args([
            "compare",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--diff",
        ])
        .arg(&diff)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // --json on a render: the summary on stdout.
    let j = dir.path().join("j.png");
    let o = bin()
        .args(["render", obj.to_str().unwrap(), "-o", j.to_str().unwrap()])
        .args([
            "--width", "32", "--height", "16", "--spp", "4", "--json", "--sun", "0,45,2",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (v["width"].as_u64(), v["spp"].as_u64()),
        (Some(32), Some(4)),
        "{v}"
    );
    assert_eq!(v["triangles"].as_u64(), Some(2), "{v}");
    assert!(v["output"].as_str().unwrap().ends_with("j.png"), "{v}");
    assert!(v["render_seconds"].as_f64().unwrap() >= 0.0);
    let psnr: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("PSNR "))
        .and_then(|l| l.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(psnr > 50.0, "{text}");
    assert!(diff.exists());

    // Scene file with a relative model path.
    std::fs::write(
        dir.path().join("s.toml"),
        "model = \"quad.obj\"\nwidth = 8\nheight = 8\nspp = 2\npreset = \"giraffe\"\nseed = 3\nsize = 256\n[camera]\nazimuth = 0\nelevation = 0\n[lights]\nsky_gradient = true\n",
    )
    .unwrap();
    let c = dir.path().join("c.png");
    succeed(
        bin()
            .args(["render", "--quiet", "--scene"])
            .arg(dir.path().join("s.toml"))
            .arg("-o")
            .arg(&c),
    );
    assert_eq!(image::open(&c).unwrap().width(), 8);
}

#[test]
fn cli_errors_are_one_line_and_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.obj");
    let check = |args: &[&str], needle: &str| {
        let out = bin().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    };
    check(
        &["render", missing.to_str().unwrap(), "-o", "/tmp/x.png"],
        "not found",
    );
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "this is not an obj\n").unwrap();
    check(
        &[
            "render",
            bad.to_str().unwrap(),
            "-o",
            "/tmp/x.png",
            "--quiet",
        ],
        "bad.obj",
    );
    let junk = dir.path().join("junk.glb");
    std::fs::write(&junk, b"garbage").unwrap();
    check(
        &["render", junk.to_str().unwrap(), "-o", "/tmp/x.png"],
        "junk.glb",
    );
    check(
        &["render", bad.to_str().unwrap(), "-o", "/tmp/x.bmp"],
        ".png or .exr",
    );
    check(
        &["render", bad.to_str().unwrap(), "--sun", "1,2"],
        "AZIMUTH,ELEVATION,INTENSITY",
    );
    let p1 = dir.path().join("p1.png");
    let p2 = dir.path().join("p2.png");
    image::RgbImage::new(4, 4).save(&p1).unwrap();
    image::RgbImage::new(4, 5).save(&p2).unwrap();
    check(
        &["compare", p1.to_str().unwrap(), p2.to_str().unwrap()],
        "sizes differ",
    );
    check(
        &["compare", p1.to_str().unwrap(), missing.to_str().unwrap()],
        "not found",
    );
    let bad_scene = dir.path().join("s.toml");
    std::fs::write(&bad_scene, "model = 3\n").unwrap();
    check(
        &["render", "--scene", bad_scene.to_str().unwrap()],
        "s.toml",
    );
}

fn bad_model(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/bad-models")
        .join(file)
}

/// Broken files of `tests/bad-models`: one line naming the problem, a non-zero exit that is
/// not a panic, no image written.
#[test]
fn bad_models_fail_with_one_clear_line() {
    let cases = [
        ("node-cycle.gltf", "node 0 is its own ancestor"),
        ("node-own-child.gltf", "node 0 is its own ancestor"),
        ("node-fan-out.gltf", "places more than 1000000 nodes"),
        (
            "triangle-fan-out.gltf",
            "places more than 10000000 triangles",
        ),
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
        ("float-indices.gltf", "index accessor 1 is Scalar F32"),
        ("short-stride.gltf", "byteStride 4"),
        ("view-past-buffer.gltf", "buffer view 1"),
        (
            "index-count-too-large.gltf",
            "index accessor 1: 1000 elements",
        ),
        ("bad-percent-escape.gltf", "percent-escape"),
        ("empty.glb", "the file is empty"),
        ("corrupt-texture.glb", "image 0 (`albedo`)"),
        ("missing-buffer.gltf", "missing.bin"),
        ("missing-image.gltf", "missing-image.png"),
        ("nan-position.obj", "not finite"),
    ];
    for (file, needle) in cases {
        let dir = tempfile::tempdir().unwrap();
        let out = bin()
            .current_dir(dir.path())
            .args(["render", bad_model(file).to_str().unwrap()])
            .args([
                "-o", "x.png", "--width", "16", "--height", "16", "--spp", "1",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{file} should fail: {err}");
        assert_ne!(out.status.code(), Some(101), "{file} panicked: {err}");
        assert!(out.status.code().is_some(), "{file} was killed: {err}");
        assert!(!err.contains("panicked"), "{file}: {err}");
        assert!(
            err.contains(needle),
            "{file}: should mention `{needle}`: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{file}: one line: {err}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{file}");
    }
}

#[test]
fn percent_escaped_buffer_uri_loads() {
    let model = Model::load(&bad_model("percent-escape.gltf"), &LoadOptions::default()).unwrap();
    assert_eq!(model.triangles.len(), 4);
    // Small models are fine down to sdf_model::MIN_EXTENT, the bake's limit too.
    let dir = tempfile::tempdir().unwrap();
    let tiny = dir.path().join("tiny.obj");
    std::fs::write(&tiny, "v 0 0 0\nv 1e-6 0 0\nv 0 1e-6 0\nf 1 2 3\n").unwrap();
    assert_eq!(
        Model::load(&tiny, &LoadOptions::default())
            .unwrap()
            .triangles
            .len(),
        1
    );
    std::fs::write(&tiny, "v 0 0 0\nv 1e-20 0 0\nv 0 1e-20 0\nf 1 2 3\n").unwrap();
    let e = Model::load(&tiny, &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("scale it up"), "{e}");
}

#[test]
fn compare_thresholds_set_the_exit_status() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    image::RgbImage::from_pixel(16, 16, image::Rgb([100, 100, 100]))
        .save(&a)
        .unwrap();
    image::RgbImage::from_pixel(16, 16, image::Rgb([110, 100, 100]))
        .save(&b)
        .unwrap();
    let status = |extra: &[&str]| {
        let o = bin()
            .arg("compare")
            .arg(&a)
            .arg(&b)
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // |Δ| = 10/255 on a third of the channels: PSNR ≈ 32.9 dB.
    assert_eq!(status(&[]).0, Some(0));
    assert_eq!(status(&["--min-psnr", "30"]).0, Some(0));
    let (code, err) = status(&["--min-psnr", "40"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("below --min-psnr 40"), "{err}");
    assert_eq!(status(&["--min-ssim", "1.01"]).0, Some(1));
    // Flat images: SSIM is the luminance term (2pq + C1) / (p² + q² + C1) of their lumas,
    // p = 100/255 and q = (0.299·110 + 0.701·100)/255: 0.99957.
    assert_eq!(status(&["--min-ssim", "0.9995"]).0, Some(0));
    let (code, err) = status(&["--min-ssim", "0.9996"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("SSIM 0.99957 is below --min-ssim 0.9996"),
        "{err}"
    );
    // Under the 11×11 window SSIM is undefined: said so, and no --min-ssim is met.
    let small = dir.path().join("small.png");
    image::RgbImage::from_pixel(8, 8, image::Rgb([100, 100, 100]))
        .save(&small)
        .unwrap();
    let o = bin()
        .arg("compare")
        .arg(&small)
        .arg(&small)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("SSIM n/a (under 11×11 pixels)"));
    let o = bin()
        .arg("compare")
        .arg(&small)
        .arg(&small)
        .args(["--min-ssim", "0.5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    // --json: the same figures and verdict, as one object on stdout.
    let json = |extra: &[&str]| {
        let o = bin()
            .arg("compare")
            .arg(&a)
            .arg(&b)
            .arg("--json")
            .args(extra)
            .output()
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (o.status.code(), v)
    };
    let (code, v) = json(&["--min-psnr", "30"]);
    assert_eq!(code, Some(0));
    assert!((v["psnr"].as_f64().unwrap() - 32.9).abs() < 0.1, "{v}");
    assert!((v["ssim"].as_f64().unwrap() - 0.99957).abs() < 1e-5, "{v}");
    assert_eq!(v["pass"], true);
    let (code, v) = json(&["--min-psnr", "40"]);
    assert_eq!((code, &v["pass"]), (Some(1), &serde_json::json!(false)));
    // Identical images: the infinite PSNR is null.
    let o = bin()
        .arg("compare")
        .arg(&a)
        .arg(&a)
        .arg("--json")
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["psnr"].is_null() && v["mae"] == 0.0, "{v}");
}

/// The quad of `write_obj_quad` as glTF with three UV sets: only TEXCOORD_2 maps the texture
/// upright; sets 0 and 1 are wrong on purpose. The material reads `texCoord: 2`, as a bake
/// that leaves the model's own sets alone writes it.
#[test]
fn gltf_textures_read_the_uv_set_their_material_names() {
    let dir = tempfile::tempdir().unwrap();
    let img = write_obj_quad(dir.path());
    let pos: [[f32; 3]; 4] = [[-2., -1., 0.], [2., -1., 0.], [2., 1., 0.], [-2., 1., 0.]];
    // glTF's v points down: the bottom-left corner is (0, 1).
    let right: [[f32; 2]; 4] = [[0., 1.], [1., 1.], [1., 0.], [0., 0.]];
    let wrong: [[f32; 2]; 4] = [[0.5, 0.5]; 4];
    let idx: [u16; 6] = [0, 1, 2, 0, 2, 3];
    let mut bin: Vec<u8> = pos.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    for set in [wrong, wrong, right] {
        bin.extend(set.iter().flatten().flat_map(|v| v.to_le_bytes()));
    }
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.path().join("quad.bin"), &bin).unwrap();
    let view = |offset: usize, length: usize| {
        format!("{{\"buffer\":0,\"byteOffset\":{offset},\"byteLength\":{length}}}")
    };
    let uv_accessor = |v: usize| {
        format!("{{\"bufferView\":{v},\"componentType\":5126,\"count\":4,\"type\":\"VEC2\"}}")
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1,"TEXCOORD_1":2,"TEXCOORD_2":3}},"indices":4,"material":0}}]}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0,"texCoord":2}},"metallicFactor":0}}}}],
        "textures":[{{"source":0,"sampler":0}}],"samplers":[{{"magFilter":9728}}],"images":[{{"uri":"quad.png"}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-2,-1,0],"max":[2,1,0]}},{},{},{},
            {{"bufferView":4,"componentType":5123,"count":6,"type":"SCALAR"}}],
        "bufferViews":[{},{},{},{},{}],
        "buffers":[{{"byteLength":{},"uri":"quad.bin"}}]}}"#,
        uv_accessor(1),
        uv_accessor(2),
        uv_accessor(3),
        view(0, 48),
        view(48, 32),
        view(80, 32),
        view(112, 32),
        view(144, 12),
        bin.len()
    );
    let path = dir.path().join("quad.gltf");
    std::fs::write(&path, json).unwrap();
    let model = Model::load(&path, &LoadOptions::default()).unwrap();
    assert!(model.warnings.is_empty(), "{:?}", model.warnings);
    let scene = Scene::new(model);
    assert_shows_image(&scene, &img);
}

/// Issue #17: `render --help` says what the image and camera options do and their
/// defaults, and the output file, defaulted or not, is named on stderr.
#[test]
fn render_help_gives_defaults_and_the_output_is_named() {
    let o = bin().args(["render", "--help"]).output().unwrap();
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    // An option's entry: from its line to the next option's.
    let entry = |option: &str| -> String {
        let mut lines = help.lines().skip_while(|l| {
            !l.trim_start()
                .split([' ', ','])
                .any(|w| w == option || w.starts_with(&format!("{option}=")))
        });
        let first = lines
            .next()
            .unwrap_or_else(|| panic!("no {option} in\n{help}"));
        let rest = lines.take_while(|l| !l.trim_start().starts_with('-'));
        std::iter::once(first)
            .chain(rest)
            .collect::<Vec<_>>()
            .join(" ")
    };
    for (option, default) in [
        ("--width", "[default: 512]"),
        ("--height", "[default: 512]"),
        ("--look-at", "[default: the model's centre]"),
        ("--up", "[default: 0,1,0]"),
        ("--tonemap", "[default: clamp]"),
        ("--output", "render.png"),
    ] {
        let e = entry(option);
        assert!(e.contains(default), "{option}: {e}");
        // Some words of explanation besides the option and its default.
        assert!(e.split_whitespace().count() >= 5, "{option}: {e}");
    }
    assert!(entry("--sun").contains("AZIMUTH,ELEVATION,INTENSITY"));

    // Without -o the render goes to render.png in the current folder, and says so.
    let dir = tempfile::tempdir().unwrap();
    write_obj_quad(dir.path());
    let o = bin()
        .current_dir(dir.path())
        .args([
            "render", "quad.obj", "--width", "8", "--height", "4", "--spp", "1",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("-> render.png"), "{err}");
    assert_eq!(
        image::open(dir.path().join("render.png")).unwrap().width(),
        8
    );
}

/// Issue #17: `-v` tells each stage's time and figures on stderr, and the image is the one a
/// plain render writes; with `-q` it is refused.
#[test]
fn verbose_names_every_stage_and_changes_no_pixel() {
    let dir = tempfile::tempdir().unwrap();
    write_obj_quad(dir.path());
    let run = |extra: &[&str], out: &str| {
        bin()
            .current_dir(dir.path())
            .args([
                "render", "quad.obj", "--width", "16", "--height", "8", "--spp", "2", "-o", out,
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["-v"], "v.png");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    for stage in [
        "sdf-view: load quad.obj: 2 triangles",
        "sdf-view: BVH: 2 triangles, ",
        "sdf-view: camera: --look-from ",
        "sdf-view: lights: constant sky",
        "sdf-view: render: 16×8, 2 spp, max depth 8, seed 0, ",
        "sdf-view: write v.png: ",
        "-> v.png",
    ] {
        assert!(err.contains(stage), "no `{stage}` in\n{err}");
    }
    let plain = run(&[], "plain.png");
    assert!(plain.status.success());
    assert!(!String::from_utf8_lossy(&plain.stderr).contains("sdf-view: BVH"));
    assert_eq!(
        std::fs::read(dir.path().join("v.png")).unwrap(),
        std::fs::read(dir.path().join("plain.png")).unwrap()
    );
    let both = run(&["-v", "-q"], "q.png");
    assert_eq!(both.status.code(), Some(2));
    assert!(!dir.path().join("q.png").exists());
}
