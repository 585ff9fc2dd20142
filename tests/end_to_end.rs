//! Every baked output against the pattern itself, on models the bake was not tuned on.
//!
//! Two independent checks per model:
//! - what a standard glTF viewer shows: the output read with the `gltf` crate's own importer
//!   (not the tools' reader), nodes placed by a walk written here, the base-colour texture
//!   sampled through the material's `texCoord`, bilinear on sRGB-decoded texels. At
//!   area-uniform surface points that colour must match the texture state's evaluation
//!   (the plugin's answer) within 0.1 at ≥ 99.5 % of the points;
//! - the viewer: baked against reference albedo, rendered by sdf-view.
//!
//! Public models are read from `../shared/models/`; where it is absent the test says so.

use glam::{Mat4, Vec2, Vec3};
use std::path::{Path, PathBuf};
use std::process::Command;

fn shared(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/models")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("SKIPPED {name}: ../shared/models/{name} is absent");
        None
    }
}

/// Bakes `model` into `dir` with `args`; returns the output model and state.
fn bake(dir: &Path, model: &Path, args: &[&str]) -> (PathBuf, PathBuf) {
    let out = dir.join("baked.glb");
    let o = Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
        .arg(model)
        .args(["-o", out.to_str().unwrap(), "-q"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}: {}",
        model.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    (out, dir.join("baked.sdfstate"))
}

/// A small deterministic generator (the test must not share the code under test's).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A decoded RGBA8 image, sampled as a viewer does (repeat, bilinear on linear texels).
struct Texture {
    w: usize,
    h: usize,
    linear: Vec<Vec3>,
}

impl Texture {
    fn new(data: &gltf::image::Data) -> Texture {
        let channels = match data.format {
            gltf::image::Format::R8G8B8 => 3,
            gltf::image::Format::R8G8B8A8 => 4,
            f => panic!("unexpected baked image format {f:?}"),
        };
        let linear = data
            .pixels
            .chunks_exact(channels)
            .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0)
            .map(|c| {
                Vec3::new(
                    srgb_to_linear(c.x),
                    srgb_to_linear(c.y),
                    srgb_to_linear(c.z),
                )
            })
            .collect();
        Texture {
            w: data.width as usize,
            h: data.height as usize,
            linear,
        }
    }

    fn sample(&self, uv: Vec2) -> Vec3 {
        let x = uv.x * self.w as f32 - 0.5;
        let y = uv.y * self.h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |i: f32, j: f32| {
            let i = (i as i64).rem_euclid(self.w as i64) as usize;
            let j = (j as i64).rem_euclid(self.h as i64) as usize;
            self.linear[j * self.w + i]
        };
        let top = at(x0, y0).lerp(at(x0 + 1.0, y0), fx);
        let bottom = at(x0, y0 + 1.0).lerp(at(x0 + 1.0, y0 + 1.0), fx);
        top.lerp(bottom, fy)
    }
}

/// A world-space triangle with the texture coordinates its material's base colour reads.
struct Tri {
    p: [Vec3; 3],
    uv: [Vec2; 3],
    image: usize,
}

/// The output's textured triangles, read as a viewer would.
fn viewer_triangles(doc: &gltf::Document, buffers: &[gltf::buffer::Data]) -> Vec<Tri> {
    let mut out = Vec::new();
    let scene = doc
        .default_scene()
        .unwrap_or_else(|| doc.scenes().next().unwrap());
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        stack.extend(node.children().map(|c| (c, world)));
        let Some(mesh) = node.mesh() else { continue };
        for prim in mesh.primitives() {
            let info = prim
                .material()
                .pbr_metallic_roughness()
                .base_color_texture()
                .expect("a baked primitive has a base colour texture");
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            let p: Vec<Vec3> = reader.read_positions().unwrap().map(Vec3::from).collect();
            let uv: Vec<Vec2> = reader
                .read_tex_coords(info.tex_coord())
                .expect("the material's texCoord exists")
                .into_f32()
                .map(Vec2::from)
                .collect();
            let idx: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            for t in idx.chunks_exact(3) {
                out.push(Tri {
                    p: [0, 1, 2].map(|k| world.transform_point3(p[t[k] as usize])),
                    uv: [0, 1, 2].map(|k| uv[t[k] as usize]),
                    image: info.texture().source().index(),
                });
            }
        }
    }
    out
}

/// Fraction of `n` area-uniform surface points where the viewer's colour is within 0.1 of
/// the state's (every channel), and where the state has a pattern at all.
fn agreement(glb: &Path, state: &Path, n: usize) -> (f64, f64) {
    let (doc, buffers, images) = gltf::import(glb).unwrap();
    let textures: Vec<Texture> = images.iter().map(Texture::new).collect();
    let tris = viewer_triangles(&doc, &buffers);
    let area: Vec<f32> = tris
        .iter()
        .map(|t| 0.5 * (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]).length())
        .collect();
    let total: f32 = area.iter().sum();
    let mut cdf = Vec::with_capacity(area.len());
    let mut acc = 0.0;
    for a in &area {
        acc += a / total;
        cdf.push(acc);
    }
    let texture = sdf_surface::SurfaceTexture::load_state(state).unwrap();
    let mut rng = Lcg(7);
    let (mut agree, mut hit) = (0usize, 0usize);
    for _ in 0..n {
        let r = rng.next();
        let t = &tris[cdf.partition_point(|&c| c < r).min(tris.len() - 1)];
        let (r1, r2) = (rng.next().sqrt(), rng.next());
        let b = [1.0 - r1, r1 * (1.0 - r2), r1 * r2];
        let p = t.p[0] * b[0] + t.p[1] * b[1] + t.p[2] * b[2];
        let uv = t.uv[0] * b[0] + t.uv[1] * b[1] + t.uv[2] * b[2];
        let shown = textures[t.image].sample(uv);
        if let Some(s) = texture.evaluate_point(p) {
            hit += 1;
            if (shown - Vec3::from_array(s.colour)).abs().max_element() <= 0.1 {
                agree += 1;
            }
        }
    }
    (agree as f64 / n as f64, hit as f64 / n as f64)
}

/// Baked against reference albedo in sdf-view, in dB.
fn viewer_psnr(glb: &Path, state: &Path) -> f64 {
    use sdf_view::compare::{DisplayImage, compare};
    use sdf_view::{
        BakedAlbedo, Camera, LoadOptions, Model, ReferenceAlbedo, Scene, render_albedo,
    };
    let scene = Scene::new(Model::load(glb, &LoadOptions::default()).unwrap());
    let camera = Camera::framed(&scene.bounds, 30.0, 25.0, 35.0, 200, 200).unwrap();
    let baked = render_albedo(&scene, &camera, &BakedAlbedo, None);
    let reference = ReferenceAlbedo::load(state).unwrap();
    let exact = render_albedo(&scene, &camera, &reference, None);
    let (baked, exact) = (
        DisplayImage::from_linear(&baked),
        DisplayImage::from_linear(&exact),
    );
    // SDF_E2E_DUMP=DIR keeps both renders, to look at where they differ.
    if let Some(dir) = std::env::var_os("SDF_E2E_DUMP") {
        let name = glb
            .parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        for (image, kind) in [(&baked, "baked"), (&exact, "reference")] {
            let bytes: Vec<u8> = image
                .pixels
                .iter()
                .flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
                .collect();
            image::RgbImage::from_raw(image.width, image.height, bytes)
                .unwrap()
                .save(Path::new(&dir).join(format!("{name}-{kind}.png")))
                .unwrap();
        }
    }
    compare(&baked, &exact).unwrap().psnr
}

/// Baked against reference *shaded* in sdf-view, in dB: the normal, roughness and metallic
/// maps through the tangents against the analytic field at every hit, under a grazing sun
/// (elevation 12°, where relief shows most) and no sky, one bounce, so the image is the
/// direct light alone and both renders trace the same rays (no noise to compare).
fn shaded_psnr(glb: &Path, state: &Path) -> f64 {
    use sdf_view::compare::{DisplayImage, compare};
    use sdf_view::{
        BakedAlbedo, Camera, Lights, LoadOptions, Model, ReferenceAlbedo, RenderSettings, Scene,
        Sky, Sun, render,
    };
    let scene = Scene::new(Model::load(glb, &LoadOptions::default()).unwrap());
    let camera = Camera::framed(&scene.bounds, 30.0, 25.0, 35.0, 200, 200).unwrap();
    let lights = Lights {
        sky: Sky::Constant(glam::Vec3::ZERO),
        sun: Some(Sun::from_angles(70.0, 12.0, 3.0)),
    };
    let settings = RenderSettings {
        spp: 2,
        max_depth: 1,
        ..RenderSettings::default()
    };
    let reference = ReferenceAlbedo::load(state).unwrap();
    let [baked, exact] = [&BakedAlbedo as &dyn sdf_view::Albedo, &reference]
        .map(|a| DisplayImage::from_linear(&render(&scene, &camera, &lights, a, &settings, None)));
    compare(&baked, &exact).unwrap().psnr
}

/// Bakes and checks one model; prints its figures for docs/PERF.md. Returns the output.
fn check(name: &str, model: &Path, args: &[&str], min_psnr: f64) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let (glb, state) = bake(dir.path(), model, args);
    let (agree, hit) = agreement(&glb, &state, 20_000);
    let psnr = viewer_psnr(&glb, &state);
    let shaded = shaded_psnr(&glb, &state);
    eprintln!(
        "{name}: viewer colour agrees at {:.2} %, pattern at {:.2} %, baked vs reference \
         {psnr:.1} dB albedo, {shaded:.1} dB shaded (grazing sun)",
        100.0 * agree,
        100.0 * hit
    );
    // Normal maps hold 8 bits per component and a texel's average slope: 40 dB is the
    // issue's bar for them at 2048² (#15).
    assert!(
        shaded >= 40.0,
        "{name}: baked vs reference shaded under a grazing sun {shaded:.1} dB < 40 dB"
    );
    assert!(
        agree >= 0.995,
        "{name}: the viewer's colour agrees at only {:.2} % of points",
        100.0 * agree
    );
    assert!(
        psnr >= min_psnr,
        "{name}: baked vs reference albedo {psnr:.1} dB < {min_psnr} dB"
    );
    (dir, glb)
}

const ARGS: &[&str] = &["--preset", "giraffe", "--points", "3000", "--size", "2048"];

#[test]
fn builtin_pebble() {
    check("builtin:pebble", Path::new("builtin:pebble"), ARGS, 45.0);
}

#[test]
fn duck_glb_keeps_its_uv_sets() {
    if let Some(m) = shared("Duck.glb") {
        check("Duck.glb", &m, ARGS, 45.0);
    }
}

#[test]
fn public_models_obj_and_draco() {
    let names = [
        "spot.obj",
        "giraffe_uv.obj",
        "fandisk.obj",
        "Box.glb",
        "BoxTextured.glb",
    ];
    for name in names {
        if let Some(m) = shared(name) {
            check(name, &m, ARGS, 45.0);
        }
    }
}

/// A glTF of a sphere with three UV sets and a normal map on set 0 (so the atlas must take a
/// new set, `TEXCOORD_3`), placed twice: plainly and mirrored.
fn three_uv_sets_mirrored_and_instanced(dir: &Path) -> PathBuf {
    use serde_json::json;
    let mesh = sdf_surface::test_shapes::icosphere(1.0, 4);
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push = |bytes: Vec<u8>, component: u32, type_: &str, count: usize| {
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
        bin.extend_from_slice(&bytes);
        accessors.push(
            json!({"bufferView": views.len() - 1, "componentType": component,
            "type": type_, "count": count}),
        );
        accessors.len() - 1
    };
    let f32s = |v: &mut dyn Iterator<Item = f32>| v.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
    let n = mesh.positions.len();
    let pos = push(
        f32s(&mut mesh.positions.iter().flat_map(|p| p.to_array())),
        5126,
        "VEC3",
        n,
    );
    let uv = |k: f32| {
        f32s(
            &mut mesh
                .positions
                .iter()
                .flat_map(move |p| [0.5 + 0.4 * p.x * k, 0.5 + 0.4 * p.y]),
        )
    };
    let uv0 = push(uv(1.0), 5126, "VEC2", n);
    let uv1 = push(uv(-1.0), 5126, "VEC2", n);
    let uv2 = push(uv(0.5), 5126, "VEC2", n);
    let idx: Vec<u8> = mesh
        .triangles
        .iter()
        .flatten()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let indices = push(idx, 5125, "SCALAR", 3 * mesh.triangles.len());
    let (lo, hi) = mesh
        .positions
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), &p| {
            (a.min(p), b.max(p))
        });
    accessors[pos]["min"] = json!(lo.to_array());
    accessors[pos]["max"] = json!(hi.to_array());
    image::RgbImage::from_pixel(2, 2, image::Rgb([128, 128, 255]))
        .save(dir.join("flat_normal.png"))
        .unwrap();
    std::fs::write(dir.join("sphere.bin"), &bin).unwrap();
    let root = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0}, {"mesh": 0, "translation": [3.0, 0.0, 0.0], "scale": [-1.0, 1.0, 1.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "TEXCOORD_0": uv0,
            "TEXCOORD_1": uv1, "TEXCOORD_2": uv2}, "indices": indices, "material": 0}]}],
        "materials": [{"normalTexture": {"index": 0, "texCoord": 0}}],
        "textures": [{"source": 0}],
        "images": [{"uri": "flat_normal.png"}],
        "buffers": [{"uri": "sphere.bin", "byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": accessors,
    });
    let path = dir.join("sphere.gltf");
    std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
    path
}

#[test]
fn three_uv_sets_mirrored_and_instanced_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let model = three_uv_sets_mirrored_and_instanced(dir.path());
    let args = [
        "--preset", "giraffe", "--points", "3000", "--size", "2048", "--uv", "generate",
    ];
    let (_out, glb) = check("three UV sets, mirrored instance", &model, &args, 45.0);
    let (doc, _, _) = gltf::import(&glb).unwrap();
    let material = doc.materials().next().unwrap();
    let base = material
        .pbr_metallic_roughness()
        .base_color_texture()
        .unwrap();
    assert_eq!(
        base.tex_coord(),
        3,
        "the model's other maps keep TEXCOORD_0; the atlas takes a new set"
    );
    // The baked normal map (default --maps) replaces the model's, on the atlas's set, with
    // tangents for it.
    assert_eq!(material.normal_texture().unwrap().tex_coord(), 3);
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            assert!(prim.get(&gltf::Semantic::Tangents).is_some());
        }
    }
    assert_eq!(doc.nodes().count(), 2);
}

/// The bake and the viewer see the same triangles (one reader): the same corners in the
/// same winding, whatever the file does (instances, a mirror, several UV sets, OBJ objects).
#[test]
fn bake_and_viewer_read_the_same_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let mut models = vec![three_uv_sets_mirrored_and_instanced(dir.path())];
    models.extend(
        ["Duck.glb", "suzanne.obj", "beast.obj"]
            .iter()
            .filter_map(|m| shared(m)),
    );
    for path in models {
        let bake = sdf_bake::load::load(&path, sdf_io::Access::Confined).unwrap();
        let view = sdf_view::Model::load(&path, &sdf_view::LoadOptions::default()).unwrap();
        // A triangle as its corners' bits, rotated to start at the smallest (winding kept).
        let key = |p: [Vec3; 3]| {
            let b = p.map(|v| v.to_array().map(f32::to_bits));
            let k = (0..3).min_by_key(|&k| b[k]).unwrap();
            [b[k], b[(k + 1) % 3], b[(k + 2) % 3]]
        };
        let mut a: Vec<_> = bake
            .triangles
            .iter()
            .map(|t| key(t.map(|i| bake.positions[i as usize])))
            .collect();
        let mut b: Vec<_> = view.triangles.iter().map(|t| key(t.p)).collect();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a.len(), b.len(), "{}", path.display());
        assert!(
            a == b,
            "{}: the two tools read different triangles",
            path.display()
        );
    }
}

/// Writes `soup` as an OBJ file (positions and faces only, so the bake makes an atlas).
fn write_obj(path: &Path, soup: &sdf_corpus::Soup) {
    use std::fmt::Write;
    let mut s = String::new();
    for p in &soup.positions {
        writeln!(s, "v {} {} {}", p.x, p.y, p.z).unwrap();
    }
    for t in &soup.triangles {
        writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
    }
    std::fs::write(path, s).unwrap();
}

/// Every defect of the messy-mesh corpus on a sphere, and all of them at once: the bake's
/// output still shows the pattern a viewer should see.
#[test]
fn messy_corpus_bakes_agree_with_the_pattern() {
    use sdf_corpus::{Defect, defects, messy, soup};
    let dir = tempfile::tempdir().unwrap();
    let clean = soup::icosphere(1.0, 4);
    // The spacing of 3000 points on the sphere, which sizes the defects.
    let spacing = (2.0 * clean.area() as f32 / (3f32.sqrt() * 3000.0)).sqrt();
    let mut cases: Vec<(String, sdf_corpus::Soup)> = Defect::ALL
        .iter()
        .map(|&d| (d.name().to_string(), messy(&clean, d, 11, spacing)))
        .collect();
    cases.push((
        "everything".into(),
        defects::everything(&clean, 11, spacing),
    ));
    for (name, soup) in cases {
        let path = dir.path().join(format!("{}.obj", name.replace(' ', "-")));
        write_obj(&path, &soup);
        // Every defect at once makes many small charts (tiny parts, fins, sheets): texels
        // are scarcer on the surface, so this one gets a texture of twice the side.
        let args: Vec<&str> = match name.as_str() {
            "everything" => [&ARGS[..4], &["--size", "4096"]].concat(),
            _ => ARGS.to_vec(),
        };
        check(&name, &path, &args, 45.0);
    }
}

/// The messiest public models: ogre's 44 interpenetrating parts, beast's 20 open ones
/// (about 20 s each on 2 cores).
#[test]
fn ogre_and_beast() {
    for name in ["ogre.obj", "beast.obj"] {
        if let Some(m) = shared(name) {
            check(name, &m, ARGS, 45.0);
        }
    }
}

/// The other large public models (`-- --ignored` runs them): the bunny scan, the rocker arm.
#[test]
#[ignore]
fn large_public_models() {
    for name in ["bunny.obj", "rocker-arm.obj"] {
        if let Some(m) = shared(name) {
            check(name, &m, ARGS, 45.0);
        }
    }
}
