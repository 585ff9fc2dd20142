//! Writing the baked model as glTF 2.0: the input document with everything kept (nodes,
//! materials, normals, animation, extensions), the baked texture set as the base colour of
//! every material the model's triangles use and, where an atlas was generated, re-indexed
//! primitives carrying the new texture coordinates. `.glb` embeds everything; `.gltf` writes
//! `.bin` and `.png` beside it.

use crate::document::{ARRAY_BUFFER, Blob, Document, push_item};
use crate::load::Model;
use anyhow::{Context, Result, bail};
use glam::{Mat3, Vec2, Vec3};
use sdf_io::OutputSet;
use serde_json::{Value, json};
use std::collections::{BTreeSet, HashMap};
use std::io::Write;
use std::path::Path;

/// The texture coordinates the baked image was made for.
pub enum Layout<'a> {
    /// The file's own `TEXCOORD_0`.
    Kept,
    /// A generated atlas: per new vertex its UV and source vertex, and the model's
    /// triangles re-indexed onto the new vertices (same order).
    Generated {
        /// The UV of each new vertex.
        uvs: &'a [Vec2],
        /// The model vertex each new vertex copies.
        vertex_source: &'a [u32],
        /// The model's triangles, indexing the new vertices.
        triangles: &'a [[u32; 3]],
    },
}

/// The baked maps a glTF material gets, as encoded PNG bytes.
#[derive(Default)]
pub struct Textures<'a> {
    /// Base colour (sRGB): the materials' `baseColorTexture`.
    pub base_colour: Option<&'a [u8]>,
    /// Tangent-space normals: `normalTexture` (scale 1), replacing the model's own.
    pub normal: Option<&'a [u8]>,
    /// G roughness, B metallic: `metallicRoughnessTexture` (factors set to 1), replacing the
    /// model's own.
    pub metallic_roughness: Option<&'a [u8]>,
    /// With a normal map: world-space tangents `[x, y, z, w]` per layout vertex (the model's
    /// vertices for a kept layout, the atlas's for a generated one), written as `TANGENT`
    /// in each primitive's own coordinates, replacing the model's.
    pub tangents: Option<&'a [[f32; 4]]>,
}

/// The file names `write_gltf` gives a `.gltf`'s images beside it, by map: base colour,
/// normal, metallic-roughness.
pub fn image_names(path: &Path) -> [std::path::PathBuf; 3] {
    let stem = path
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    let dir = path.parent().unwrap_or(Path::new(""));
    [
        dir.join(format!("{stem}.png")),
        dir.join(format!("{stem}_normal.png")),
        dir.join(format!("{stem}_metallicRoughness.png")),
    ]
}

/// Writes `model` with the baked maps to `path` (`.glb` or `.gltf`, with its `.bin` and
/// images beside it, named by [`image_names`]) in the run's output set.
pub fn write_gltf(
    set: &mut OutputSet,
    path: &Path,
    model: &Model,
    layout: &Layout,
    textures: &Textures,
) -> Result<()> {
    let binary = match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("glb") => true,
        Some(e) if e.eq_ignore_ascii_case("gltf") => false,
        _ => bail!(
            "{}: the output model must end in .glb or .gltf",
            path.display()
        ),
    };
    let doc = &model.document;
    let mut root = doc.json.clone();
    let mut blob = Blob::default();
    merge_buffers(&mut root, doc, &mut blob)?;
    let (uv_set, prims) = match layout {
        Layout::Kept => (0, doc.parts.iter().map(|p| (p.mesh, p.primitive)).collect()),
        Layout::Generated {
            uvs,
            vertex_source,
            triangles,
        } => reindex(
            &mut root,
            doc,
            &mut blob,
            (uvs, vertex_source, triangles),
            textures.tangents,
            &model.normals,
        )?,
    };
    if let (Layout::Kept, Some(tangents)) = (layout, textures.tangents) {
        write_frames(&mut root, doc, &mut blob, tangents, &model.normals);
    }

    // The baked maps: clamped (charts never reach the border meaningfully), mipmapped.
    let stem = path
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    let names = image_names(path);
    let sampler = push_item(
        &mut root,
        "samplers",
        json!({ "magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071 }),
    );
    let maps = [
        (textures.base_colour, "sdf-bake"),
        (textures.normal, "sdf-bake normal"),
        (textures.metallic_roughness, "sdf-bake metallicRoughness"),
    ];
    let mut indices = [None; 3];
    let mut files: Vec<(&std::path::PathBuf, &[u8])> = Vec::new();
    for (k, (bytes, name)) in maps.into_iter().enumerate() {
        let Some(bytes) = bytes else { continue };
        let image = if binary {
            let view = blob.view(&mut root, bytes, None, None);
            json!({ "name": name, "bufferView": view, "mimeType": "image/png" })
        } else {
            let file = names[k]
                .file_name()
                .map(|f| f.to_string_lossy().into_owned());
            files.push((&names[k], bytes));
            json!({ "name": name, "uri": file })
        };
        let image = push_item(&mut root, "images", image);
        indices[k] = Some(push_item(
            &mut root,
            "textures",
            json!({ "sampler": sampler, "source": image }),
        ));
    }
    set_maps(&mut root, &prims, indices, uv_set);
    // What the maps and the new layout replaced, and the bytes behind it, leave the file.
    crate::prune::prune(&mut root, &mut blob);
    root["asset"]["generator"] = json!(concat!("sdf-bake ", env!("CARGO_PKG_VERSION")));

    let bin_name = format!("{stem}.bin");
    root["buffers"] = if binary {
        json!([{ "byteLength": blob.data.len() }])
    } else {
        json!([{ "byteLength": blob.data.len(), "uri": bin_name }])
    };
    let text = serde_json::to_vec(&root)?;
    if binary {
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0, // computed by the writer
            },
            json: text.into(),
            bin: Some(blob.data.as_slice().into()),
        };
        let bytes = glb
            .to_vec()
            .map_err(|e| anyhow::anyhow!("cannot encode GLB: {e}"))?;
        set.write(path, |f| f.write_all(&bytes))?;
    } else {
        let dir = path.parent().unwrap_or(Path::new(""));
        set.write(&dir.join(&bin_name), |f| f.write_all(&blob.data))?;
        for (file, bytes) in files {
            set.write(file, |f| f.write_all(bytes))?;
        }
        set.write(path, |f| f.write_all(&text))?;
    }
    Ok(())
}

/// Copies every input buffer into `blob` (8-byte aligned, so every accessor stays aligned)
/// and points the buffer views at buffer 0; images given by URI are embedded as views.
fn merge_buffers(root: &mut Value, doc: &Document, blob: &mut Blob) -> Result<()> {
    let offsets: Vec<usize> = doc.buffers.iter().map(|b| blob.push(b, 8)).collect();
    if let Some(views) = root.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for view in views {
            let buffer = view["buffer"]
                .as_u64()
                .context("buffer view without buffer")? as usize;
            let base = *offsets
                .get(buffer)
                .context("buffer view refers to a missing buffer")?;
            let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            view["buffer"] = json!(0);
            view["byteOffset"] = json!(base + offset);
        }
    }
    for (i, file) in doc.image_files.iter().enumerate() {
        if let Some((bytes, mime)) = file {
            let view = blob.view(root, bytes, None, None);
            let image = &mut root["images"][i];
            if let Some(obj) = image.as_object_mut() {
                obj.remove("uri");
                obj.insert("bufferView".into(), json!(view));
                obj.insert("mimeType".into(), json!(mime));
            }
        }
    }
    Ok(())
}

/// Rebuilds every scene primitive on the atlas's vertices: all attributes (and morph
/// targets) are gathered through `vertex_source`, the new UVs become `TEXCOORD_k`, indices
/// are rewritten. A mesh placed by several nodes is copied per extra node, since each
/// placement has its own part of the atlas. Returns the UV set `k` the baked texture uses
/// and the rebuilt primitives as (mesh, primitive) of the output.
fn reindex(
    root: &mut Value,
    doc: &Document,
    blob: &mut Blob,
    (uvs, vertex_source, triangles): (&[Vec2], &[u32], &[[u32; 3]]),
    tangents: Option<&[[f32; 4]]>,
    normals: &[Vec3],
) -> Result<(usize, Vec<(usize, usize)>)> {
    let uv_set = choose_uv_set(&doc.json, doc);
    let mut rebuilt = Vec::new();
    let mut mesh_of: HashMap<(usize, usize), usize> = HashMap::new(); // (node, mesh) → out mesh
    let mut owner: HashMap<usize, usize> = HashMap::new(); // mesh → first node
    let mut local = vec![u32::MAX; uvs.len()];
    for part in &doc.parts {
        let out_mesh = *mesh_of.entry((part.node, part.mesh)).or_insert_with(|| {
            let first = *owner.entry(part.mesh).or_insert(part.node);
            if first == part.node {
                part.mesh
            } else {
                let copy = root["meshes"][part.mesh].clone();
                let m = push_item(root, "meshes", copy);
                root["nodes"][part.node]["mesh"] = json!(m);
                m
            }
        });
        // New vertices of this part, in order of first use.
        let range =
            part.first_triangle as usize..(part.first_triangle + part.triangle_count) as usize;
        let mut picks: Vec<u32> = Vec::new(); // new local vertex → original local vertex
        let mut new_uvs: Vec<[f32; 2]> = Vec::new();
        let mut new_frames: Vec<([f32; 4], [f32; 3])> = Vec::new();
        let frame = Frame::of(part);
        let mut tris: Vec<[u32; 3]> = Vec::with_capacity(range.len());
        for t in &triangles[range.clone()] {
            let mut tri = [0u32; 3];
            for (k, &g) in t.iter().enumerate() {
                let g = g as usize;
                if local[g] == u32::MAX {
                    local[g] = picks.len() as u32;
                    let source = vertex_source[g];
                    if source < part.first_vertex || source >= part.first_vertex + part.vertex_count
                    {
                        bail!("internal error: an atlas vertex left its primitive");
                    }
                    picks.push(source - part.first_vertex);
                    new_uvs.push(uvs[g].to_array());
                    if let Some(t) = tangents {
                        new_frames
                            .push((frame.tangent(t[g]), frame.normal(normals[source as usize])));
                    }
                }
                tri[k] = local[g];
            }
            // Undo the loader's winding flip: the node transform still mirrors.
            tris.push(if part.flipped {
                [tri[0], tri[2], tri[1]]
            } else {
                tri
            });
        }
        let source_prim = &doc.json["meshes"][part.mesh]["primitives"][part.primitive];
        let mut prim = source_prim.clone();
        let mut attributes = serde_json::Map::new();
        if let Some(attrs) = source_prim["attributes"].as_object() {
            for (name, acc) in attrs {
                if *name == format!("TEXCOORD_{uv_set}")
                    || (tangents.is_some() && name == "TANGENT")
                {
                    continue;
                }
                let acc = acc.as_u64().context("attribute without accessor")? as usize;
                let new = gather(root, doc, blob, acc, &picks, name == "POSITION")
                    .with_context(|| format!("attribute {name}"))?;
                attributes.insert(name.clone(), json!(new));
            }
        }
        attributes.insert(
            format!("TEXCOORD_{uv_set}"),
            json!(blob.float_accessor(root, &new_uvs, false)),
        );
        if tangents.is_some() {
            let t: Vec<[f32; 4]> = new_frames.iter().map(|f| f.0).collect();
            attributes.insert(
                "TANGENT".into(),
                json!(blob.float_accessor(root, &t, false)),
            );
            if !part.has_normals {
                let n: Vec<[f32; 3]> = new_frames.iter().map(|f| f.1).collect();
                attributes.insert("NORMAL".into(), json!(blob.float_accessor(root, &n, false)));
            }
        }
        prim["attributes"] = Value::Object(attributes);
        if let Some(targets) = source_prim.get("targets").and_then(Value::as_array) {
            let mut new_targets = Vec::new();
            for target in targets {
                let mut t = serde_json::Map::new();
                for (name, acc) in target.as_object().into_iter().flatten() {
                    // Tangent deltas belonged to the replaced tangents.
                    if tangents.is_some() && name == "TANGENT" {
                        continue;
                    }
                    let acc = acc.as_u64().context("morph target without accessor")? as usize;
                    let new = gather(root, doc, blob, acc, &picks, name == "POSITION")
                        .with_context(|| format!("morph target {name}"))?;
                    t.insert(name.clone(), json!(new));
                }
                new_targets.push(Value::Object(t));
            }
            prim["targets"] = Value::Array(new_targets);
        }
        prim["indices"] = json!(blob.index_accessor(root, &tris));
        // The reader triangulated strips and fans; the new indices list triangles.
        if let Some(p) = prim.as_object_mut() {
            p.remove("mode");
        }
        root["meshes"][out_mesh]["primitives"][part.primitive] = prim;
        rebuilt.push((out_mesh, part.primitive));
        // Clear this part's marks (its own vertices only, so the loop stays linear).
        for t in &triangles[range] {
            for &v in t {
                local[v as usize] = u32::MAX;
            }
        }
    }
    Ok((uv_set, rebuilt))
}

/// `TEXCOORD_0` unless another texture of an affected material samples set 0 (a normal map,
/// say), in which case the atlas gets the next free set so that texture keeps its layout.
fn choose_uv_set(json: &Value, doc: &Document) -> usize {
    let materials = affected_materials(json, doc);
    let uses_set_0 = materials.iter().any(|&m| {
        let mat = &json["materials"][m];
        let infos = [
            &mat["normalTexture"],
            &mat["occlusionTexture"],
            &mat["emissiveTexture"],
            &mat["pbrMetallicRoughness"]["metallicRoughnessTexture"],
        ];
        infos
            .iter()
            .any(|i| i.is_object() && i.get("texCoord").and_then(Value::as_u64).unwrap_or(0) == 0)
    });
    if !uses_set_0 {
        return 0;
    }
    doc.parts
        .iter()
        .map(|p| {
            json["meshes"][p.mesh]["primitives"][p.primitive]["attributes"]
                .as_object()
                .map_or(0, |a| {
                    a.keys().filter(|k| k.starts_with("TEXCOORD_")).count()
                })
        })
        .max()
        .unwrap_or(0)
}

/// Materials used by the model's triangle primitives.
fn affected_materials(json: &Value, doc: &Document) -> BTreeSet<usize> {
    doc.parts
        .iter()
        .filter_map(|p| json["meshes"][p.mesh]["primitives"][p.primitive]["material"].as_u64())
        .map(|m| m as usize)
        .collect()
}

/// Makes the baked maps (texture indices: base colour, normal, metallic-roughness) those of
/// the materials of `prims` (base colour with a white factor, keeping alpha; metallic and
/// roughness factors 1; normal scale 1); primitives without a material get a new one.
fn set_maps(
    root: &mut Value,
    prims: &[(usize, usize)],
    [base, normal, mr]: [Option<usize>; 3],
    uv_set: usize,
) {
    let mut new_material = None;
    let mut materials = BTreeSet::new();
    for &(m, p) in prims {
        match root["meshes"][m]["primitives"][p]["material"].as_u64() {
            Some(mat) => {
                materials.insert(mat as usize);
            }
            None => {
                let mat = *new_material.get_or_insert_with(|| {
                    push_item(
                        root,
                        "materials",
                        json!({ "name": "sdf-bake", "pbrMetallicRoughness": { "metallicFactor": 0.0, "roughnessFactor": 0.8 } }),
                    )
                });
                root["meshes"][m]["primitives"][p]["material"] = json!(mat);
                materials.insert(mat);
            }
        }
    }
    let info = |texture: usize| {
        if uv_set == 0 {
            json!({ "index": texture })
        } else {
            json!({ "index": texture, "texCoord": uv_set })
        }
    };
    for m in materials {
        let mat = &mut root["materials"][m];
        if !mat["pbrMetallicRoughness"].is_object() {
            mat["pbrMetallicRoughness"] = json!({});
        }
        if let Some(t) = normal {
            let mut i = info(t);
            i["scale"] = json!(1.0);
            mat["normalTexture"] = i;
        }
        let pbr = &mut mat["pbrMetallicRoughness"];
        if let Some(t) = base {
            let alpha = pbr["baseColorFactor"][3].as_f64().unwrap_or(1.0);
            pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, alpha]);
            pbr["baseColorTexture"] = info(t);
        }
        if let Some(t) = mr {
            pbr["metallicFactor"] = json!(1.0);
            pbr["roughnessFactor"] = json!(1.0);
            pbr["metallicRoughnessTexture"] = info(t);
        }
    }
}

/// A primitive's transform for directions: tangents go through the inverse of its linear
/// part, normals through the transpose (the inverse of the inverse transpose), and a
/// mirroring transform flips the bitangent sign.
struct Frame {
    inverse: Mat3,
    transpose: Mat3,
    mirror: bool,
}

impl Frame {
    fn of(part: &crate::document::Part) -> Frame {
        let m = Mat3::from_mat4(part.world);
        let ok = m.determinant().is_finite() && m.determinant().abs() > 1e-30;
        Frame {
            inverse: if ok { m.inverse() } else { Mat3::IDENTITY },
            transpose: if ok { m.transpose() } else { Mat3::IDENTITY },
            mirror: m.determinant() < 0.0,
        }
    }

    fn tangent(&self, t: [f32; 4]) -> [f32; 4] {
        let v = (self.inverse * Vec3::new(t[0], t[1], t[2])).normalize_or_zero();
        let v = if v == Vec3::ZERO || !v.is_finite() {
            Vec3::X
        } else {
            v
        };
        [v.x, v.y, v.z, if self.mirror { -t[3] } else { t[3] }]
    }

    fn normal(&self, n: Vec3) -> [f32; 3] {
        crate::document::unit(self.transpose * n).to_array()
    }
}

/// For a kept layout: `TANGENT` (and `NORMAL` where a primitive has none) on every primitive
/// the model's triangles use, from `tangents` and `normals` per model vertex (world space),
/// replacing any the file had (and morph targets' tangent deltas). A primitive placed by
/// several nodes takes its first placement's frame.
fn write_frames(
    root: &mut Value,
    doc: &Document,
    blob: &mut Blob,
    tangents: &[[f32; 4]],
    normals: &[Vec3],
) {
    let mut done = BTreeSet::new();
    for part in &doc.parts {
        if !done.insert((part.mesh, part.primitive)) {
            continue;
        }
        let frame = Frame::of(part);
        let range = part.first_vertex as usize..(part.first_vertex + part.vertex_count) as usize;
        let t: Vec<[f32; 4]> = tangents[range.clone()]
            .iter()
            .map(|&t| frame.tangent(t))
            .collect();
        let tangent = blob.float_accessor(root, &t, false);
        let normal = (!part.has_normals).then(|| {
            let n: Vec<[f32; 3]> = normals[range].iter().map(|&n| frame.normal(n)).collect();
            blob.float_accessor(root, &n, false)
        });
        let prim = &mut root["meshes"][part.mesh]["primitives"][part.primitive];
        prim["attributes"]["TANGENT"] = json!(tangent);
        if let Some(n) = normal {
            prim["attributes"]["NORMAL"] = json!(n);
        }
        if let Some(targets) = prim.get_mut("targets").and_then(Value::as_array_mut) {
            for target in targets {
                if let Some(t) = target.as_object_mut() {
                    t.remove("TANGENT");
                }
            }
        }
    }
}

/// Bytes per component of a glTF component type.
fn component_size(kind: u64) -> Option<usize> {
    match kind {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

/// Components per element of an accessor type.
fn component_count(kind: &str) -> Option<usize> {
    Some(match kind {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => return None,
    })
}

/// Copies the elements `picks` of input accessor `acc` into a new vertex accessor (elements
/// padded to 4 bytes as vertex attributes require), returning its index. Float accessors
/// get fresh bounds when `bounds` (positions must have them); other bounds are dropped, since
/// the subset may not reach them.
fn gather(
    root: &mut Value,
    doc: &Document,
    blob: &mut Blob,
    acc: usize,
    picks: &[u32],
    bounds: bool,
) -> Result<usize> {
    let a = &doc.json["accessors"][acc];
    if a.is_null() {
        bail!("accessor {acc} does not exist");
    }
    if a.get("sparse").is_some() {
        bail!(
            "accessor {acc} is sparse; re-indexing sparse accessors for a new atlas is not supported"
        );
    }
    let kind = a["componentType"].as_u64().unwrap_or(0);
    let size = component_size(kind).context("unknown component type")?;
    let comps = component_count(a["type"].as_str().unwrap_or("")).context("unknown type")?;
    let count = a["count"].as_u64().unwrap_or(0) as usize;
    let elem = size * comps;
    let padded = elem.div_ceil(4) * 4;
    let mut out = vec![0u8; padded * picks.len()];
    if let Some(view) = a.get("bufferView").and_then(Value::as_u64) {
        let v = &doc.json["bufferViews"][view as usize];
        let buffer = v["buffer"].as_u64().unwrap_or(0) as usize;
        let data = doc.buffers.get(buffer).context("missing buffer")?;
        let start = v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize
            + a.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let stride = v
            .get("byteStride")
            .and_then(Value::as_u64)
            .map_or(elem, |s| s as usize);
        for (i, &p) in picks.iter().enumerate() {
            let p = p as usize;
            if p >= count {
                bail!("vertex {p} beyond accessor {acc}'s {count} elements");
            }
            let from = start + p * stride;
            let src = data
                .get(from..from + elem)
                .context("accessor reads past the end of its buffer")?;
            out[i * padded..i * padded + elem].copy_from_slice(src);
        }
    }
    let view = blob.view(root, &out, Some(padded), Some(ARRAY_BUFFER));
    let mut new = json!({
        "bufferView": view,
        "componentType": kind,
        "count": picks.len(),
        "type": a["type"],
    });
    if a.get("normalized").and_then(Value::as_bool) == Some(true) {
        new["normalized"] = json!(true);
    }
    if bounds && kind == 5126 {
        let mut lo = vec![f32::INFINITY; comps];
        let mut hi = vec![f32::NEG_INFINITY; comps];
        for e in out.chunks_exact(padded) {
            for k in 0..comps {
                let x = f32::from_le_bytes(e[4 * k..4 * k + 4].try_into().expect("4 bytes"));
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
        if !picks.is_empty() {
            new["min"] = json!(lo);
            new["max"] = json!(hi);
        }
    }
    Ok(push_item(root, "accessors", new))
}
