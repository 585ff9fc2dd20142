//! Decoding compressed geometry (`KHR_draco_mesh_compression`, `EXT_meshopt_compression`)
//! into plain buffers, so that the rest of the crate, and the bake that writes the document
//! out again, see an equivalent uncompressed glTF.
//!
//! The JSON is edited as a [`serde_json::Value`] (unknown extensions survive): decoded bytes
//! go to one new buffer at the end, decoded Draco accessors and meshopt buffer views are
//! pointed at new plain views over it, meshopt fallback buffers (which hold no data) are
//! removed, and both extensions leave `extensionsUsed`/`extensionsRequired`. Every size a
//! compressed stream declares is checked against this crate's limits before anything is
//! allocated for it.

use crate::check::{MAX_TRIANGLES, MAX_VERTICES};
use crate::error::{Error, Result};
use serde_json::{Map, Value, json};
use std::collections::HashSet;

/// The Draco mesh compression extension.
pub const DRACO: &str = "KHR_draco_mesh_compression";
/// The meshoptimizer buffer view compression extension.
pub const MESHOPT: &str = "EXT_meshopt_compression";

/// Most bytes the decoded data of one file may take (the same as one buffer may).
const MAX_DECODED_BYTES: u64 = sdf_io::limits::MODEL;

/// Most attributes a Draco stream may carry, and most components one may have (glTF's
/// largest type, MAT4, has 16).
const MAX_DRACO_ATTRIBUTES: usize = 32;
const MAX_DRACO_COMPONENTS: usize = 16;

/// Most levels of nested Draco metadata (the decoder itself allows 1000).
const MAX_METADATA_DEPTH: usize = 32;

/// Whether a buffer of the JSON is a meshopt fallback buffer (no data of its own).
pub fn is_fallback(buffer: &Value) -> bool {
    buffer["extensions"][MESHOPT]["fallback"] == Value::Bool(true)
}

/// Decodes every Draco primitive and meshopt buffer view of `json` into a new buffer
/// appended to `buffers` (indexed like `json["buffers"]`; fallback buffers empty), and
/// rewrites `json` to describe the uncompressed file.
pub fn decode(json: &mut Value, buffers: &mut Vec<Vec<u8>>) -> Result<()> {
    let mut out = Output {
        data: Vec::new(),
        new_buffer: buffers.len(),
        views: Vec::new(),
        first_view: array(json, "bufferViews").len(),
    };
    decode_meshopt_views(json, buffers, &mut out)?;
    decode_draco_primitives(json, buffers, &mut out)?;
    // Views over the decoded data, then the new buffer itself.
    let obj = object(json)?;
    let views = obj
        .entry("bufferViews")
        .or_insert_with(|| Value::Array(Vec::new()));
    let Value::Array(views) = views else {
        return Err(malformed("`bufferViews` is not an array"));
    };
    views.append(&mut out.views);
    pad4(&mut out.data);
    if !out.data.is_empty() {
        let Value::Array(bufs) = obj
            .entry("buffers")
            .or_insert_with(|| Value::Array(Vec::new()))
        else {
            return Err(malformed("`buffers` is not an array"));
        };
        bufs.push(json!({ "byteLength": out.data.len(), "name": "decoded geometry" }));
        buffers.push(out.data);
    }
    remove_fallback_buffers(json, buffers)?;
    for key in ["extensionsUsed", "extensionsRequired"] {
        if let Some(Value::Array(names)) = json.get_mut(key) {
            names.retain(|e| e != DRACO && e != MESHOPT);
            if names.is_empty() {
                object(json)?.remove(key);
            }
        }
    }
    Ok(())
}

/// The decoded bytes and the plain views over them, collected while decoding.
struct Output {
    data: Vec<u8>,
    /// The index the decoded buffer will have.
    new_buffer: usize,
    /// New buffer views, to be appended after the file's own.
    views: Vec<Value>,
    /// How many views the file had (the index of the first new one).
    first_view: usize,
}

impl Output {
    /// Bytes still allowed under [`MAX_DECODED_BYTES`].
    fn budget(&self) -> u64 {
        MAX_DECODED_BYTES.saturating_sub(self.data.len() as u64)
    }

    /// Appends `bytes` (4-byte aligned) and returns a plain view object over them.
    fn push(&mut self, bytes: &[u8], stride: Option<usize>) -> Value {
        pad4(&mut self.data);
        let mut view = json!({
            "buffer": self.new_buffer,
            "byteOffset": self.data.len(),
            "byteLength": bytes.len(),
        });
        if let Some(s) = stride {
            view["byteStride"] = json!(s);
        }
        self.data.extend_from_slice(bytes);
        view
    }

    /// Appends `bytes` as a new view and returns its index.
    fn push_view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
        let view = self.push(bytes, stride);
        self.views.push(view);
        self.first_view + self.views.len() - 1
    }
}

fn pad4(data: &mut Vec<u8>) {
    while data.len() % 4 != 0 {
        data.push(0);
    }
}

fn malformed(what: impl std::fmt::Display) -> Error {
    Error::Malformed(format!("malformed glTF: {what}"))
}

fn object(json: &mut Value) -> Result<&mut Map<String, Value>> {
    json.as_object_mut()
        .ok_or_else(|| malformed("the JSON is not an object"))
}

fn array<'a>(json: &'a Value, key: &str) -> &'a [Value] {
    json.get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

/// A non-negative integer field, if present.
fn index(v: &Value, key: &str, what: &str) -> Result<Option<usize>> {
    match v.get(key) {
        None => Ok(None),
        Some(n) => n
            .as_u64()
            .and_then(|n| usize::try_from(n).ok())
            .map(Some)
            .ok_or_else(|| malformed(format!("{what}: `{key}` is not a non-negative integer"))),
    }
}

fn required(v: &Value, key: &str, what: &str) -> Result<usize> {
    index(v, key, what)?.ok_or_else(|| malformed(format!("{what} has no `{key}`")))
}

/// The bytes `byteOffset..+byteLength` of `buffer`, checked to lie inside it.
fn slice<'a>(
    buffers: &'a [Vec<u8>],
    buffer: usize,
    offset: usize,
    length: usize,
    what: &str,
) -> Result<&'a [u8]> {
    let data = buffers.get(buffer).ok_or_else(|| {
        malformed(format!(
            "{what} names buffer {buffer}, which does not exist"
        ))
    })?;
    offset
        .checked_add(length)
        .and_then(|end| data.get(offset..end))
        .ok_or_else(|| {
            malformed(format!(
                "{what} (offset {offset}, length {length}) reaches past the end of buffer {buffer} ({} bytes{})",
                data.len(),
                if data.is_empty() { ", a fallback buffer without data?" } else { "" }
            ))
        })
}

/// The bytes a buffer view covers.
fn view_bytes<'a>(
    json: &Value,
    buffers: &'a [Vec<u8>],
    view: usize,
    what: &str,
) -> Result<&'a [u8]> {
    let v = array(json, "bufferViews").get(view).ok_or_else(|| {
        malformed(format!(
            "{what} names buffer view {view}, which does not exist"
        ))
    })?;
    let w = format!("buffer view {view}");
    slice(
        buffers,
        required(v, "buffer", &w)?,
        index(v, "byteOffset", &w)?.unwrap_or(0),
        required(v, "byteLength", &w)?,
        &w,
    )
}

// ---------------------------------------------------------------------------------------
// EXT_meshopt_compression

/// A meshopt buffer view's compression parameters, checked.
struct MeshoptView {
    buffer: usize,
    offset: usize,
    length: usize,
    stride: usize,
    count: usize,
    mode: Mode,
    filter: Filter,
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Attributes,
    Triangles,
    Indices,
}

#[derive(Clone, Copy, PartialEq)]
enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
}

fn decode_meshopt_views(json: &mut Value, buffers: &[Vec<u8>], out: &mut Output) -> Result<()> {
    let count = array(json, "bufferViews").len();
    for v in 0..count {
        let Some(ext) = json["bufferViews"][v]
            .get("extensions")
            .and_then(|e| e.get(MESHOPT))
        else {
            continue;
        };
        let what = format!("buffer view {v} ({MESHOPT})");
        let params = meshopt_params(ext, &what)?;
        let size = params.count as u64 * params.stride as u64;
        if size > out.budget() {
            return Err(malformed(format!(
                "{what} decodes to {size} bytes, more than the {MAX_DECODED_BYTES} a file may decode to"
            )));
        }
        let source = slice(buffers, params.buffer, params.offset, params.length, &what)?;
        let decoded =
            meshopt_decode(source, &params).map_err(|e| malformed(format!("{what}: {e}")))?;
        let plain = out.push(&decoded, None);
        let view = &mut json["bufferViews"][v];
        for key in ["buffer", "byteOffset", "byteLength"] {
            view[key] = plain[key].clone();
        }
        if let Some(Value::Object(exts)) = view.get_mut("extensions") {
            exts.remove(MESHOPT);
            if exts.is_empty() {
                object(view)?.remove("extensions");
            }
        }
    }
    Ok(())
}

fn meshopt_params(ext: &Value, what: &str) -> Result<MeshoptView> {
    let mode = match ext.get("mode").and_then(Value::as_str) {
        Some("ATTRIBUTES") => Mode::Attributes,
        Some("TRIANGLES") => Mode::Triangles,
        Some("INDICES") => Mode::Indices,
        other => return Err(malformed(format!("{what}: unknown mode {other:?}"))),
    };
    let filter = match ext.get("filter").and_then(Value::as_str) {
        None | Some("NONE") => Filter::None,
        Some("OCTAHEDRAL") => Filter::Octahedral,
        Some("QUATERNION") => Filter::Quaternion,
        Some("EXPONENTIAL") => Filter::Exponential,
        Some(other) => return Err(malformed(format!("{what}: unknown filter `{other}`"))),
    };
    let p = MeshoptView {
        buffer: required(ext, "buffer", what)?,
        offset: index(ext, "byteOffset", what)?.unwrap_or(0),
        length: required(ext, "byteLength", what)?,
        stride: required(ext, "byteStride", what)?,
        count: required(ext, "count", what)?,
        mode,
        filter,
    };
    let limit = match mode {
        Mode::Attributes => MAX_VERTICES,
        Mode::Triangles | Mode::Indices => 3 * MAX_TRIANGLES,
    };
    if p.count as u64 > limit {
        return Err(malformed(format!(
            "{what}: count {} is more than the {limit} elements a scene may hold",
            p.count
        )));
    }
    // The extension's rules, which the reference decoder asserts (a C++ abort) rather than
    // checks: they must hold before it is called.
    let stride_ok = match (mode, filter) {
        (Mode::Attributes, Filter::None | Filter::Exponential) => {
            p.stride % 4 == 0 && (4..=256).contains(&p.stride)
        }
        (Mode::Attributes, Filter::Octahedral) => p.stride == 4 || p.stride == 8,
        (Mode::Attributes, Filter::Quaternion) => p.stride == 8,
        (_, Filter::None) => p.stride == 2 || p.stride == 4,
        (_, _) => {
            return Err(malformed(format!(
                "{what}: index data cannot have a filter"
            )));
        }
    };
    if !stride_ok {
        return Err(malformed(format!(
            "{what}: byteStride {} is not allowed for this mode and filter",
            p.stride
        )));
    }
    if mode == Mode::Triangles && p.count % 3 != 0 {
        return Err(malformed(format!(
            "{what}: TRIANGLES count {} is not a multiple of 3",
            p.count
        )));
    }
    Ok(p)
}

/// Decodes one meshopt stream with meshoptimizer's reference decoders (which check the
/// stream and never read or write out of bounds) and applies its filter.
fn meshopt_decode(source: &[u8], p: &MeshoptView) -> Result<Vec<u8>, String> {
    use meshopt::ffi;
    // `meshopt_params` checked count and stride; the product is at most 2³⁰·256.
    let size = p.count * p.stride;
    // The filters read 16- and 32-bit values: keep the output 4-byte aligned.
    let mut words = vec![0u32; size.div_ceil(4)];
    let dst = words.as_mut_ptr().cast::<std::ffi::c_void>();
    // EXT_meshopt_compression allows only version 0 of the vertex codec (0xA0) and 1 of
    // the index codecs (0xE1, 0xD1); the decoder accepts later ones.
    let header = source.first().copied();
    let rc = match p.mode {
        Mode::Attributes => {
            if header != Some(0xA0) {
                return Err(format!(
                    "the vertex stream header is {header:#04x?}, expected 0xa0 (version 0)"
                ));
            }
            // SAFETY: `dst` holds count·stride bytes; stride is a multiple of 4 in 4..=256
            // (the decoder's asserted preconditions); the source is a valid slice.
            unsafe {
                ffi::meshopt_decodeVertexBuffer(
                    dst,
                    p.count,
                    p.stride,
                    source.as_ptr(),
                    source.len(),
                )
            }
        }
        Mode::Triangles => {
            // SAFETY: `dst` holds count·stride bytes; count % 3 == 0 and stride is 2 or 4.
            unsafe {
                ffi::meshopt_decodeIndexBuffer(
                    dst,
                    p.count,
                    p.stride,
                    source.as_ptr(),
                    source.len(),
                )
            }
        }
        Mode::Indices => {
            // SAFETY: `dst` holds count·stride bytes; stride is 2 or 4.
            unsafe {
                ffi::meshopt_decodeIndexSequence(
                    dst,
                    p.count,
                    p.stride,
                    source.as_ptr(),
                    source.len(),
                )
            }
        }
    };
    if rc != 0 {
        return Err(format!(
            "the compressed stream is corrupt or truncated (meshopt decoder error {rc})"
        ));
    }
    if p.count > 0 {
        // SAFETY: `dst` holds count·stride bytes, 4-byte aligned; the strides were checked
        // against each filter's rules (octahedral 4 or 8, quaternion 8, exponential a
        // multiple of 4), which the filters assert.
        unsafe {
            match p.filter {
                Filter::None => {}
                Filter::Octahedral => ffi::meshopt_decodeFilterOct(dst, p.count, p.stride),
                Filter::Quaternion => ffi::meshopt_decodeFilterQuat(dst, p.count, p.stride),
                Filter::Exponential => ffi::meshopt_decodeFilterExp(dst, p.count, p.stride),
            }
        }
    }
    let mut bytes: Vec<u8> = words.iter().flat_map(|w| w.to_ne_bytes()).collect();
    bytes.truncate(size);
    Ok(bytes)
}

/// Removes meshopt fallback buffers (no data; nothing may use them once the views are
/// decoded) and renumbers the views' buffers.
fn remove_fallback_buffers(json: &mut Value, buffers: &mut Vec<Vec<u8>>) -> Result<()> {
    let fallback: Vec<bool> = array(json, "buffers").iter().map(is_fallback).collect();
    if !fallback.contains(&true) {
        return Ok(());
    }
    let mut renumber = Vec::with_capacity(fallback.len());
    let mut next = 0;
    for &f in &fallback {
        renumber.push(next);
        next += usize::from(!f);
    }
    if let Some(Value::Array(views)) = json.get_mut("bufferViews") {
        for (i, view) in views.iter_mut().enumerate() {
            let what = format!("buffer view {i}");
            let b = required(view, "buffer", &what)?;
            if fallback.get(b).copied().unwrap_or(false) {
                return Err(malformed(format!(
                    "{what} uses buffer {b}, a {MESHOPT} fallback buffer, which has no data"
                )));
            }
            if let Some(&n) = renumber.get(b) {
                view["buffer"] = json!(n);
            }
        }
    }
    if let Some(Value::Array(bufs)) = json.get_mut("buffers") {
        let mut i = 0;
        bufs.retain(|_| {
            i += 1;
            !fallback[i - 1]
        });
    }
    let mut i = 0;
    buffers.retain(|_| {
        i += 1;
        !fallback.get(i - 1).copied().unwrap_or(false)
    });
    Ok(())
}

// ---------------------------------------------------------------------------------------
// KHR_draco_mesh_compression

fn decode_draco_primitives(json: &mut Value, buffers: &[Vec<u8>], out: &mut Output) -> Result<()> {
    let mut faces_total = 0u64;
    // Primitives sharing one compressed view (and so one set of accessors) decode once.
    let mut decoded = HashSet::new();
    let meshes = array(json, "meshes").len();
    for m in 0..meshes {
        let prims = array(&json["meshes"][m], "primitives").len();
        for p in 0..prims {
            let prim = &json["meshes"][m]["primitives"][p];
            let Some(ext) = prim.get("extensions").and_then(|e| e.get(DRACO)) else {
                continue;
            };
            let what = format!("mesh {m} primitive {p} ({DRACO})");
            let view = required(ext, "bufferView", &what)?;
            if decoded.insert(view) {
                let stream = view_bytes(json, buffers, view, &what)?;
                let rewrites =
                    draco_primitive(json, prim, ext, stream, &what, &mut faces_total, out)?;
                for (accessor, fields) in rewrites {
                    let a = &mut json["accessors"][accessor];
                    object(a)?.remove("byteOffset");
                    object(a)?.remove("sparse");
                    for (k, v) in fields {
                        a[k] = v;
                    }
                }
            }
            let prim = &mut json["meshes"][m]["primitives"][p];
            if let Some(Value::Object(exts)) = prim.get_mut("extensions") {
                exts.remove(DRACO);
                if exts.is_empty() {
                    object(prim)?.remove("extensions");
                }
            }
        }
    }
    Ok(())
}

/// What a Draco stream's header declares, read before the decoder allocates anything.
struct DracoCounts {
    faces: u64,
    /// Upper bound on the points any attribute has.
    points: u64,
    /// The sum of every attribute's components.
    components: u64,
}

/// An accessor's index and the fields to set on it.
type Rewrite = (usize, Vec<(&'static str, Value)>);

/// Decodes one Draco primitive and returns, for each of its accessors, the fields to set.
fn draco_primitive(
    json: &Value,
    prim: &Value,
    ext: &Value,
    stream: &[u8],
    what: &str,
    faces_total: &mut u64,
    out: &mut Output,
) -> Result<Vec<Rewrite>> {
    let accessors = array(json, "accessors");
    let accessor = |i: usize, name: &str| {
        accessors
            .get(i)
            .ok_or_else(|| malformed(format!("{what}: the {name} accessor {i} does not exist")))
    };
    let mode = index(prim, "mode", what)?.unwrap_or(4);
    if mode != 4 {
        return Err(malformed(format!(
            "{what}: mode {mode}; Draco primitives must be triangle lists (mode 4)"
        )));
    }
    let count = |a: &Value, name: &str| required(a, "count", &format!("{what}: {name} accessor"));
    let Some(indices) = index(prim, "indices", what)? else {
        return Err(malformed(format!(
            "{what} has no `indices`; Draco primitives must be indexed"
        )));
    };
    let index_count = count(accessor(indices, "index")?, "index")? as u64;
    if index_count % 3 != 0 {
        return Err(malformed(format!(
            "{what}: the index accessor has {index_count} indices, not a multiple of 3"
        )));
    }
    let Some(attributes) = ext.get("attributes").and_then(Value::as_object) else {
        return Err(malformed(format!("{what} has no `attributes` object")));
    };
    let position_count = match prim["attributes"].get("POSITION").and_then(Value::as_u64) {
        Some(i) => count(accessor(i as usize, "POSITION")?, "POSITION")? as u64,
        None => return Err(malformed(format!("{what} has no POSITION attribute"))),
    };
    // Before the decoder allocates: the stream's faces must be the index accessor's, and
    // everything within the scene limits and the decoded-bytes budget.
    *faces_total += index_count / 3;
    if *faces_total > MAX_TRIANGLES {
        return Err(malformed(format!(
            "{what}: the Draco streams hold more than {MAX_TRIANGLES} triangles"
        )));
    }
    if position_count > MAX_VERTICES {
        return Err(malformed(format!(
            "{what}: POSITION count {position_count} is more than the {MAX_VERTICES} vertices a scene may hold"
        )));
    }
    let counts = draco_counts(stream, index_count / 3).map_err(|e| draco_error(what, e))?;
    // Decoding keeps an integer and a float copy of each value, plus the corner tables.
    let estimate = counts.points * counts.components * 8 + counts.faces * 48;
    if estimate > out.budget() {
        return Err(malformed(format!(
            "{what}: decoding would take about {estimate} bytes, more than the {MAX_DECODED_BYTES} a file may decode to"
        )));
    }

    let mesh = contain(|| draco_oxide_decoder::decode_mesh(stream).map_err(|e| e.to_string()))
        .map_err(|e| draco_error(what, e))?;
    let points = mesh.get_attributes().first().map_or(0, |a| a.len());

    let mut rewrites = Vec::new();
    // Indices: the accessor's own component type when the points fit, else u32.
    let faces = mesh.get_faces();
    if faces.len() as u64 != counts.faces {
        return Err(draco_error(
            what,
            "the decoded triangle count differs from the header's".into(),
        ));
    }
    let (component, size) = match accessor(indices, "index")?
        .get("componentType")
        .and_then(Value::as_u64)
    {
        Some(5121) if points <= 256 => (5121, 1),
        Some(5123) if points <= 65536 => (5123, 2),
        _ => (5125, 4),
    };
    let mut bytes = Vec::with_capacity(faces.len() * 3 * size);
    for &corner in faces.iter().flatten() {
        let i = usize::from(corner);
        if i >= points {
            return Err(draco_error(
                what,
                format!("a triangle names point {i} of {points}"),
            ));
        }
        bytes.extend_from_slice(&(i as u32).to_le_bytes()[..size]);
    }
    let view = out.push_view(&bytes, None);
    rewrites.push((
        indices,
        vec![
            ("bufferView", json!(view)),
            ("componentType", json!(component)),
        ],
    ));

    for (semantic, uid) in attributes {
        let uid = uid.as_u64().ok_or_else(|| {
            malformed(format!("{what}: attribute {semantic} id is not an integer"))
        })?;
        let Some(a) = prim["attributes"].get(semantic).and_then(Value::as_u64) else {
            return Err(malformed(format!(
                "{what}: {semantic} is compressed but not an attribute of the primitive"
            )));
        };
        let a = a as usize;
        let acc = accessor(a, semantic)?;
        let name = format!("{what}: {semantic}");
        let decoded = mesh
            .get_attributes()
            .iter()
            .find(|att| att.get_id().as_usize() as u64 == uid)
            .ok_or_else(|| {
                draco_error(&name, format!("the stream has no attribute with id {uid}"))
            })?;
        let (bytes, stride, bounds) = draco_attribute(decoded, acc, &name)?;
        let view = out.push_view(&bytes, stride);
        let mut fields = vec![("bufferView", json!(view))];
        // Quantisation moves values (a UV of 1 decodes as 1.0007): declared bounds must be
        // the decoded data's (glTF requires them exact, and on every POSITION).
        if semantic == "POSITION" || acc.get("min").is_some() || acc.get("max").is_some() {
            fields.push(("min", json!(bounds.0)));
            fields.push(("max", json!(bounds.1)));
        }
        rewrites.push((a, fields));
    }
    Ok(rewrites)
}

/// Per-component minimum and maximum of an attribute's values.
type Bounds = (Vec<f64>, Vec<f64>);

/// One decoded attribute's values in the accessor's layout (its component type and
/// count), with the byte stride when elements are not a multiple of 4 bytes, and the
/// values' bounds.
fn draco_attribute(
    att: &draco_oxide_core::attribute::Attribute,
    acc: &Value,
    name: &str,
) -> Result<(Vec<u8>, Option<usize>, Bounds)> {
    use draco_oxide_core::attribute::ComponentDataType as C;
    let count = required(acc, "count", name)?;
    if att.len() != count {
        return Err(draco_error(
            name,
            format!("the stream has {} values, the accessor {count}", att.len()),
        ));
    }
    let components = match acc.get("type").and_then(Value::as_str) {
        Some("SCALAR") => 1,
        Some("VEC2") => 2,
        Some("VEC3") => 3,
        Some("VEC4") => 4,
        other => {
            return Err(malformed(format!(
                "{name}: accessor type {other:?} cannot be Draco-compressed"
            )));
        }
    };
    if att.get_num_components() != components {
        return Err(draco_error(
            name,
            format!(
                "the stream has {} components, the accessor {components}",
                att.get_num_components()
            ),
        ));
    }
    let wanted = acc.get("componentType").and_then(Value::as_u64);
    let (ty, size) = match att.get_component_type() {
        C::F32 => (5126, 4),
        C::I8 => (5120, 1),
        C::U8 => (5121, 1),
        C::I16 => (5122, 2),
        C::U16 => (5123, 2),
        C::U32 => (5125, 4),
        other => {
            return Err(draco_error(
                name,
                format!("values of type {other:?} have no glTF accessor type"),
            ));
        }
    };
    if wanted != Some(ty) {
        return Err(draco_error(
            name,
            format!("the stream decodes to componentType {ty}, the accessor says {wanted:?}"),
        ));
    }
    let element: usize = components * size;
    let stride = element.next_multiple_of(4);
    let data = att.get_data_as_bytes();
    let values = att.num_unique_values();
    if data.len() != values * element {
        return Err(draco_error(
            name,
            "the decoded values have the wrong size".into(),
        ));
    }
    let map = att.point_map_as_slice();
    let mut bytes = Vec::with_capacity(count * stride);
    let (mut min, mut max) = (vec![f64::MAX; components], vec![f64::MIN; components]);
    for p in 0..count {
        let v = match map {
            Some(m) => usize::from(m[p]),
            None => p,
        };
        let value = data
            .get(v * element..(v + 1) * element)
            .ok_or_else(|| draco_error(name, format!("point {p} names value {v} of {values}")))?;
        bytes.extend_from_slice(value);
        bytes.resize(bytes.len() + stride - element, 0);
        for (k, c) in value.chunks(size).enumerate() {
            let x = match ty {
                5126 => f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
                5120 => f64::from(c[0] as i8),
                5121 => f64::from(c[0]),
                5122 => f64::from(i16::from_le_bytes([c[0], c[1]])),
                5123 => f64::from(u16::from_le_bytes([c[0], c[1]])),
                _ => f64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            };
            if !x.is_finite() {
                return Err(draco_error(name, format!("point {p} has a value {x}")));
            }
            min[k] = min[k].min(x);
            max[k] = max[k].max(x);
        }
    }
    if count == 0 {
        (min, max) = (vec![0.0; components], vec![0.0; components]);
    }
    Ok((bytes, (stride != element).then_some(stride), (min, max)))
}

/// Runs the Draco decoder, turning a panic into an error. draco-oxide (alpha) still panics
/// on some corrupt streams (an index out of bounds in its edgebreaker traversal, found by
/// `corrupt_draco_streams_are_errors`): a checked Rust panic that unwinds, not undefined
/// behaviour or an abort, so it is contained here and the file refused, without the panic
/// message on stderr (the user sees the one-line error). Built with `panic = "abort"` it
/// would end the process; the fuzz targets report it as a crash.
fn contain<T>(decode: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    thread_local! {
        static CONTAINED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }
    // One hook for the process, installed on first use: silent for panics contained here,
    // the previous hook for every other.
    static QUIET: std::sync::Once = std::sync::Once::new();
    QUIET.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !CONTAINED.with(|c| c.get()) {
                previous(info);
            }
        }));
    });
    CONTAINED.with(|c| c.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode));
    CONTAINED.with(|c| c.set(false));
    result.unwrap_or_else(|_| {
        Err("the stream is corrupt (the decoder stopped on an internal check)".into())
    })
}

fn draco_error(what: &str, reason: String) -> Error {
    Error::Malformed(format!("{what}: cannot decode the Draco stream: {reason}"))
}

/// A cursor over a Draco stream, for the fields read before decoding.
struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn bytes(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.0.len() {
            return Err("the stream is truncated".into());
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }

    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.bytes(1)?[0])
    }

    /// An unsigned LEB128 number of at most 64 bits.
    fn varint(&mut self) -> Result<u64, String> {
        let mut value = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.u8()?;
            value |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(value);
            }
        }
        Err("a variable-length number is longer than 64 bits".into())
    }

    /// Skips one metadata block (entries, then named sub-blocks).
    fn skip_metadata(&mut self, depth: usize) -> Result<(), String> {
        if depth > MAX_METADATA_DEPTH {
            return Err(format!(
                "metadata nested more than {MAX_METADATA_DEPTH} levels"
            ));
        }
        for _ in 0..self.varint()? {
            let name = self.u8()?;
            self.bytes(name.into())?;
            let size = self.varint()?;
            self.bytes(usize::try_from(size).map_err(|_| "metadata too large")?)?;
        }
        for _ in 0..self.varint()? {
            let name = self.u8()?;
            self.bytes(name.into())?;
            self.skip_metadata(depth + 1)?;
        }
        Ok(())
    }
}

/// Reads the counts a Draco mesh stream declares (header, connectivity header, attribute
/// descriptors), decoding only its connectivity, whose size the faces bound; an error for
/// counts over the limits, so the full decoder never allocates for them.
fn draco_counts(stream: &[u8], expected_faces: u64) -> Result<DracoCounts, String> {
    let mut c = Cursor(stream);
    if c.bytes(5)? != b"DRACO" {
        return Err("the stream does not start with `DRACO`".into());
    }
    let (major, minor, geometry) = (c.u8()?, c.u8()?, c.u8()?);
    if (major, minor) != (2, 2) {
        return Err(format!(
            "bitstream version {major}.{minor} is not supported (only 2.2, which glTF exporters write)"
        ));
    }
    if geometry != 1 {
        return Err(format!("geometry type {geometry} is not a triangle mesh"));
    }
    let method = c.u8()?;
    let flags = u16::from_le_bytes([c.u8()?, c.u8()?]);
    if flags & 0x8000 != 0 {
        for _ in 0..c.varint()? {
            c.varint()?;
            c.skip_metadata(0)?;
        }
        c.skip_metadata(0)?;
    }
    let connectivity_start = stream.len() - c.0.len();
    let too_many = |faces: u64| {
        format!("the stream declares {faces} triangles, the index accessor {expected_faces}")
    };
    let (faces, points) = match method {
        0 => {
            let faces = c.varint()?;
            let points = c.varint()?;
            if faces != expected_faces {
                return Err(too_many(faces));
            }
            if points > MAX_VERTICES {
                return Err(format!(
                    "the stream declares {points} points, more than the {MAX_VERTICES} a scene may hold"
                ));
            }
            (faces, points)
        }
        1 => {
            c.u8()?;
            let vertices = c.varint()?;
            let faces = c.varint()?;
            let attribute_data = c.u8()?;
            let symbols = c.varint()?;
            let splits = c.varint()?;
            if faces != expected_faces {
                return Err(too_many(faces));
            }
            // Edgebreaker vertices lie on faces (at most 3 each); each split is a symbol,
            // at most one per face; seams give each corner at most one point.
            if vertices > 3 * faces || symbols > faces || splits > faces || attribute_data > 8 {
                return Err(format!(
                    "inconsistent connectivity header ({faces} faces, {vertices} vertices, {symbols} symbols, {splits} splits, {attribute_data} attribute seams)"
                ));
            }
            (faces, 3 * faces)
        }
        m => return Err(format!("unknown encoder method {m}")),
    };
    // The attribute descriptors follow the connectivity, which only decoding can skip.
    let mut reader = draco_oxide_core::bit_coder::Reader::new(&stream[connectivity_start..]);
    let encoder = if method == 0 {
        draco_oxide_core::codec::header::EncoderMethod::Sequential
    } else {
        draco_oxide_core::codec::header::EncoderMethod::Edgebreaker
    };
    contain(|| {
        draco_oxide_decoder::connectivity::decode_connectivity(&mut reader, encoder)
            .map(drop)
            .map_err(|e| e.to_string())
    })?;
    let rest = reader.remaining();
    let mut c = Cursor(&stream[stream.len() - rest..]);
    let decoders = c.u8()?;
    if method == 0 && decoders != 1 {
        return Err("a sequential stream must have one attribute decoder".into());
    }
    if method == 1 {
        c.bytes(3 * usize::from(decoders))?;
    }
    let mut attributes = 0usize;
    let mut components = 0u64;
    for _ in 0..decoders {
        let n = c.varint()?;
        if n > MAX_DRACO_ATTRIBUTES as u64 {
            return Err(format!(
                "a decoder declares {n} attributes (limit {MAX_DRACO_ATTRIBUTES})"
            ));
        }
        for _ in 0..n {
            c.bytes(2)?;
            let k = c.u8()?;
            if usize::from(k) > MAX_DRACO_COMPONENTS {
                return Err(format!(
                    "an attribute has {k} components (limit {MAX_DRACO_COMPONENTS})"
                ));
            }
            components += u64::from(k);
            c.u8()?;
            c.varint()?;
        }
        attributes += n as usize;
        if attributes > MAX_DRACO_ATTRIBUTES {
            return Err(format!(
                "the stream declares more than {MAX_DRACO_ATTRIBUTES} attributes"
            ));
        }
        c.bytes(n as usize)?;
    }
    Ok(DracoCounts {
        faces,
        points,
        components,
    })
}
