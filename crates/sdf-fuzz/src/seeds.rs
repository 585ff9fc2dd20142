//! The seed corpus: small valid inputs for every target, all generated here (no model is
//! copied from elsewhere). `cargo run -p sdf-fuzz --example seeds` writes them into
//! `crates/sdf-fuzz/corpus/<target>/`.

use crate::targets::{BIN_INDICES, BIN_LEN, BIN_POSITIONS, BIN_UVS, sibling_bin};
use serde_json::{Value, json};
use std::path::Path;

/// Every seed as `(target, file name, bytes)`.
pub fn all() -> Vec<(&'static str, String, Vec<u8>)> {
    let mut seeds = Vec::new();
    for (name, bytes) in gltf_seeds() {
        seeds.push(("gltf", name, bytes));
    }
    for (name, text) in obj_seeds() {
        seeds.push(("obj", name.to_string(), text.as_bytes().to_vec()));
    }
    for (name, text) in sdf_core::BUILTIN {
        seeds.push(("preset", format!("{name}.toml"), text.as_bytes().to_vec()));
    }
    for (name, bytes) in state_seeds() {
        seeds.push(("state", name.clone(), bytes.clone()));
        seeds.push(("plugin", name, bytes));
    }
    seeds
}

/// Writes every seed into `root/<target>/`, creating the folders.
pub fn write_all(root: &Path) -> std::io::Result<usize> {
    let seeds = all();
    for (target, name, bytes) in &seeds {
        let dir = root.join(target);
        std::fs::create_dir_all(&dir)?;
        std::fs::write(dir.join(name), bytes)?;
    }
    Ok(seeds.len())
}

/// Standard base64 with padding, for data URIs.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * i)) as usize & 63] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Geometry for a glTF buffer: positions, optional texture coordinates and u16 indices.
struct Geometry {
    positions: Vec<[f32; 3]>,
    uvs: Option<Vec<[f32; 2]>>,
    indices: Option<Vec<u16>>,
}

impl Geometry {
    fn triangle() -> Geometry {
        Geometry {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
            indices: Some(vec![0, 1, 2]),
        }
    }

    /// A tetrahedron's four faces, sharing vertices.
    fn tetrahedron() -> Geometry {
        Geometry {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
            indices: Some(vec![0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]),
        }
    }

    /// A strip of four triangles over six vertices (for `mode: 5`), no indices.
    fn strip() -> Geometry {
        Geometry {
            positions: vec![
                [0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [2.0, 0.0, 0.2],
                [2.0, 1.0, 0.2],
            ],
            uvs: None,
            indices: None,
        }
    }

    /// The buffer bytes and the JSON `bufferViews` and `accessors`, and the attribute and
    /// index accessors of the primitive.
    fn encode(&self) -> (Vec<u8>, Vec<Value>, Vec<Value>, Value, Option<usize>) {
        let mut bytes = Vec::new();
        let mut views = Vec::new();
        let mut accessors = Vec::new();
        let mut view = |bytes: &mut Vec<u8>, data: &[u8], target: u32| {
            let offset = bytes.len();
            bytes.extend_from_slice(data);
            while bytes.len() % 4 != 0 {
                bytes.push(0);
            }
            views.push(json!({
                "buffer": 0, "byteOffset": offset, "byteLength": data.len(), "target": target
            }));
            views.len() - 1
        };
        let pos: Vec<u8> = self
            .positions
            .iter()
            .flatten()
            .flat_map(|c| c.to_le_bytes())
            .collect();
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for p in &self.positions {
            for i in 0..3 {
                min[i] = min[i].min(p[i]);
                max[i] = max[i].max(p[i]);
            }
        }
        let v = view(&mut bytes, &pos, 34962);
        accessors.push(json!({
            "bufferView": v, "componentType": 5126, "count": self.positions.len(),
            "type": "VEC3", "min": min, "max": max
        }));
        let mut attributes = json!({ "POSITION": 0 });
        if let Some(uvs) = &self.uvs {
            let data: Vec<u8> = uvs.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
            let v = view(&mut bytes, &data, 34962);
            accessors.push(json!({
                "bufferView": v, "componentType": 5126, "count": uvs.len(), "type": "VEC2"
            }));
            attributes["TEXCOORD_0"] = json!(accessors.len() - 1);
        }
        let mut index_accessor = None;
        if let Some(indices) = &self.indices {
            let data: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
            let v = view(&mut bytes, &data, 34963);
            accessors.push(json!({
                "bufferView": v, "componentType": 5123, "count": indices.len(), "type": "SCALAR"
            }));
            index_accessor = Some(accessors.len() - 1);
        }
        (bytes, views, accessors, attributes, index_accessor)
    }
}

/// A glTF document over `geometry`: one mesh with one primitive of `mode`, in `nodes` nodes
/// (each translated along x), with a textured material when `textured`.
fn document(geometry: &Geometry, mode: u32, nodes: usize, textured: bool) -> (Value, Vec<u8>) {
    let (bytes, views, accessors, attributes, indices) = geometry.encode();
    let mut primitive = json!({ "attributes": attributes, "mode": mode });
    if let Some(i) = indices {
        primitive["indices"] = json!(i);
    }
    let mut doc = json!({
        "asset": { "version": "2.0", "generator": "sdf-fuzz seeds" },
        "scene": 0,
        "buffers": [{ "byteLength": bytes.len() }],
        "bufferViews": views,
        "accessors": accessors,
        "meshes": [{ "primitives": [primitive] }],
    });
    let node_list: Vec<Value> = (0..nodes)
        .map(|i| json!({ "mesh": 0, "translation": [2.0 * i as f32, 0.0, 0.0] }))
        .collect();
    doc["nodes"] = json!(node_list);
    doc["scenes"] = json!([{ "nodes": (0..nodes).collect::<Vec<_>>() }]);
    if textured {
        doc["meshes"][0]["primitives"][0]["material"] = json!(0);
        doc["materials"] = json!([{
            "pbrMetallicRoughness": {
                "baseColorTexture": { "index": 0 },
                "baseColorFactor": [1.0, 0.9, 0.8, 1.0],
                "metallicFactor": 0.0
            }
        }]);
        doc["textures"] = json!([{ "source": 0, "sampler": 0 }]);
        doc["samplers"] = json!([{ "wrapS": 10497, "wrapT": 33071 }]);
        doc["images"] = json!([{ "uri": "a.png" }]);
    }
    (doc, bytes)
}

/// The document as a `.gltf` with its buffer in a data URI.
fn embedded(mut doc: Value, bytes: &[u8]) -> Vec<u8> {
    doc["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64(bytes)
    ));
    serde_json::to_vec(&doc).expect("JSON serialises")
}

/// The document as a `.glb` with its buffer in the BIN chunk.
fn glb(doc: &Value, bytes: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).expect("JSON serialises");
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let mut bin = bytes.to_vec();
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let bin_chunk = if bin.is_empty() { 0 } else { 8 + bin.len() };
    let total = 12 + 8 + json.len() + bin_chunk;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
        out.extend_from_slice(&bin);
    }
    out
}

/// A document over `a.bin`, the sibling buffer every case folder holds.
fn over_sibling_bin(textured: bool) -> Value {
    let view = |(offset, len): (usize, usize), target: u32| json!({ "buffer": 0, "byteOffset": offset, "byteLength": len, "target": target });
    let mut primitive = json!({
        "attributes": { "POSITION": 0, "TEXCOORD_0": 1 }, "indices": 2, "mode": 4
    });
    if textured {
        primitive["material"] = json!(0);
    }
    let mut doc = json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "scale": [2.0, 2.0, 2.0] }],
        "buffers": [{ "uri": "a.bin", "byteLength": BIN_LEN }],
        "bufferViews": [
            view(BIN_POSITIONS, 34962),
            view(BIN_UVS, 34962),
            view(BIN_INDICES, 34963),
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2" },
            { "bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR" }
        ],
        "meshes": [{ "primitives": [primitive] }],
    });
    if textured {
        doc["materials"] =
            json!([{ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }]);
        doc["textures"] = json!([{ "source": 0 }]);
        doc["images"] = json!([{ "uri": "a.png" }]);
    }
    debug_assert_eq!(sibling_bin().len(), BIN_LEN);
    doc
}

/// A tetrahedron whose first vertex a sparse accessor moves.
fn sparse() -> (Value, Vec<u8>) {
    let (mut doc, mut bytes) = document(&Geometry::tetrahedron(), 4, 1, false);
    let offset = bytes.len();
    bytes.extend_from_slice(&0u16.to_le_bytes());
    bytes.extend_from_slice(&[0, 0]);
    for c in [-0.5f32, -0.5, -0.5] {
        bytes.extend_from_slice(&c.to_le_bytes());
    }
    doc["buffers"][0]["byteLength"] = json!(bytes.len());
    let views = doc["bufferViews"].as_array_mut().expect("views");
    views.push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": 2 }));
    views.push(json!({ "buffer": 0, "byteOffset": offset + 4, "byteLength": 12 }));
    let n = views.len();
    doc["accessors"][0]["sparse"] = json!({
        "count": 1,
        "indices": { "bufferView": n - 2, "componentType": 5123 },
        "values": { "bufferView": n - 1 }
    });
    doc["accessors"][0]["min"] = json!([-0.5, -0.5, -0.5]);
    (doc, bytes)
}

fn gltf_seeds() -> Vec<(String, Vec<u8>)> {
    let mut seeds = Vec::new();
    let mut both = |name: &str, (doc, bytes): (Value, Vec<u8>)| {
        seeds.push((format!("{name}.glb"), glb(&doc, &bytes)));
        seeds.push((format!("{name}.gltf"), embedded(doc, &bytes)));
    };
    both("triangle", document(&Geometry::triangle(), 4, 1, false));
    both(
        "tetrahedron-textured",
        document(&Geometry::tetrahedron(), 4, 1, true),
    );
    both("two-nodes", document(&Geometry::tetrahedron(), 4, 2, false));
    both("strip", document(&Geometry::strip(), 5, 1, false));
    both("fan", document(&Geometry::strip(), 6, 1, false));
    both("sparse", sparse());
    let mut sibling = over_sibling_bin(true);
    seeds.push((
        "sibling-bin.gltf".into(),
        serde_json::to_vec(&sibling).expect("JSON serialises"),
    ));
    sibling = over_sibling_bin(false);
    seeds.push((
        "sibling-bin-plain.gltf".into(),
        serde_json::to_vec_pretty(&sibling).expect("JSON serialises"),
    ));
    // A GLB whose buffer is the sibling file rather than its BIN chunk.
    seeds.push(("sibling-bin.glb".into(), glb(&over_sibling_bin(true), &[])));
    seeds
}

fn obj_seeds() -> Vec<(&'static str, &'static str)> {
    vec![
        ("triangle.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        (
            "textured.obj",
            "mtllib a.mtl\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n\
             vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n\
             usemtl m\nf 1/1/1 2/2/1 3/3/1\nusemtl n\nf 1/1/1 3/3/1 4/4/1\n",
        ),
        (
            "negative.obj",
            "mtllib a.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n\
             f -3/-3 -2/-2 -1/-1\nv 0 0 1\nf -4 -1 -3\n",
        ),
        (
            "quads.obj",
            "# a cube of quads\nv -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\n\
             v -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
             g cube\ns 1\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
        ),
        (
            "polygon.obj",
            "v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0.5 1\n\
             vt 0 1\nf 1/1 2/2 3/3 4/4 5/5\n",
        ),
        (
            "normals.obj",
            "mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 -1\nvn 1 1 1\n\
             usemtl m\nf 1//1 3//1 2//1\nf 2//2 3//2 4//2\nl 1 2\np 3\n",
        ),
    ]
}

/// Texture states of a few presets on a small sphere with 50 points.
fn state_seeds() -> Vec<(String, Vec<u8>)> {
    let mesh = sdf_surface::test_shapes::icosphere(1.0, 1)
        .weld()
        .expect("the icosphere welds");
    let mut seeds = Vec::new();
    for name in ["spots", "stripes", "random-binary", "holstein"] {
        let preset = sdf_core::Preset::builtin(name).expect("a built-in preset");
        let spec = preset.spec().expect("a built-in preset is valid");
        let options = sdf_surface::SurfaceOptions {
            seed: 3,
            points: Some(50),
            spacing: None,
        };
        let texture = sdf_surface::SurfaceTexture::build(&mesh, &spec, &options)
            .expect("a small texture builds");
        let bytes = texture.state(&preset).to_bytes();
        seeds.push((format!("icosphere-{name}.sdfstate"), bytes));
    }
    seeds
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_rfc4648() {
        assert_eq!(super::base64(b""), "");
        assert_eq!(super::base64(b"f"), "Zg==");
        assert_eq!(super::base64(b"fo"), "Zm8=");
        assert_eq!(super::base64(b"foo"), "Zm9v");
        assert_eq!(super::base64(b"foobar"), "Zm9vYmFy");
    }
}
