//! Drops what the baked model no longer uses: the accessors of re-indexed primitives, the
//! replaced base-colour texture with its image and sampler, and the buffer bytes behind
//! them (what the Khronos validator reports as `UNUSED_OBJECT`). References are found by
//! the glTF 2.0 schema; a file using an extension outside [`KNOWN`] is left as it is, since
//! that extension may refer to objects in ways this module cannot see.

use crate::document::Blob;
use serde_json::{Value, json};

/// Extensions whose references to accessors, views, textures, images and samplers are all
/// covered below (material extensions refer to textures through `…Texture.index`).
const KNOWN: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_dispersion",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_iridescence",
    "KHR_materials_sheen",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_variants",
    "KHR_materials_volume",
    "KHR_mesh_quantization",
    "KHR_texture_basisu",
    "KHR_texture_transform",
    "EXT_mesh_gpu_instancing",
    "EXT_texture_avif",
    "EXT_texture_webp",
];

/// The object arrays pruned, in the order their references are resolved (an object's
/// references are counted only once it is itself kept).
const KINDS: [&str; 5] = ["textures", "images", "samplers", "accessors", "bufferViews"];

/// Removes unreferenced textures, images, samplers, accessors and buffer views from `root`,
/// renumbers the references to those kept, and rewrites `blob` with the kept views' bytes
/// only (each at its old offset modulo 8, so accessor alignment is unchanged). Returns how
/// many objects were removed; 0 (and nothing changed) for a file with unknown extensions.
pub fn prune(root: &mut Value, blob: &mut Blob) -> usize {
    let unknown = root["extensionsUsed"]
        .as_array()
        .into_iter()
        .flatten()
        .any(|e| !e.as_str().is_some_and(|e| KNOWN.contains(&e)));
    if unknown {
        return 0;
    }
    let mut used: Vec<Vec<bool>> = KINDS.iter().map(|k| vec![false; len(root, k)]).collect();
    // Roots: what meshes, nodes, materials, skins and animations refer to (none of them is
    // pruned, so these paths stay valid while the pruned arrays shrink).
    let mut sites = Vec::new();
    root_sites(root, &mut sites);
    for (kind, path) in &sites {
        if let Some(i) = root.pointer(path).and_then(Value::as_u64) {
            mark(&mut used, kind, i as usize);
        }
    }
    // Then the chains: texture → image, sampler; image → view; accessor → view.
    for (k, kind) in KINDS.iter().enumerate() {
        for i in 0..used[k].len() {
            if used[k][i] {
                for (target, j) in references(&root[*kind][i], kind) {
                    mark(&mut used, target, j);
                }
            }
        }
    }
    let removed: usize = used.iter().flatten().filter(|&&u| !u).count();
    if removed == 0 {
        return 0;
    }
    // New indices, then the arrays filtered and every reference renumbered.
    let remap: Vec<Vec<Option<usize>>> = used
        .iter()
        .map(|u| {
            let mut next = 0;
            u.iter()
                .map(|&keep| {
                    keep.then(|| {
                        next += 1;
                        next - 1
                    })
                })
                .collect()
        })
        .collect();
    for (k, kind) in KINDS.iter().enumerate() {
        if let Some(items) = root[*kind].as_array_mut() {
            let mut i = 0;
            items.retain(|_| {
                i += 1;
                used[k][i - 1]
            });
        }
    }
    let new_index = |kind: &str, i: usize| -> usize {
        let k = KINDS
            .iter()
            .position(|&x| x == kind)
            .expect("a pruned kind");
        remap[k][i].expect("references go to kept objects")
    };
    for (kind, path) in &sites {
        if let Some(v) = root.pointer_mut(path)
            && let Some(i) = v.as_u64()
        {
            *v = json!(new_index(kind, i as usize));
        }
    }
    for kind in KINDS {
        for i in 0..len(root, kind) {
            let object = &mut root[kind][i];
            for (target, slot) in slots(object, kind) {
                if let Some(v) = object.pointer_mut(&slot)
                    && let Some(j) = v.as_u64()
                {
                    *v = json!(new_index(target, j as usize));
                }
            }
        }
    }
    compact(root, blob);
    removed
}

/// How many objects `root[kind]` holds.
fn len(root: &Value, kind: &str) -> usize {
    root[kind].as_array().map_or(0, Vec::len)
}

fn mark(used: &mut [Vec<bool>], kind: &str, i: usize) {
    if let Some(k) = KINDS.iter().position(|&x| x == kind)
        && let Some(u) = used[k].get_mut(i)
    {
        *u = true;
    }
}

/// JSON pointers of every reference slot outside the pruned arrays, with the kind each
/// refers to: primitive attributes, indices and morph targets, instancing attributes,
/// inverse bind matrices, animation samplers, and every `…Texture` object's `index` in a
/// material (extensions included).
fn root_sites(root: &Value, out: &mut Vec<(&'static str, String)>) {
    let each = |v: &Value| v.as_array().map_or(0, Vec::len);
    let keys = |v: &Value| -> Vec<String> {
        v.as_object()
            .map_or(Vec::new(), |o| o.keys().cloned().collect())
    };
    for m in 0..each(&root["meshes"]) {
        for p in 0..each(&root["meshes"][m]["primitives"]) {
            let prim = &root["meshes"][m]["primitives"][p];
            let base = format!("/meshes/{m}/primitives/{p}");
            for name in keys(&prim["attributes"]) {
                out.push(("accessors", format!("{base}/attributes/{}", escape(&name))));
            }
            out.push(("accessors", format!("{base}/indices")));
            for t in 0..each(&prim["targets"]) {
                for name in keys(&prim["targets"][t]) {
                    out.push(("accessors", format!("{base}/targets/{t}/{}", escape(&name))));
                }
            }
        }
    }
    for n in 0..each(&root["nodes"]) {
        let base = format!("/nodes/{n}/extensions/EXT_mesh_gpu_instancing/attributes");
        for name in keys(root.pointer(&base).unwrap_or(&Value::Null)) {
            out.push(("accessors", format!("{base}/{}", escape(&name))));
        }
    }
    for s in 0..each(&root["skins"]) {
        out.push(("accessors", format!("/skins/{s}/inverseBindMatrices")));
    }
    for a in 0..each(&root["animations"]) {
        for s in 0..each(&root["animations"][a]["samplers"]) {
            for key in ["input", "output"] {
                out.push(("accessors", format!("/animations/{a}/samplers/{s}/{key}")));
            }
        }
    }
    for m in 0..each(&root["materials"]) {
        texture_infos(&root["materials"][m], &format!("/materials/{m}"), out);
    }
}

/// Every `{"…Texture": {"index": i}}` under a material, extensions included.
fn texture_infos(v: &Value, path: &str, out: &mut Vec<(&'static str, String)>) {
    let Some(obj) = v.as_object() else { return };
    for (key, child) in obj {
        let at = format!("{path}/{}", escape(key));
        if key.ends_with("Texture") && child.get("index").is_some() {
            out.push(("textures", format!("{at}/index")));
        }
        texture_infos(child, &at, out);
    }
}

/// A JSON-pointer segment for `key` (RFC 6901).
fn escape(key: &str) -> String {
    key.replace('~', "~0").replace('/', "~1")
}

/// The reference slots of an object of a pruned `kind`: `(kind referred to, JSON pointer
/// relative to the object)`.
fn slots(object: &Value, kind: &str) -> Vec<(&'static str, String)> {
    let mut slots = Vec::new();
    match kind {
        "textures" => {
            slots.push(("images", "/source".to_string()));
            slots.push(("samplers", "/sampler".to_string()));
            for name in object["extensions"]
                .as_object()
                .into_iter()
                .flat_map(|o| o.keys())
            {
                slots.push(("images", format!("/extensions/{}/source", escape(name))));
            }
        }
        "images" => slots.push(("bufferViews", "/bufferView".into())),
        "accessors" => {
            slots.push(("bufferViews", "/bufferView".into()));
            slots.push(("bufferViews", "/sparse/indices/bufferView".into()));
            slots.push(("bufferViews", "/sparse/values/bufferView".into()));
        }
        _ => {}
    }
    slots
}

/// The `(kind, index)` references an object of a pruned `kind` holds.
fn references(object: &Value, kind: &str) -> Vec<(&'static str, usize)> {
    slots(object, kind)
        .into_iter()
        .filter_map(|(target, slot)| Some((target, object.pointer(&slot)?.as_u64()? as usize)))
        .collect()
}

/// Rewrites `blob` with the bytes of the remaining buffer views only, in their order.
fn compact(root: &mut Value, blob: &mut Blob) {
    let Some(views) = root["bufferViews"].as_array_mut() else {
        blob.data.clear();
        return;
    };
    let old = std::mem::take(&mut blob.data);
    for view in views {
        let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
        let length = view["byteLength"].as_u64().unwrap_or(0) as usize;
        let bytes = old.get(offset..offset + length).unwrap_or(&[]);
        // Same offset modulo 8: accessors inside keep their alignment.
        while blob.data.len() % 8 != offset % 8 {
            blob.data.push(0);
        }
        view["byteOffset"] = json!(blob.data.len());
        blob.data.extend_from_slice(bytes);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file with two textures (one unused), three accessors (one unused) on three views.
    fn sample() -> (Value, Blob) {
        let root = json!({
            "asset": { "version": "2.0" },
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": 2 }, "indices": 0,
                                           "material": 0 }] }],
            "materials": [{ "pbrMetallicRoughness": { "baseColorTexture": { "index": 1 } },
                            "extensions": { "KHR_materials_clearcoat":
                                { "clearcoatTexture": { "index": 1 } } } }],
            "textures": [{ "source": 0, "sampler": 0 }, { "source": 1 }],
            "images": [{ "bufferView": 1, "mimeType": "image/png" }, { "uri": "b.png" }],
            "samplers": [{}],
            "accessors": [
                { "bufferView": 0, "componentType": 5125, "count": 3, "type": "SCALAR" },
                { "bufferView": 1, "componentType": 5126, "count": 1, "type": "SCALAR" },
                { "bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC3" }
            ],
            "bufferViews": [
                { "buffer": 0, "byteOffset": 0, "byteLength": 12 },
                { "buffer": 0, "byteOffset": 12, "byteLength": 4 },
                { "buffer": 0, "byteOffset": 20, "byteLength": 36 }
            ]
        });
        let blob = Blob {
            data: (0..56u8).collect(),
        };
        (root, blob)
    }

    #[test]
    fn unused_objects_go_and_references_follow() {
        let (mut root, mut blob) = sample();
        // Unused: texture 0, its image 0 and sampler 0, accessor 1, and view 1 (used only
        // by image 0 and accessor 1).
        assert_eq!(prune(&mut root, &mut blob), 5);
        assert_eq!(root["textures"], json!([{ "source": 0 }]));
        assert_eq!(root["images"], json!([{ "uri": "b.png" }]));
        assert_eq!(root["samplers"], json!([]));
        let prim = &root["meshes"][0]["primitives"][0];
        assert_eq!(
            (
                prim["indices"].as_u64(),
                prim["attributes"]["POSITION"].as_u64()
            ),
            (Some(0), Some(1))
        );
        assert_eq!(root["accessors"][1]["bufferView"], 1);
        let mat = &root["materials"][0];
        assert_eq!(mat["pbrMetallicRoughness"]["baseColorTexture"]["index"], 0);
        assert_eq!(
            mat["extensions"]["KHR_materials_clearcoat"]["clearcoatTexture"]["index"],
            0
        );
        // The kept bytes, each view at its old offset modulo 8.
        let views = root["bufferViews"].as_array().unwrap();
        assert_eq!(views.len(), 2);
        let offset = |v: usize| views[v]["byteOffset"].as_u64().unwrap() as usize;
        assert_eq!(
            &blob.data[offset(0)..offset(0) + 12],
            &(0..12u8).collect::<Vec<_>>()[..]
        );
        assert_eq!(offset(1) % 8, 20 % 8);
        assert_eq!(
            &blob.data[offset(1)..offset(1) + 36],
            &(20..56u8).collect::<Vec<_>>()[..]
        );
        // Nothing left to drop the second time.
        assert_eq!(prune(&mut root, &mut blob), 0);
    }

    #[test]
    fn an_unknown_extension_keeps_everything() {
        let (mut root, mut blob) = sample();
        root["extensionsUsed"] = json!(["VENDOR_private_refs"]);
        let before = (root.clone(), blob.data.clone());
        assert_eq!(prune(&mut root, &mut blob), 0);
        assert_eq!((root, blob.data), before);
    }
}
