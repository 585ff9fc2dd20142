//! The reader on small files written here: instancing, mirroring, strips and fans, skins,
//! quantised attributes, three UV sets and texture transforms, checked against values worked
//! out by hand; and the same rules for OBJ.

use glam::{Vec2, Vec3};
use sdf_io::Access;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// A glTF under construction: one buffer, views and accessors appended.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    /// Appends an accessor over `bytes` (elements of `type_` in `component`), padded to 4.
    fn accessor(&mut self, bytes: &[u8], component: u32, type_: &str, count: usize) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        self.views
            .push(json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()}));
        self.bin.extend_from_slice(bytes);
        self.accessors.push(json!({
            "bufferView": self.views.len() - 1, "componentType": component,
            "type": type_, "count": count,
        }));
        self.accessors.len() - 1
    }

    fn floats(&mut self, v: &[f32], type_: &str, per: usize) -> usize {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        let a = self.accessor(&bytes, 5126, type_, v.len() / per);
        if type_ == "VEC3" {
            let lo: Vec<f32> = (0..3)
                .map(|k| {
                    v.iter()
                        .skip(k)
                        .step_by(3)
                        .copied()
                        .fold(f32::INFINITY, f32::min)
                })
                .collect();
            let hi: Vec<f32> = (0..3)
                .map(|k| {
                    v.iter()
                        .skip(k)
                        .step_by(3)
                        .copied()
                        .fold(f32::NEG_INFINITY, f32::max)
                })
                .collect();
            self.accessors[a]["min"] = json!(lo);
            self.accessors[a]["max"] = json!(hi);
        }
        a
    }

    fn indices(&mut self, i: &[u16]) -> usize {
        let bytes: Vec<u8> = i.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.accessor(&bytes, 5123, "SCALAR", i.len())
    }

    /// Writes `root` (given meshes, nodes and so on) with the buffer beside it.
    fn write(self, dir: &Path, mut root: Value) -> PathBuf {
        std::fs::write(dir.join("model.bin"), &self.bin).unwrap();
        root["asset"] = json!({"version": "2.0"});
        root["buffers"] = json!([{"uri": "model.bin", "byteLength": self.bin.len()}]);
        root["bufferViews"] = Value::Array(self.views);
        root["accessors"] = Value::Array(self.accessors);
        let path = dir.join("model.gltf");
        std::fs::write(&path, serde_json::to_vec_pretty(&root).unwrap()).unwrap();
        path
    }
}

/// Unit normal of a triangle of a primitive.
fn normal(p: &sdf_model::Primitive, t: [u32; 3]) -> Vec3 {
    let [a, b, c] = t.map(|i| p.positions[i as usize]);
    (b - a).cross(c - a).normalize()
}

/// A quad in the z = 0 plane facing +z, as a triangle list, a strip and a fan; mesh 0 placed
/// plainly, by a mirroring node and, once more, scaled; three UV sets and a transform.
#[test]
fn instances_mirrors_strips_fans_and_uv_sets() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let quad = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
    let pos = b.floats(&quad, "VEC3", 3);
    let uv0 = b.floats(&[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0], "VEC2", 2);
    let uv1 = b.floats(&[0.5; 8], "VEC2", 2);
    // TEXCOORD_2 as normalised u8: 255 → 1.0, 51 → 0.2.
    let uv2 = b.accessor(&[255, 51, 0, 0, 255, 255, 51, 51], 5121, "VEC2", 4);
    b.accessors[uv2]["normalized"] = json!(true);
    let list = b.indices(&[0, 1, 2, 0, 2, 3]);
    let strip = b.indices(&[0, 1, 3, 2]);
    let fan = b.indices(&[0, 1, 2, 3]);
    let attributes =
        json!({"POSITION": pos, "TEXCOORD_0": uv0, "TEXCOORD_1": uv1, "TEXCOORD_2": uv2});
    let root = json!({
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"mesh": 0},
            {"mesh": 0, "scale": [-1.0, 1.0, 1.0]},
            {"mesh": 0, "translation": [0.0, 0.0, 5.0], "scale": [2.0, 2.0, 2.0]},
        ],
        "meshes": [{"primitives": [
            {"attributes": attributes, "indices": list, "material": 0},
            {"attributes": attributes, "indices": strip, "mode": 5},
            {"attributes": attributes, "indices": fan, "mode": 6},
            {"attributes": {"POSITION": pos}, "mode": 1},
        ]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 0,
            "extensions": {"KHR_texture_transform": {"texCoord": 2, "scale": [2.0, 2.0]}}}}}],
        "textures": [{"source": 0}],
        "images": [{"uri": "white.png"}],
        "extensionsUsed": ["KHR_texture_transform"],
    });
    image::RgbImage::from_pixel(2, 2, image::Rgb([255, 255, 255]))
        .save(dir.path().join("white.png"))
        .unwrap();
    let path = b.write(dir.path(), root);
    let model = sdf_model::read(&path, Access::Confined).unwrap();
    // Three nodes × three triangle primitives; the line primitive is skipped with a warning.
    assert_eq!(model.primitives.len(), 9);
    assert!(
        model.warnings.iter().any(|w| w.contains("Lines")),
        "{:?}",
        model.warnings
    );
    for p in &model.primitives {
        assert_eq!(p.triangles.len(), 2, "{:?}", p.origin);
        // Mirrored or not, every triangle still faces +z in world space.
        for &t in &p.triangles {
            assert!(
                (normal(p, t) - Vec3::Z).length() < 1e-6,
                "{:?} {t:?}",
                p.origin
            );
        }
        assert_eq!(p.flipped, p.origin.node == 1);
        assert_eq!(p.uv_set(2).unwrap()[0], Vec2::new(1.0, 0.2));
        assert_eq!(p.uv_set(1).unwrap()[3], Vec2::splat(0.5));
    }
    let placed = |node| {
        model
            .primitives
            .iter()
            .find(|p| p.origin.node == node)
            .unwrap()
    };
    assert_eq!(placed(1).positions[1], Vec3::new(-1.0, 0.0, 0.0));
    assert_eq!(placed(2).positions[2], Vec3::new(2.0, 2.0, 5.0));
    let slot = model.materials[0].base_colour_texture.unwrap();
    assert_eq!(
        slot.texcoord, 2,
        "KHR_texture_transform's texCoord overrides"
    );
    assert_eq!(
        slot.transform.unwrap().apply(Vec2::new(0.25, 0.5)),
        Vec2::new(0.5, 1.0)
    );
    assert_eq!(model.image(slot.image).unwrap().pixels.width(), 2);
}

/// `KHR_mesh_quantization`: normalised i16 positions under a node scale, i8 normals.
#[test]
fn quantised_attributes_are_dequantised() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let q = |x: f32| ((x * 32767.0).round() as i16).to_le_bytes();
    // Three vertices, each padded to 8 bytes (glTF aligns vertex attributes to 4).
    let mut bytes = Vec::new();
    for p in [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.5]] {
        for x in p {
            bytes.extend_from_slice(&q(x));
        }
        bytes.extend_from_slice(&[0, 0]);
    }
    let pos = b.accessor(&bytes, 5122, "VEC3", 3);
    b.views[pos]["byteStride"] = json!(8);
    b.accessors[pos]["normalized"] = json!(true);
    b.accessors[pos]["min"] = json!([0.0, -1.0, 0.0]);
    b.accessors[pos]["max"] = json!([1.0, 0.0, 0.5]);
    let nrm = b.accessor(&[0, 0, 127, 0, 0, 0, 127, 0, 0, 0, 127, 0], 5120, "VEC3", 3);
    b.views[nrm]["byteStride"] = json!(4);
    b.accessors[nrm]["normalized"] = json!(true);
    let root = json!({
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "scale": [4.0, 4.0, 4.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}}]}],
        "extensionsUsed": ["KHR_mesh_quantization"],
        "extensionsRequired": ["KHR_mesh_quantization"],
    });
    let path = b.write(dir.path(), root);
    let model = sdf_model::read(&path, Access::Confined).unwrap();
    let p = &model.primitives[0];
    let expect = [
        Vec3::ZERO,
        Vec3::new(4.0, 0.0, 0.0),
        Vec3::new(0.0, -4.0, 2.0),
    ];
    for (got, want) in p.positions.iter().zip(expect) {
        assert!((*got - want).length() < 1e-3, "{got} vs {want}");
    }
    assert_eq!(p.normals.as_ref().unwrap()[0], Vec3::Z);
}

/// A skinned mesh is placed by its joints, whatever its node's transform, as glTF says.
#[test]
fn skins_are_posed_by_their_joints() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let pos = b.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3", 3);
    let joints = b.accessor(&[0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0], 5121, "VEC4", 3);
    let w: Vec<f32> = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0].to_vec();
    let weights = b.floats(&w, "VEC4", 4);
    let identity: Vec<f32> = glam::Mat4::IDENTITY.to_cols_array().repeat(2);
    let ibm = b.floats(&identity, "MAT4", 16);
    let root = json!({
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"mesh": 0, "skin": 0, "translation": [100.0, 0.0, 0.0]},
            {"translation": [0.0, 0.0, 1.0]},
            {"translation": [0.0, 0.0, 3.0]},
        ],
        "skins": [{"joints": [1, 2], "inverseBindMatrices": ibm}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": joints, "WEIGHTS_0": weights}}]}],
    });
    let path = b.write(dir.path(), root);
    let model = sdf_model::read(&path, Access::Confined).unwrap();
    let p = &model.primitives[0].positions;
    assert_eq!(p[0], Vec3::new(0.0, 0.0, 1.0));
    assert_eq!(p[1], Vec3::new(1.0, 0.0, 3.0));
    assert_eq!(p[2], Vec3::new(0.0, 1.0, 2.0), "half joint 0, half joint 1");
}

/// Bad indices and non-finite positions are errors naming the cause, in both formats.
#[test]
fn bad_indices_and_nan_positions_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let pos = b.floats(
        &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, f32::NAN, 1.0, 0.0],
        "VEC3",
        3,
    );
    let bad = b.indices(&[0, 1, 7]);
    let good = b.indices(&[0, 1, 2]);
    let root = |indices: usize| {
        json!({
            "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "indices": indices}]}],
        })
    };
    let (bad_root, good_root) = (root(bad), root(good));
    let views = (b.views.clone(), b.accessors.clone(), b.bin.clone());
    let path = b.write(dir.path(), bad_root);
    let e = sdf_model::read(&path, Access::Confined)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("index 7 is out of range"), "{e}");
    let b = Builder {
        views: views.0,
        accessors: views.1,
        bin: views.2,
    };
    let path = b.write(dir.path(), good_root);
    let e = sdf_model::read(&path, Access::Confined)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("non-finite position"), "{e}");

    let obj = dir.path().join("bad.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n").unwrap();
    let e = sdf_model::read(&obj, Access::Confined)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("non-finite position"), "{e}");
}

/// OBJ: per-object primitives, v flipped to glTF's convention, the material library and its
/// map read from the folder, and refused outside it.
#[test]
fn obj_materials_maps_and_confinement() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("m.obj");
    std::fs::write(
        &obj,
        "mtllib m.mtl\no a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 0.25\nusemtl red\nf 1/1 2/2 3/3\n\
         o b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("m.mtl"),
        "newmtl red\nKd 1 0 0\nmap_Kd tex.png\n",
    )
    .unwrap();
    image::RgbImage::new(1, 1)
        .save(dir.path().join("tex.png"))
        .unwrap();
    let model = sdf_model::read(&obj, Access::Confined).unwrap();
    assert_eq!(model.primitives.len(), 2);
    assert_eq!(
        model.primitives[0].uv_set(0).unwrap()[2],
        Vec2::new(0.0, 0.75)
    );
    assert!(model.primitives[1].uv_set(0).is_none());
    let m = &model.materials[model.primitives[0].material.unwrap()];
    assert_eq!(m.base_colour, [1.0; 4], "a map shows as it is");
    assert_eq!(
        model
            .image(m.base_colour_texture.unwrap().image)
            .unwrap()
            .pixels
            .width(),
        1
    );
    assert_eq!(
        model.files.len(),
        3,
        "model, library and map: {:?}",
        model.files
    );

    std::fs::write(dir.path().join("m.mtl"), "newmtl red\nmap_Kd /etc/passwd\n").unwrap();
    let e = sdf_model::read(&obj, Access::Confined)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("absolute"), "{e}");
}
