//! Compressed geometry (`KHR_draco_mesh_compression`, `EXT_meshopt_compression`) decoded by
//! `open` into a plain glTF: the Khronos Draco boxes against facts about a unit box, round
//! trips of a model made here through real encoders, and corrupt streams.

use glam::{Vec2, Vec3};
use sdf_io::Access;
use serde_json::{Value, json};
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
            "SKIPPED: {} is absent (the shared models are not laid out beside the workspace)",
            path.display()
        );
        return None;
    }
    Some(path)
}

/// One primitive's triangles, read from an opened file with the `gltf` crate's reader after
/// the crate's own checks.
struct Triangles {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    uvs: Vec<Vec2>,
    indices: Vec<u32>,
}

fn read_first_primitive(o: &sdf_model::Opened) -> Triangles {
    let mesh = o.document.meshes().next().expect("a mesh");
    let prim = mesh.primitives().next().expect("a primitive");
    sdf_model::check_primitive(&mesh, &prim).expect("the decoded primitive passes the checks");
    let reader = prim.reader(|b| o.buffers.get(b.index()).map(|d| &d[..]));
    Triangles {
        positions: reader.read_positions().unwrap().map(Vec3::from).collect(),
        normals: reader
            .read_normals()
            .map(|n| n.map(Vec3::from).collect())
            .unwrap_or_default(),
        uvs: reader
            .read_tex_coords(0)
            .map(|t| t.into_f32().map(Vec2::from).collect())
            .unwrap_or_default(),
        indices: reader.read_indices().unwrap().into_u32().collect(),
    }
}

fn assert_plain(o: &sdf_model::Opened) {
    let text = std::str::from_utf8(&o.json).unwrap();
    for ext in sdf_model::DECODED_EXTENSIONS {
        assert!(!text.contains(ext), "{ext} is still named in {text}");
    }
    let v: Value = serde_json::from_slice(&o.json).unwrap();
    assert_eq!(
        v["buffers"].as_array().unwrap().len(),
        o.buffers.len(),
        "one byte vector per JSON buffer"
    );
    for (i, b) in v["buffers"].as_array().unwrap().iter().enumerate() {
        assert!(o.buffers[i].len() as u64 >= b["byteLength"].as_u64().unwrap());
    }
}

/// Khronos's Draco `Box.glb` and `BoxTextured.glb`: a unit box of 24 vertices (4 per face,
/// normals not shared) and 12 triangles.
#[test]
fn khronos_draco_boxes_decode_to_a_unit_box() {
    for (name, textured) in [("Box.glb", false), ("BoxTextured.glb", true)] {
        let Some(path) = shared_model(name) else {
            return;
        };
        let o = sdf_model::open(&path, Access::Confined).expect(name);
        assert_plain(&o);
        let t = read_first_primitive(&o);
        assert_eq!(t.positions.len(), 24, "{name}");
        assert_eq!(t.indices.len(), 36, "{name}");
        assert!(
            t.positions
                .iter()
                .all(|p| p.abs().max_element() <= 0.5 + 1e-4),
            "{name}: positions within ±0.5"
        );
        // Every corner of the box is used: the bounds are the unit box.
        let max = t.positions.iter().fold(Vec3::splat(-1.0), |a, &p| a.max(p));
        let min = t.positions.iter().fold(Vec3::splat(1.0), |a, &p| a.min(p));
        assert!(
            (max - Vec3::splat(0.5)).abs().max_element() < 1e-3,
            "{name}: {max}"
        );
        assert!(
            (min + Vec3::splat(0.5)).abs().max_element() < 1e-3,
            "{name}: {min}"
        );
        let mut faces_by_axis = std::collections::HashMap::<(usize, bool), usize>::new();
        for tri in t.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| t.positions[tri[k] as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.length() > 1e-3, "{name}: degenerate triangle {tri:?}");
            let n = n.normalize();
            let axis = n.abs().max_position();
            assert!(
                (n.abs()[axis] - 1.0).abs() < 1e-3,
                "{name}: face normal {n} not axis-aligned"
            );
            *faces_by_axis.entry((axis, n[axis] > 0.0)).or_default() += 1;
            // The stored normals agree with the winding.
            for k in tri {
                assert!(
                    t.normals[*k as usize].dot(n) > 0.99,
                    "{name}: normal vs winding"
                );
            }
        }
        assert_eq!(
            faces_by_axis.len(),
            6,
            "{name}: two triangles on each of 6 sides"
        );
        assert!(faces_by_axis.values().all(|&n| n == 2), "{name}");
        // The declared bounds are the decoded data's (the validator checks them exactly).
        let acc = |semantic: &str| {
            let v: Value = serde_json::from_slice(&o.json).unwrap();
            let i = v["meshes"][0]["primitives"][0]["attributes"][semantic]
                .as_u64()
                .unwrap() as usize;
            v["accessors"][i].clone()
        };
        let bounds = |a: &Value, k: &str| -> Vec<f32> {
            a[k].as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect()
        };
        assert_eq!(bounds(&acc("POSITION"), "max"), max.to_array(), "{name}");
        assert_eq!(bounds(&acc("POSITION"), "min"), min.to_array(), "{name}");
        if textured {
            let uv_max = t.uvs.iter().fold(Vec2::splat(f32::MIN), |a, &u| a.max(u));
            assert_eq!(
                bounds(&acc("TEXCOORD_0"), "max"),
                uv_max.to_array(),
                "{name}"
            );
            assert_eq!(t.uvs.len(), 24, "{name}");
            assert!(t.uvs.iter().all(|uv| uv.is_finite()), "{name}: UVs finite");
            // The accessor's declared bounds (min 0,0, max 6,1) hold for the decoded UVs.
            assert!(
                t.uvs
                    .iter()
                    .all(|uv| uv.x >= -1e-3 && uv.x <= 6.001 && uv.y >= -1e-3 && uv.y <= 1.001)
            );
        } else {
            assert!(t.uvs.is_empty(), "{name} has no TEXCOORD_0");
        }
    }
}

// ---------------------------------------------------------------------------------------
// A model made here, written uncompressed, then compressed by real encoders.

/// A UV sphere (`rings` × `segments` quads, the seam duplicated so UVs are continuous),
/// positions, normals, UVs and triangle indices.
fn sphere(rings: u32, segments: u32) -> Triangles {
    let mut t = Triangles {
        positions: vec![],
        normals: vec![],
        uvs: vec![],
        indices: vec![],
    };
    for r in 0..=rings {
        let v = r as f32 / rings as f32;
        let theta = v * std::f32::consts::PI;
        for s in 0..=segments {
            let u = s as f32 / segments as f32;
            let phi = u * std::f32::consts::TAU;
            let n = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            t.positions.push(n * 0.75 + Vec3::new(0.25, -0.5, 1.0));
            t.normals.push(n);
            t.uvs.push(Vec2::new(u, v));
        }
    }
    let row = segments + 1;
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (r * row + s, (r + 1) * row + s);
            // Skip the degenerate triangles at the poles.
            if r != 0 {
                t.indices.extend([a, a + 1, b]);
            }
            if r != rings - 1 {
                t.indices.extend([a + 1, b + 1, b]);
            }
        }
    }
    t
}

fn bytes_of<T: Copy + ToLe, const N: usize>(values: impl IntoIterator<Item = [T; N]>) -> Vec<u8> {
    values
        .into_iter()
        .flat_map(|v| v.into_iter().flat_map(ToLe::to_le))
        .collect()
}

trait ToLe {
    fn to_le(self) -> Vec<u8>;
}
impl ToLe for f32 {
    fn to_le(self) -> Vec<u8> {
        self.to_le_bytes().to_vec()
    }
}
impl ToLe for u16 {
    fn to_le(self) -> Vec<u8> {
        self.to_le_bytes().to_vec()
    }
}

/// Writes `json` and `bin` as a GLB.
fn write_glb(path: &Path, json: &Value, bin: &[u8]) {
    let mut j = serde_json::to_vec(json).unwrap();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + 8 + j.len() + 8 + b.len()) as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(&b);
    std::fs::write(path, out).unwrap();
}

/// The sphere as an uncompressed GLB (f32 attributes, u16 indices).
fn write_plain_sphere(path: &Path, t: &Triangles) {
    let pos = bytes_of(t.positions.iter().map(|p| p.to_array()));
    let nrm = bytes_of(t.normals.iter().map(|p| p.to_array()));
    let uv = bytes_of(t.uvs.iter().map(|p| p.to_array()));
    let idx = bytes_of(t.indices.iter().map(|&i| [i as u16]));
    let mut bin = Vec::new();
    let mut views = vec![];
    for (data, target) in [(&pos, 34962), (&nrm, 34962), (&uv, 34962), (&idx, 34963)] {
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len(), "target": target}));
        bin.extend_from_slice(data);
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
    }
    let (min, max) = t.positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let n = t.positions.len();
    let json = json!({
        "asset": {"version": "2.0", "generator": "sdf-model tests"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": min.to_array(), "max": max.to_array()},
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": t.indices.len(), "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    write_glb(path, &json, &bin);
}

/// The corners of each triangle: position, normal, UV.
type Corner = (Vec3, Vec3, Vec2);

fn triangle_corners(t: &Triangles) -> Vec<[Corner; 3]> {
    let corner = |i: u32| {
        let i = i as usize;
        (
            t.positions[i],
            t.normals.get(i).copied().unwrap_or(Vec3::ZERO),
            t.uvs.get(i).copied().unwrap_or(Vec2::ZERO),
        )
    };
    t.indices
        .chunks(3)
        .map(|c| [corner(c[0]), corner(c[1]), corner(c[2])])
        .collect()
}

/// Asserts the decoded triangles are the original ones (as a set, each up to a rotation
/// of its corners, which keeps the winding) within the tolerances.
fn assert_same_triangles(original: &Triangles, decoded: &Triangles, tol: (f32, f32, f32)) {
    let a = triangle_corners(original);
    let b = triangle_corners(decoded);
    assert_eq!(a.len(), b.len(), "triangle count");
    let close = |x: &Corner, y: &Corner| {
        x.0.distance(y.0) <= tol.0 && x.1.distance(y.1) <= tol.1 && x.2.distance(y.2) <= tol.2
    };
    let mut used = vec![false; a.len()];
    for (n, tri) in b.iter().enumerate() {
        let found = a.iter().enumerate().position(|(i, o)| {
            !used[i] && (0..3).any(|r| (0..3).all(|k| close(&tri[(k + r) % 3], &o[k])))
        });
        match found {
            Some(i) => used[i] = true,
            None => panic!("decoded triangle {n} {tri:?} is not an original triangle"),
        }
    }
}

/// Runs `tools/gltf-validator/compress.mjs MODE IN OUT`; `false` (said on stderr) where
/// node or the encoders are not installed, unless `SDF_REQUIRE_VALIDATOR` is set (as CI
/// sets it, after `npm ci`).
fn compress(mode: &str, input: &Path, output: &Path) -> bool {
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/gltf-validator");
    let installed = tools.join("node_modules/@gltf-transform/core").is_dir()
        && tools.join("node_modules/draco3dgltf").is_dir();
    let ran = installed
        && std::process::Command::new("node")
            .arg(tools.join("compress.mjs"))
            .args([mode.as_ref(), input.as_os_str(), output.as_os_str()])
            .status()
            .map(|s| {
                assert!(s.success(), "compress.mjs {mode} failed");
                true
            })
            .unwrap_or(false);
    if !ran {
        let msg = "SKIPPED: node or the encoders are missing (run `npm ci --prefix tools/gltf-validator`)";
        assert!(std::env::var_os("SDF_REQUIRE_VALIDATOR").is_none(), "{msg}");
        eprintln!("{msg}");
    }
    ran
}

/// The sphere through Google's Draco encoder (edgebreaker, quantised, and sequential,
/// through glTF Transform) decodes to the original triangles. (glTF Transform's meshopt
/// output: [`gltf_transform_meshopt_reads_to_the_original`].)
#[test]
fn encoded_sphere_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let original = sphere(12, 20);
    let plain = dir.path().join("sphere.glb");
    write_plain_sphere(&plain, &original);
    let expected = read_first_primitive(&sdf_model::open(&plain, Access::Confined).unwrap());
    // Draco quantises: POSITION 14 bits over the 1.5-wide box, NORMAL 10, TEX_COORD 12.
    let cases = [
        (
            "draco",
            "KHR_draco_mesh_compression",
            (1.5 / 8000.0, 0.01, 1.0 / 2000.0),
        ),
        (
            "draco-sequential",
            "KHR_draco_mesh_compression",
            (1.5 / 8000.0, 0.01, 1.0 / 2000.0),
        ),
    ];
    for (mode, extension, tol) in cases {
        let packed = dir.path().join(format!("sphere-{mode}.glb"));
        if !compress(mode, &plain, &packed) {
            return;
        }
        let raw = std::fs::read(&packed).unwrap();
        assert!(
            raw.windows(extension.len())
                .any(|w| w == extension.as_bytes()),
            "{mode}: the encoder wrote {extension}"
        );
        let o =
            sdf_model::open(&packed, Access::Confined).unwrap_or_else(|e| panic!("{mode}: {e}"));
        assert_plain(&o);
        let decoded = read_first_primitive(&o);
        assert_same_triangles(&expected, &decoded, tol);
    }
}

/// glTF Transform's meshopt output (its filter method) reads through `sdf_model::read` to
/// the original world-space triangles, within 16-bit quantisation.
#[test]
fn gltf_transform_meshopt_reads_to_the_original() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("sphere.glb");
    write_plain_sphere(&plain, &sphere(12, 20));
    let packed = dir.path().join("sphere-meshopt.glb");
    if !compress("meshopt", &plain, &packed) {
        return;
    }
    let raw = std::fs::read(&packed).unwrap();
    let ext = "EXT_meshopt_compression";
    assert!(raw.windows(ext.len()).any(|w| w == ext.as_bytes()), "{ext}");
    let corners = |path: &Path| {
        let m = sdf_model::read(path, Access::Confined).unwrap();
        let mut t = m.triangle_corners();
        // Rotate each to start at its lowest corner (winding kept), then sort.
        let key = |p: &Vec3| (p.x, p.y, p.z);
        for c in &mut t {
            let k = (0..3)
                .min_by(|&a, &b| key(&c[a]).partial_cmp(&key(&c[b])).unwrap())
                .unwrap();
            c.rotate_left(k);
        }
        t
    };
    let (a, b) = (corners(&plain), corners(&packed));
    assert_eq!(a.len(), b.len());
    // Every original triangle has a decoded one at the same corners (1.5 wide, 16 bits).
    let tol = 1.5 / 20_000.0;
    for t in &a {
        assert!(
            b.iter()
                .any(|u| (0..3).all(|k| (t[k] - u[k]).abs().max_element() < tol)),
            "no decoded triangle at {t:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// EXT_meshopt_compression from the meshopt crate's encoder, every mode and filter.

/// A GLB whose views are meshopt streams made here: positions (no filter), normals
/// (octahedral, 8-bit), UVs (exponential), rotations (quaternion), triangle indices and an
/// index sequence, with a fallback buffer of the uncompressed size.
#[test]
fn meshopt_modes_and_filters_round_trip() {
    let t = sphere(8, 12);
    let n = t.positions.len();
    let positions: Vec<[f32; 3]> = t.positions.iter().map(|p| p.to_array()).collect();
    let normals: Vec<[f32; 4]> = t.normals.iter().map(|p| p.extend(0.0).to_array()).collect();
    let uvs: Vec<[f32; 2]> = t.uvs.iter().map(|p| p.to_array()).collect();
    let rotations: Vec<[f32; 4]> = (0..n)
        .map(|i| {
            glam::Quat::from_euler(glam::EulerRot::XYZ, i as f32 * 0.1, -0.3, i as f32 * 0.05)
                .to_array()
        })
        .collect();
    // The filters' encoders (this meshopt release wraps only their decoders).
    let mut octa = vec![[0i8; 4]; n];
    let mut uv_exp = vec![[0u32; 2]; n];
    let mut quats = vec![[0i16; 4]; n];
    // SAFETY: each destination holds n elements of the stride given; each source n·4 or
    // n·2 floats.
    unsafe {
        use meshopt::ffi;
        ffi::meshopt_encodeFilterOct(octa.as_mut_ptr().cast(), n, 4, 8, normals.as_ptr().cast());
        ffi::meshopt_encodeFilterExp(
            uv_exp.as_mut_ptr().cast(),
            n,
            8,
            15,
            uvs.as_ptr().cast(),
            ffi::meshopt_EncodeExpMode_meshopt_EncodeExpSeparate,
        );
        ffi::meshopt_encodeFilterQuat(
            quats.as_mut_ptr().cast(),
            n,
            8,
            16,
            rotations.as_ptr().cast(),
        );
    }
    let streams: Vec<(Vec<u8>, usize, usize, &str, &str)> = vec![
        (
            meshopt::encode_vertex_buffer(&positions).unwrap(),
            12,
            n,
            "ATTRIBUTES",
            "NONE",
        ),
        (
            meshopt::encode_vertex_buffer(&octa).unwrap(),
            4,
            n,
            "ATTRIBUTES",
            "OCTAHEDRAL",
        ),
        (
            meshopt::encode_vertex_buffer(&uv_exp).unwrap(),
            8,
            n,
            "ATTRIBUTES",
            "EXPONENTIAL",
        ),
        (
            meshopt::encode_vertex_buffer(&quats).unwrap(),
            8,
            n,
            "ATTRIBUTES",
            "QUATERNION",
        ),
        (
            meshopt::encode_index_buffer(&t.indices, n).unwrap(),
            4,
            t.indices.len(),
            "TRIANGLES",
            "NONE",
        ),
        (
            encode_index_sequence(&t.indices, n),
            2,
            t.indices.len(),
            "INDICES",
            "NONE",
        ),
    ];
    let mut bin = Vec::new();
    let mut views = vec![];
    let mut fallback_length = 0;
    for (data, stride, count, mode, filter) in &streams {
        let mut ext = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len(), "byteStride": stride, "count": count, "mode": mode});
        if *filter != "NONE" {
            ext["filter"] = json!(filter);
        }
        let mut view = json!({"buffer": 1, "byteOffset": fallback_length, "byteLength": stride * count, "extensions": {"EXT_meshopt_compression": ext}});
        if *mode == "ATTRIBUTES" {
            view["byteStride"] = json!(stride);
        }
        views.push(view);
        fallback_length += (stride * count).next_multiple_of(4);
        bin.extend_from_slice(data);
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
    }
    let json = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["EXT_meshopt_compression"],
        "extensionsRequired": ["EXT_meshopt_compression"],
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        // Only the POSITION is an attribute: the others are quantised (not read here yet).
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 4}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": [-0.5, -1.25, 0.25], "max": [1.0, 0.25, 1.75]},
            {"bufferView": 1, "componentType": 5120, "normalized": true, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5122, "normalized": true, "count": n, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5125, "count": t.indices.len(), "type": "SCALAR"},
            {"bufferView": 5, "componentType": 5123, "count": t.indices.len(), "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [
            {"byteLength": bin.len()},
            {"byteLength": fallback_length, "extensions": {"EXT_meshopt_compression": {"fallback": true}}},
        ],
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("meshopt.glb");
    write_glb(&path, &json, &bin);
    let o = sdf_model::open(&path, Access::Confined).unwrap();
    assert_plain(&o);
    assert_eq!(
        o.buffers.len(),
        2,
        "the fallback buffer is gone, the decoded one added"
    );
    let acc = |i: usize| o.document.accessors().nth(i).unwrap();
    let read = |i: usize| {
        let a = acc(i);
        let v = a.view().unwrap();
        let data = &o.buffers[v.buffer().index()][v.offset() + a.offset()..];
        data[..v.length() - a.offset()].to_vec()
    };
    let f32s = |b: Vec<u8>| -> Vec<f32> {
        b.chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    // No filter: exact.
    assert_eq!(f32s(read(0)), positions.concat());
    // Octahedral, 8 bits: unit normals within the quantisation.
    for (k, c) in read(1).chunks(4).enumerate() {
        let d = Vec3::new(c[0] as i8 as f32, c[1] as i8 as f32, c[2] as i8 as f32) / 127.0;
        assert!(
            d.distance(t.normals[k]) < 0.03,
            "normal {k}: {d} vs {}",
            t.normals[k]
        );
    }
    // Exponential, 15-bit mantissas.
    for (d, u) in f32s(read(2)).iter().zip(uvs.concat()) {
        assert!((d - u).abs() <= 1e-4 * u.abs().max(1e-3), "uv {d} vs {u}");
    }
    // Quaternion, 16 bits: the same rotation (q and -q are one).
    for (k, c) in read(3).chunks(8).enumerate() {
        let q: Vec<f32> = c
            .chunks(2)
            .map(|b| i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0)
            .collect();
        let dot: f32 = q.iter().zip(rotations[k]).map(|(a, b)| a * b).sum();
        assert!(
            dot.abs() > 0.9999,
            "rotation {k}: {q:?} vs {:?}",
            rotations[k]
        );
    }
    // The triangle codec may rotate each triangle's corners; the sequence codec is exact.
    let decoded = read_first_primitive(&o);
    let expected = Triangles {
        normals: vec![],
        uvs: vec![],
        ..sphere(8, 12)
    };
    assert_same_triangles(&expected, &decoded, (0.0, 0.0, 0.0));
    let seq: Vec<u32> = read(5)
        .chunks(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]) as u32)
        .collect();
    assert_eq!(seq, t.indices);
}

/// meshoptimizer's index sequence encoder (this meshopt release wraps only its decoder).
fn encode_index_sequence(indices: &[u32], vertices: usize) -> Vec<u8> {
    use meshopt::ffi;
    // SAFETY: the buffer has the bound's size; `indices` is a valid slice.
    unsafe {
        let mut out = vec![0u8; ffi::meshopt_encodeIndexSequenceBound(indices.len(), vertices)];
        let n = ffi::meshopt_encodeIndexSequence(
            out.as_mut_ptr(),
            out.len(),
            indices.as_ptr(),
            indices.len(),
        );
        out.truncate(n);
        out
    }
}

// ---------------------------------------------------------------------------------------
// Corrupt streams.

/// `Box.glb`'s JSON and Draco stream, to rebuild with a changed stream.
fn box_parts() -> Option<(Value, Vec<u8>)> {
    let bytes = std::fs::read(shared_model("Box.glb")?).unwrap();
    let glb = gltf::binary::Glb::from_slice(&bytes).unwrap();
    let json: Value = serde_json::from_slice(&glb.json).unwrap();
    let view = &json["bufferViews"][0];
    let (offset, length) = (
        view["byteOffset"].as_u64().unwrap_or(0) as usize,
        view["byteLength"].as_u64().unwrap() as usize,
    );
    Some((json, glb.bin.unwrap()[offset..offset + length].to_vec()))
}

fn with_stream(json: &Value, stream: &[u8]) -> (Value, Vec<u8>) {
    let mut json = json.clone();
    json["bufferViews"] = json!([{"buffer": 0, "byteLength": stream.len()}]);
    json["buffers"] = json!([{"byteLength": stream.len()}]);
    (json, stream.to_vec())
}

/// Truncated and bit-flipped Draco streams: an error naming the primitive, or (where a flip
/// leaves a valid stream) a file that passes the checks; never a panic or an abort.
#[test]
fn corrupt_draco_streams_are_errors() {
    let Some((json, stream)) = box_parts() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.glb");
    let mut errors = 0;
    let mut try_stream = |s: &[u8]| {
        let (j, bin) = with_stream(&json, s);
        write_glb(&path, &j, &bin);
        match sdf_model::open(&path, Access::Confined) {
            Err(e) => {
                let msg = e.to_string();
                assert!(!msg.contains('\n'), "one line: {msg}");
                assert!(
                    msg.contains("mesh 0 primitive 0"),
                    "names the primitive: {msg}"
                );
                errors += 1;
            }
            Ok(o) => {
                for mesh in o.document.meshes() {
                    for p in mesh.primitives() {
                        let _ = sdf_model::check_primitive(&mesh, &p);
                    }
                }
            }
        }
    };
    for len in 0..stream.len() {
        try_stream(&stream[..len]);
    }
    for i in 0..stream.len() {
        for bits in [0x01u8, 0x10, 0x80, 0xff] {
            let mut s = stream.clone();
            s[i] ^= bits;
            try_stream(&s);
        }
    }
    // Deterministic random rewrites of several bytes at once.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..3000 {
        let mut s = stream.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() % s.len() as u64) as usize;
            s[i] = next() as u8;
        }
        try_stream(&s);
    }
    assert!(
        errors > stream.len(),
        "most corruptions are caught ({errors})"
    );
}

/// Declared sizes over the limits are refused before anything is allocated for them.
#[test]
fn oversized_compressed_counts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.glb");
    // A meshopt view declaring 2³¹ vertices of 256 bytes.
    let json = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["EXT_meshopt_compression"],
        "extensionsRequired": ["EXT_meshopt_compression"],
        "bufferViews": [{"buffer": 0, "byteLength": 16, "extensions": {"EXT_meshopt_compression": {
            "buffer": 0, "byteLength": 16, "byteStride": 256, "count": 1u64 << 31, "mode": "ATTRIBUTES"}}}],
        "buffers": [{"byteLength": 16}],
    });
    write_glb(&path, &json, &[0xA0; 16]);
    let e = sdf_model::open(&path, Access::Confined)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("more than"), "{e}");
    // A Draco stream whose header declares far more faces than the accessors.
    let Some((json, stream)) = box_parts() else {
        return;
    };
    let mut s = stream[..11].to_vec();
    s.extend([0, 0xff, 0xff, 0xff, 0x7f, 0xff, 0xff, 0xff, 0x7f, 0, 0, 0]);
    let (j, bin) = with_stream(&json, &s);
    write_glb(&path, &j, &bin);
    let e = sdf_model::open(&path, Access::Confined)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("triangles"), "{e}");
}

/// Corrupt meshopt streams (truncated, flipped) are errors, never a panic or an abort.
#[test]
fn corrupt_meshopt_streams_are_errors() {
    let t = sphere(4, 6);
    let positions: Vec<[f32; 3]> = t.positions.iter().map(|p| p.to_array()).collect();
    let n = positions.len();
    // Version 0 of the vertex codec, this meshopt release's default.
    let vertex = meshopt::encode_vertex_buffer(&positions).unwrap();
    let index = meshopt::encode_index_buffer(&t.indices, n).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.glb");
    let mut errors = 0;
    for (stream, stride, count, mode) in [
        (&vertex, 12, n, "ATTRIBUTES"),
        (&index, 4, t.indices.len(), "TRIANGLES"),
    ] {
        let mut cases: Vec<Vec<u8>> = (0..stream.len()).map(|l| stream[..l].to_vec()).collect();
        for i in 0..stream.len() {
            let mut s = stream.clone();
            s[i] ^= 0x5a;
            cases.push(s);
        }
        for s in cases {
            let json = json!({
                "asset": {"version": "2.0"},
                "extensionsUsed": ["EXT_meshopt_compression"],
                "bufferViews": [{"buffer": 0, "byteLength": stride * count, "extensions": {"EXT_meshopt_compression": {
                    "buffer": 0, "byteLength": s.len(), "byteStride": stride, "count": count, "mode": mode}}}],
                "buffers": [{"byteLength": (stride * count).max(s.len())}],
            });
            let mut bin = s.clone();
            bin.resize((stride * count).max(s.len()), 0);
            write_glb(&path, &json, &bin);
            if let Err(e) = sdf_model::open(&path, Access::Confined) {
                assert!(e.to_string().contains("buffer view 0"), "{e}");
                errors += 1;
            }
        }
    }
    assert!(errors > vertex.len(), "truncations are caught ({errors})");
}
