//! The fuzz targets: each takes arbitrary bytes, feeds them to the real entry points and
//! ignores their errors. None panics on its own; a panic, abort, hang or huge allocation
//! while one runs is a bug in the code it calls.

use glam::{Vec2, Vec3};
use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};

/// Models with more triangles than this are loaded but not built further (BVH, welded
/// mesh): the fuzzer's inputs are small, and the limits of big models are tested elsewhere.
pub const MAX_BUILD_TRIANGLES: usize = 10_000;

/// Presets whose point spacing is below this are parsed and validated but not built: 0.02 is
/// about 2 500 points. At 0.01 (about 10 000 points) the two builds took 15 s under the address
/// sanitizer, which libFuzzer reports as a hang. Smaller spacings are legitimate (up to the
/// 4 000 000-point limit) but merely big, and would stall the fuzzer.
pub const MIN_BUILD_SPACING: f32 = 0.02;

/// The sibling files every case folder holds, so that relative names in a model resolve:
/// `a.bin` (see [`sibling_bin`]), `a.png` (2 × 2 RGBA) and `a.mtl` (one material with
/// `map_Kd a.png`).
pub fn sibling_files() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("a.bin", sibling_bin()),
        ("a.png", sibling_png()),
        ("a.mtl", SIBLING_MTL.as_bytes().to_vec()),
    ]
}

/// `a.mtl`: one material, `m`, with a diffuse map.
pub const SIBLING_MTL: &str = "newmtl m\nKa 0 0 0\nKd 0.8 0.4 0.2\nmap_Kd a.png\n\
                               newmtl n\nKd 0.1 0.2 0.3\n";

/// Byte offsets of the views in [`sibling_bin`]: positions (3 × VEC3 f32), texture
/// coordinates (3 × VEC2 f32), indices (3 × u16, padded to 8 bytes).
pub const BIN_POSITIONS: (usize, usize) = (0, 36);
/// (offset, length) of the texture coordinates in [`sibling_bin`].
pub const BIN_UVS: (usize, usize) = (36, 24);
/// (offset, length) of the indices in [`sibling_bin`].
pub const BIN_INDICES: (usize, usize) = (60, 6);
/// Length of [`sibling_bin`].
pub const BIN_LEN: usize = 68;

/// `a.bin`: one triangle, as laid out in [`BIN_POSITIONS`], [`BIN_UVS`], [`BIN_INDICES`].
pub fn sibling_bin() -> Vec<u8> {
    let mut b = Vec::with_capacity(BIN_LEN);
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in [[0.0f32, 0.0], [1.0, 0.0], [0.0, 1.0]] {
        for c in t {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b.extend_from_slice(&[0, 0]);
    debug_assert_eq!(b.len(), BIN_LEN);
    b
}

/// `a.png`: a 2 × 2 RGBA image.
pub fn sibling_png() -> Vec<u8> {
    let img = image::RgbaImage::from_fn(2, 2, |x, y| {
        image::Rgba([(x * 255) as u8, (y * 255) as u8, 128, 255])
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .expect("a PNG encodes into memory");
    out.into_inner()
}

thread_local! {
    /// This thread's case folder, with the sibling files in it.
    static CASE_DIR: CaseDir = CaseDir::new();
}

struct CaseDir {
    dir: tempfile::TempDir,
}

impl CaseDir {
    fn new() -> CaseDir {
        let dir = tempfile::Builder::new()
            .prefix("sdf-fuzz-")
            .tempdir()
            .expect("cannot create the fuzz case folder");
        for (name, bytes) in sibling_files() {
            std::fs::write(dir.path().join(name), bytes).expect("cannot write a sibling file");
        }
        CaseDir { dir }
    }
}

/// Writes `data` as `name` in this thread's case folder (beside the [`sibling_files`]) and
/// returns its path.
pub fn write_case(name: &str, data: &[u8]) -> PathBuf {
    CASE_DIR.with(|c| {
        let path = c.dir.path().join(name);
        std::fs::write(&path, data).expect("cannot write the fuzz case");
        path
    })
}

/// Loads a model file with both loaders (the baker's and the viewer's), and builds what each
/// builds next when the model is small: the welded mesh and the BVH.
fn load_model(path: &Path) {
    if let Ok(model) = sdf_bake::load::load(path, sdf_io::Access::Confined)
        && model.triangles.len() <= MAX_BUILD_TRIANGLES
    {
        let _ = sdf_surface::TriMesh::new(&model.positions, &model.triangles);
    }
    let options = sdf_view::LoadOptions::default();
    if let Ok(model) = sdf_view::Model::load(path, &options)
        && model.triangles.len() <= MAX_BUILD_TRIANGLES
    {
        let _ = model.bounds();
        let _ = sdf_view::Scene::new(model);
    }
}

/// A glTF (JSON) or GLB file (by its first four bytes, as a stranger's file would be named).
pub fn gltf(data: &[u8]) {
    let name = if data.starts_with(b"glTF") {
        "case.glb"
    } else {
        "case.gltf"
    };
    load_model(&write_case(name, data));
}

/// An OBJ file (beside `a.mtl` and `a.png`).
pub fn obj(data: &[u8]) {
    load_model(&write_case("case.obj", data));
}

/// Points at which textures are evaluated: inside, on the edges, outside, non-finite.
const FLAT_POINTS: [[f32; 2]; 9] = [
    [0.5, 0.5],
    [0.0, 0.0],
    [1.0, 1.0],
    [0.25, 0.75],
    [0.999_999, 0.000_001],
    [-3.5, 2.25],
    [1e30, -1e30],
    [f32::NAN, 0.5],
    [f32::INFINITY, f32::NEG_INFINITY],
];

/// Preset TOML: parsed, validated, and when small enough built and evaluated.
pub fn preset(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(preset) = sdf_core::Preset::parse("fuzz", text, None) else {
        return;
    };
    let _ = preset.description();
    let _ = preset.to_toml();
    let Ok(spec) = preset.spec() else {
        return;
    };
    // NaN spacings are refused by validation, but are not built either way.
    if spec.spacing().is_nan() || spec.spacing() < MIN_BUILD_SPACING {
        return;
    }
    for tileable in [false, true] {
        let options = sdf_core::BuildOptions { seed: 1, tileable };
        if let Ok(texture) = preset.build_flat(&options) {
            for p in FLAT_POINTS {
                let _ = texture.evaluate(Vec2::from(p), sdf_core::Evaluator::Fast);
            }
            // The reference evaluator visits every contour: one point is enough.
            let _ = texture.evaluate(Vec2::splat(0.5), sdf_core::Evaluator::Naive);
        }
    }
}

/// Points in space at which surface textures are evaluated, besides the state's own
/// vertices.
const SPACE_POINTS: [[f32; 3]; 7] = [
    [0.0, 0.0, 0.0],
    [1.0, 1.0, 1.0],
    [-0.5, 0.25, 2.0],
    [1e30, -1e30, 1e30],
    [1e-40, 0.0, -1e-40],
    [f32::NAN, 0.0, 0.0],
    [f32::INFINITY, 0.0, f32::NEG_INFINITY],
];

/// A texture-state file's bytes: decoded, rebuilt and evaluated.
pub fn state(data: &[u8]) {
    let Ok(state) = sdf_surface::TextureState::from_bytes(data) else {
        return;
    };
    let _ = state.to_bytes();
    let Ok(texture) = sdf_surface::SurfaceTexture::from_state(&state) else {
        return;
    };
    let own = state.positions.iter().take(4).copied();
    for p in own.chain(SPACE_POINTS) {
        let p = Vec3::from(p);
        let _ = texture.evaluate_point(p);
        let _ = texture.distance_to_surface(p);
    }
}

/// Reads the plugin's last error on this thread, as a renderer would print it.
fn last_error() -> Option<String> {
    let e = sdf_plugin::sdf_last_error();
    if e.is_null() {
        return None;
    }
    // SAFETY: a non-NULL last error is a NUL-terminated string valid until the next call.
    Some(unsafe { CStr::from_ptr(e) }.to_string_lossy().into_owned())
}

/// The plugin's by-triangle calls on a loaded texture: the state's own first triangles as a
/// renderer's arrays (they fit), evaluated at barycentrics from `points` (whatever floats the
/// input made, out of range and non-finite ones too), at triangles past the end, in bulk;
/// the points themselves as a mesh (refused, or made and evaluated); the state file as a
/// model (not one: an error); NULL arguments.
///
/// # Safety
/// `texture` must come from `sdf_texture_load`.
unsafe fn plugin_mesh(
    texture: *const sdf_plugin::SdfTexture,
    data: &[u8],
    points: &[f32],
    state_path: &CStr,
) {
    use sdf_plugin::*;
    use std::ptr::{null, null_mut};
    let mut arrays: Vec<(Vec<f32>, Vec<u32>)> = Vec::new();
    if let Ok(state) = sdf_surface::TextureState::from_bytes(data) {
        let positions = state.positions.iter().flatten().copied().collect();
        let indices = state.triangles.iter().take(64).flatten().copied().collect();
        arrays.push((positions, indices));
    }
    let n = (points.len() / 3) as u32;
    arrays.push((
        points.to_vec(),
        data.iter().take(30).map(|&b| b as u32 % n.max(1)).collect(),
    ));
    // SAFETY: every array holds the counts passed; each mesh is freed once.
    unsafe {
        for (positions, mut indices) in arrays {
            indices.truncate(indices.len() / 3 * 3);
            let mesh = sdf_mesh_new(
                texture,
                positions.as_ptr(),
                positions.len() / 3,
                indices.as_ptr(),
                indices.len() / 3,
            );
            if mesh.is_null() {
                let _ = last_error();
                continue;
            }
            let triangles = sdf_mesh_triangle_count(mesh) as u32;
            let _ = (sdf_mesh_exact_count(mesh), sdf_mesh_primitive_count(mesh));
            let mut out = SdfSample::default();
            let mut ids = Vec::new();
            for (k, b) in points.chunks_exact(2).enumerate() {
                let t = (k as u32).wrapping_mul(7) % (triangles + 1); // one past the end too
                let _ = sdf_mesh_evaluate(mesh, t, b[0], b[1], &mut out);
                ids.push(t);
            }
            let mut many = vec![SdfSample::default(); ids.len()];
            let _ = sdf_mesh_evaluate_many(
                mesh,
                ids.len(),
                ids.as_ptr(),
                points.as_ptr(),
                many.as_mut_ptr(),
                null_mut(),
            );
            let _ = sdf_mesh_evaluate(mesh, 0, 0.2, 0.2, null_mut());
            let _ = sdf_mesh_evaluate_many(mesh, 1, null(), null(), null_mut(), null_mut());
            let _ = sdf_mesh_primitive(mesh, 0, null_mut());
            sdf_mesh_free(mesh);
        }
        let _ = sdf_mesh_new(texture, null(), 1, null(), 1);
        assert!(sdf_mesh_load(texture, state_path.as_ptr()).is_null());
        assert!(sdf_mesh_load(texture, null()).is_null());
        let _ = last_error();
        let _ = sdf_texture_relief_depth(texture);
    }
}

/// A texture-state file through the plugin's C ABI: load, evaluate (one point, many points,
/// with and without hit flags), NULL arguments where the header allows them, free.
pub fn plugin(data: &[u8]) {
    use sdf_plugin::{
        SdfSample, sdf_texture_evaluate, sdf_texture_evaluate_many, sdf_texture_free,
        sdf_texture_load,
    };
    use std::ptr::{null, null_mut};
    let path = write_case("case.sdfstate", data);
    let Ok(c_path) = CString::new(path.to_string_lossy().into_owned()) else {
        return;
    };
    // SAFETY: every pointer below is NULL or points at live memory of the size the header
    // asks for; the texture is freed once, at the end.
    unsafe {
        // NULL path: an error, not a crash.
        assert!(sdf_texture_load(null()).is_null());
        let _ = last_error();
        sdf_texture_free(null_mut());
        let texture = sdf_texture_load(c_path.as_ptr());
        if texture.is_null() {
            let _ = last_error();
            return;
        }
        let mut out = SdfSample::default();
        let mut points: Vec<f32> = SPACE_POINTS.iter().flatten().copied().collect();
        // Points from the input's tail, whatever floats its bytes make.
        points.extend(
            data.chunks_exact(4)
                .rev()
                .take(12)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        );
        points.truncate(points.len() / 3 * 3);
        for p in points.chunks_exact(3) {
            let _ = sdf_texture_evaluate(texture, p.as_ptr(), &mut out);
            let _ = sdf_texture_evaluate(texture, p.as_ptr(), null_mut());
        }
        let _ = sdf_texture_evaluate(texture, null(), &mut out);
        let _ = sdf_texture_evaluate(null(), points.as_ptr(), &mut out);
        let count = points.len() / 3;
        let mut many = vec![SdfSample::default(); count];
        let mut hits = vec![0u8; count];
        let _ = sdf_texture_evaluate_many(
            texture,
            count,
            points.as_ptr(),
            many.as_mut_ptr(),
            hits.as_mut_ptr(),
        );
        let _ = sdf_texture_evaluate_many(
            texture,
            count,
            points.as_ptr(),
            many.as_mut_ptr(),
            null_mut(),
        );
        // count 0 allows NULL buffers.
        let _ = sdf_texture_evaluate_many(texture, 0, null(), null_mut(), null_mut());
        let _ = sdf_texture_evaluate_many(
            null(),
            count,
            points.as_ptr(),
            many.as_mut_ptr(),
            null_mut(),
        );
        let _ = sdf_texture_evaluate_many(texture, count, null(), null_mut(), null_mut());
        let _ = last_error();
        plugin_mesh(texture, data, &points, &c_path);
        sdf_texture_free(texture);
    }
}
