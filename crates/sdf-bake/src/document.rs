//! The input model as a glTF document (JSON kept verbatim as a `serde_json::Value`, plus its
//! binary buffers and image files), which the output edits. OBJ files are turned into such a
//! document on loading, so writing the baked model is one code path for both formats.

use anyhow::{Result, bail};
use glam::{Vec2, Vec3};
use serde_json::{Value, json};

/// A glTF document as read: everything the output must keep.
#[derive(Clone, Debug, Default)]
pub struct Document {
    /// The glTF JSON, untouched (unknown extensions and extras included).
    pub json: Value,
    /// Binary buffers, by buffer index.
    pub buffers: Vec<Vec<u8>>,
    /// For each image given by URI (file or data URI): its encoded bytes and MIME type, so
    /// the output can embed it; `None` for images already in a buffer view.
    pub image_files: Vec<Option<(Vec<u8>, String)>>,
    /// The triangle primitives of the default scene, in the order their vertices and
    /// triangles appear in the loaded model.
    pub parts: Vec<Part>,
}

/// One triangle primitive instance: a primitive of a mesh, placed by a node.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Part {
    /// Node that places the mesh.
    pub node: usize,
    /// Mesh index.
    pub mesh: usize,
    /// Primitive index within the mesh.
    pub primitive: usize,
    /// Its first vertex in the model's vertex list; its vertices are consecutive.
    pub first_vertex: u32,
    /// Number of vertices (the primitive's accessor count).
    pub vertex_count: u32,
    /// Its first triangle in the model's triangle list.
    pub first_triangle: u32,
    /// Number of triangles.
    pub triangle_count: u32,
    /// Whether the loader reversed the winding (mirroring node transform).
    pub flipped: bool,
    /// The transform from the primitive's coordinates to world space (tangents written
    /// back into the file go through its inverse).
    pub world: glam::Mat4,
    /// Whether the primitive has its own `NORMAL` attribute (else the bake writes one).
    pub has_normals: bool,
}

/// A growing binary buffer with the buffer views that describe it.
#[derive(Default)]
pub struct Blob {
    /// The bytes.
    pub data: Vec<u8>,
}

/// glTF buffer-view target for vertex attributes.
pub const ARRAY_BUFFER: u32 = 34962;
/// glTF buffer-view target for indices.
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;

impl Blob {
    /// Appends `bytes` at an offset aligned to `align`, returning the offset.
    pub fn push(&mut self, bytes: &[u8], align: usize) -> usize {
        while !self.data.len().is_multiple_of(align) {
            self.data.push(0);
        }
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        offset
    }

    /// Appends `bytes` as a new buffer view of buffer 0 in `root`, returning its index.
    pub fn view(
        &mut self,
        root: &mut Value,
        bytes: &[u8],
        stride: Option<usize>,
        target: Option<u32>,
    ) -> usize {
        let offset = self.push(bytes, 4);
        let mut view = json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() });
        if let Some(s) = stride {
            view["byteStride"] = json!(s);
        }
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        push_item(root, "bufferViews", view)
    }

    /// Appends float vectors as a tightly packed vertex accessor, returning its index.
    /// `with_bounds` adds `min`/`max` (required for positions).
    pub fn float_accessor<const N: usize>(
        &mut self,
        root: &mut Value,
        items: &[[f32; N]],
        with_bounds: bool,
    ) -> usize {
        let bytes: Vec<u8> = items
            .iter()
            .flat_map(|v| v.iter().flat_map(|x| x.to_le_bytes()))
            .collect();
        let view = self.view(root, &bytes, None, Some(ARRAY_BUFFER));
        let kind = match N {
            1 => "SCALAR",
            2 => "VEC2",
            3 => "VEC3",
            _ => "VEC4",
        };
        let mut acc = json!({
            "bufferView": view, "componentType": 5126, "count": items.len(), "type": kind
        });
        if with_bounds {
            let (lo, hi) = bounds(items);
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        push_item(root, "accessors", acc)
    }

    /// Appends triangle indices as an unsigned-int index accessor, returning its index.
    pub fn index_accessor(&mut self, root: &mut Value, triangles: &[[u32; 3]]) -> usize {
        let bytes: Vec<u8> = triangles
            .iter()
            .flat_map(|t| t.iter().flat_map(|i| i.to_le_bytes()))
            .collect();
        let view = self.view(root, &bytes, None, Some(ELEMENT_ARRAY_BUFFER));
        let acc = json!({
            "bufferView": view, "componentType": 5125, "count": triangles.len() * 3, "type": "SCALAR"
        });
        push_item(root, "accessors", acc)
    }
}

/// Component-wise bounds of float vectors (zeros for none).
pub fn bounds<const N: usize>(items: &[[f32; N]]) -> (Vec<f32>, Vec<f32>) {
    let mut lo = vec![f32::INFINITY; N];
    let mut hi = vec![f32::NEG_INFINITY; N];
    for v in items {
        for k in 0..N {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    if items.is_empty() {
        return (vec![0.0; N], vec![0.0; N]);
    }
    (lo, hi)
}

/// Appends `item` to the top-level array `key` of `root` (creating it), returning its index.
pub fn push_item(root: &mut Value, key: &str, item: Value) -> usize {
    let array = root
        .as_object_mut()
        .expect("a glTF root is an object")
        .entry(key)
        .or_insert_with(|| Value::Array(Vec::new()));
    if !array.is_array() {
        *array = Value::Array(Vec::new());
    }
    let a = array.as_array_mut().expect("just made an array");
    a.push(item);
    a.len() - 1
}

/// One OBJ object as loaded: positions, optional normals and texture coordinates (glTF
/// convention, v down), triangles.
pub struct ObjObject<'a> {
    /// Vertex positions.
    pub positions: &'a [Vec3],
    /// Unit per-vertex normals: the file's own, or smooth ones where it has none (see
    /// `load::vertex_normals`; glTF viewers would otherwise shade such objects flat).
    pub normals: &'a [Vec3],
    /// Per-vertex texture coordinates, when the file has them for every vertex.
    pub uvs: Option<&'a [Vec2]>,
    /// Vertex indices, three per triangle.
    pub triangles: &'a [[u32; 3]],
}

/// Builds a glTF document for OBJ objects: one node, one mesh with a primitive per object,
/// one material.
pub fn from_obj(objects: &[ObjObject], name: &str) -> Result<Document> {
    let mut root = json!({
        "asset": { "version": "2.0", "generator": concat!("sdf-bake ", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": name }],
        "meshes": [{ "name": name, "primitives": [] }],
        "materials": [{ "name": "sdf-bake", "pbrMetallicRoughness": { "metallicFactor": 0.0, "roughnessFactor": 0.8 } }],
    });
    let mut blob = Blob::default();
    let mut parts = Vec::new();
    let (mut first_vertex, mut first_triangle) = (0u32, 0u32);
    for o in objects {
        if o.triangles.is_empty() {
            first_vertex += o.positions.len() as u32;
            continue;
        }
        let positions: Vec<[f32; 3]> = o.positions.iter().map(|p| p.to_array()).collect();
        let normals: Vec<[f32; 3]> = o.normals.iter().map(|n| n.to_array()).collect();
        let mut attributes = json!({
            "POSITION": blob.float_accessor(&mut root, &positions, true),
            "NORMAL": blob.float_accessor(&mut root, &normals, false),
        });
        if let Some(uvs) = o.uvs {
            let uvs: Vec<[f32; 2]> = uvs.iter().map(|t| t.to_array()).collect();
            attributes["TEXCOORD_0"] = json!(blob.float_accessor(&mut root, &uvs, false));
        }
        let indices = blob.index_accessor(&mut root, o.triangles);
        let prim =
            json!({ "attributes": attributes, "indices": indices, "material": 0, "mode": 4 });
        let prims = root["meshes"][0]["primitives"]
            .as_array_mut()
            .expect("made above");
        prims.push(prim);
        parts.push(Part {
            node: 0,
            mesh: 0,
            primitive: prims.len() - 1,
            first_vertex,
            vertex_count: o.positions.len() as u32,
            first_triangle,
            triangle_count: o.triangles.len() as u32,
            flipped: false,
            world: glam::Mat4::IDENTITY,
            has_normals: true,
        });
        first_vertex += o.positions.len() as u32;
        first_triangle += o.triangles.len() as u32;
    }
    if parts.is_empty() {
        bail!("the model has no triangles");
    }
    root["buffers"] = json!([{ "byteLength": blob.data.len() }]);
    Ok(Document {
        json: root,
        buffers: vec![blob.data],
        image_files: Vec::new(),
        parts,
    })
}

/// A unit vector along `n`, or +Y for a zero or non-finite one (glTF requires unit normals).
pub fn unit(n: Vec3) -> Vec3 {
    let u = n.normalize_or_zero();
    if u == Vec3::ZERO || !u.is_finite() {
        Vec3::Y
    } else {
        u
    }
}
