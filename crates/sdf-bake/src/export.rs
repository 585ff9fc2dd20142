//! Writing the baked model as glTF 2.0: the input document with everything kept (nodes,
//! materials, normals, animation, extensions), the baked texture set as the base colour of
//! every material the model's triangles use and, where an atlas was generated, re-indexed
//! primitives carrying the new texture coordinates. `.glb` embeds everything; `.gltf` writes
//! `.bin` and `.png` beside it.

use crate::document::{ARRAY_BUFFER, Blob, Document, push_item};
use crate::load::Model;
use anyhow::{Context, Result, bail};
use glam::Vec2;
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
        uvs: &'a [Vec2],
        vertex_source: &'a [u32],
        triangles: &'a [[u32; 3]],
    },
}

/// Writes `model` with the baked texture (`png`: encoded PNG bytes) to `path` (`.glb` or
/// `.gltf`, with its `.bin` and `.png` beside it) in the run's output set.
pub fn write_gltf(
    set: &mut OutputSet,
    path: &Path,
    model: &Model,
    layout: &Layout,
    png: &[u8],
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
        } => reindex(&mut root, doc, &mut blob, uvs, vertex_source, triangles)?,
    };

    // The baked texture: clamped (charts never reach the border meaningfully), mipmapped.
    let stem = path
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    let png_name = format!("{stem}.png");
    let image = if binary {
        let view = blob.view(&mut root, png, None, None);
        json!({ "name": "sdf-bake", "bufferView": view, "mimeType": "image/png" })
    } else {
        json!({ "name": "sdf-bake", "uri": png_name })
    };
    let image = push_item(&mut root, "images", image);
    let sampler = push_item(
        &mut root,
        "samplers",
        json!({ "magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071 }),
    );
    let texture = push_item(
        &mut root,
        "textures",
        json!({ "sampler": sampler, "source": image }),
    );
    set_base_colour(&mut root, &prims, texture, uv_set);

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
        set.write(&dir.join(&png_name), |f| f.write_all(png))?;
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
    uvs: &[Vec2],
    vertex_source: &[u32],
    triangles: &[[u32; 3]],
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
                if *name == format!("TEXCOORD_{uv_set}") {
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
        prim["attributes"] = Value::Object(attributes);
        if let Some(targets) = source_prim.get("targets").and_then(Value::as_array) {
            let mut new_targets = Vec::new();
            for target in targets {
                let mut t = serde_json::Map::new();
                for (name, acc) in target.as_object().into_iter().flatten() {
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

/// Makes the baked texture the base colour of the materials of `prims` (with a white
/// factor, keeping alpha); primitives without a material get a new one.
fn set_base_colour(root: &mut Value, prims: &[(usize, usize)], texture: usize, uv_set: usize) {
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
    for m in materials {
        let mat = &mut root["materials"][m];
        if !mat["pbrMetallicRoughness"].is_object() {
            mat["pbrMetallicRoughness"] = json!({});
        }
        let pbr = &mut mat["pbrMetallicRoughness"];
        let alpha = pbr["baseColorFactor"][3].as_f64().unwrap_or(1.0);
        pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, alpha]);
        pbr["baseColorTexture"] = if uv_set == 0 {
            json!({ "index": texture })
        } else {
            json!({ "index": texture, "texCoord": uv_set })
        };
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
