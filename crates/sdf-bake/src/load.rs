//! Loading models: OBJ (tobj) and glTF 2.0 / GLB (gltf) into one flat triangle list in world
//! space, with texture coordinates where every vertex has them.

use crate::document::{self, Document, ObjObject, Part};
use anyhow::{Context, Result, bail};
use glam::{Mat4, Vec2, Vec3};
use std::path::{Path, PathBuf};

/// A model as loaded: triangles in world space (glTF node transforms applied, bind pose).
#[derive(Clone, Debug, Default)]
pub struct Model {
    /// Vertex positions (split at UV seams, as in the file).
    pub positions: Vec<Vec3>,
    /// Triangles, indexing `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex texture coordinates in glTF's convention (v pointing down), if every vertex
    /// has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Things skipped while loading, each worth a warning.
    pub warnings: Vec<String>,
    /// The file as a glTF document, which the output edits.
    pub document: Document,
}

/// Required glTF extensions that do not change how geometry and texture coordinates are read.
const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_materials_unlit",
    "KHR_texture_transform",
    "KHR_materials_emissive_strength",
];

/// Loads an `.obj`, `.gltf` or `.glb` file.
pub fn load(path: &Path) -> Result<Model> {
    if let Some(name) = path.to_str().and_then(|p| p.strip_prefix("builtin:")) {
        return crate::builtin::model(name);
    }
    if !path.exists() {
        bail!("{}: no such file", path.display());
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let model = match ext.as_str() {
        "obj" => load_obj(path),
        "gltf" | "glb" => load_gltf(path),
        _ => bail!(
            "{}: unsupported model format (expected .obj, .gltf or .glb)",
            path.display()
        ),
    }
    .with_context(|| format!("cannot load {}", path.display()))?;
    if model.triangles.is_empty() {
        bail!("{}: the model has no triangles", path.display());
    }
    check_coordinates(&model.positions, &model.triangles)
        .with_context(|| format!("cannot load {}", path.display()))?;
    // NaN texture coordinates would be counted as "outside [0, 1]" and taken for a repeating
    // layout; they are simply unusable, so the layout is dropped (a new one is generated).
    let mut model = model;
    if let Some(uvs) = &model.uvs {
        let bad = uvs.iter().filter(|t| !t.is_finite()).count();
        if bad > 0 {
            model.uvs = None;
            model.warnings.push(format!(
                "{bad} texture coordinates are not finite (NaN or infinite); the model's UVs are ignored"
            ));
        }
    }
    Ok(model)
}

/// Largest world-space coordinate accepted. Beyond it the surface code runs out of `f32` range
/// and precision: from 1e11 on every triangle is dropped, much further out the bake hangs or
/// eats memory. Real models are many orders of magnitude smaller.
pub const COORDINATE_LIMIT: f32 = 1e10;

/// Rejects models whose used vertices are not finite or lie too far out, after node
/// transforms: later stages would fail with puzzling messages or not at all.
fn check_coordinates(positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<()> {
    let mut largest = 0.0f32;
    for &i in triangles.iter().flatten() {
        let p = positions[i as usize];
        if !p.is_finite() {
            bail!("vertex {i} has a non-finite position {p} (after node transforms)");
        }
        largest = largest.max(p.abs().max_element());
    }
    if largest > COORDINATE_LIMIT {
        bail!(
            "coordinates up to {largest:e} are too large (limit {COORDINATE_LIMIT:e}); scale the model down"
        );
    }
    Ok(())
}

fn load_obj(path: &Path) -> Result<Model> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) =
        tobj::load_obj(path, &options).map_err(|e| anyhow::anyhow!("malformed OBJ: {e}"))?;
    let mut out = Model::default();
    let mut uvs = Vec::new();
    let mut all_uvs = true;
    // Per object: (name, positions, normals, uvs, triangles), for the glTF document.
    let mut objects = Vec::new();
    for m in &models {
        let mesh = &m.mesh;
        let n = mesh.positions.len() / 3;
        let positions: Vec<Vec3> = mesh
            .positions
            .chunks_exact(3)
            .map(|p| Vec3::new(p[0], p[1], p[2]))
            .collect();
        let normals: Option<Vec<Vec3>> = (mesh.normals.len() == 3 * n && n > 0).then(|| {
            mesh.normals
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2]))
                .collect()
        });
        // OBJ's v points up, glTF's down.
        let texcoords: Option<Vec<Vec2>> = (mesh.texcoords.len() == 2 * n && n > 0).then(|| {
            mesh.texcoords
                .chunks_exact(2)
                .map(|t| Vec2::new(t[0], 1.0 - t[1]))
                .collect()
        });
        let mut triangles = Vec::with_capacity(mesh.indices.len() / 3);
        for tri in mesh.indices.chunks_exact(3) {
            if tri.iter().any(|&i| i as usize >= n) {
                bail!(
                    "malformed OBJ: face index out of range in object `{}`",
                    m.name
                );
            }
            triangles.push([tri[0], tri[1], tri[2]]);
        }
        let base = out.positions.len() as u32;
        out.positions.extend_from_slice(&positions);
        out.triangles
            .extend(triangles.iter().map(|t| t.map(|i| base + i)));
        match &texcoords {
            Some(t) => uvs.extend_from_slice(t),
            None => all_uvs = false,
        }
        objects.push((m.name.as_str(), positions, normals, texcoords, triangles));
    }
    out.uvs = (all_uvs && !uvs.is_empty()).then_some(uvs);
    if out.triangles.is_empty() {
        bail!("the model has no triangles");
    }
    // OBJ files often have triangles wound against their neighbours. The output is written
    // from these triangles, so they are turned round here: otherwise their normals would
    // cancel their neighbours' in the smooth normals (dark seams), and engines that cull back
    // faces would drop them. (glTF input keeps its own index buffers; the surface is
    // oriented internally either way.)
    let turned = wound_against_neighbours(&out.positions, &out.triangles);
    if turned.iter().any(|&t| t) {
        let per_object = objects.iter_mut().flat_map(|o| o.4.iter_mut());
        for ((tri, all), _) in per_object
            .zip(&mut out.triangles)
            .zip(&turned)
            .filter(|(_, t)| **t)
        {
            tri.swap(1, 2);
            all.swap(1, 2);
        }
        out.warnings.push(format!(
            "{} triangles were wound against their neighbours; turned round",
            turned.iter().filter(|&&t| t).count()
        ));
    }
    let name = path
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    let views: Vec<ObjObject> = objects
        .iter()
        .map(|(_, p, n, t, tri)| ObjObject {
            positions: p,
            normals: n.as_deref(),
            uvs: if out.uvs.is_some() {
                t.as_deref()
            } else {
                None
            },
            triangles: tri,
        })
        .collect();
    out.document = document::from_obj(&views, &name)?;
    Ok(out)
}

/// For every triangle, whether sdf-surface's consistent orientation turns it round (none
/// where the mesh is unusable: the bake reports that itself).
fn wound_against_neighbours(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<bool> {
    let mut turned = vec![false; triangles.len()];
    if let Ok(mesh) = sdf_surface::TriMesh::new(positions, triangles) {
        for (w, &o) in mesh.triangle_to_original().iter().enumerate() {
            turned[o as usize] = mesh.is_flipped(w as u32);
        }
    }
    turned
}

fn load_gltf(path: &Path) -> Result<Model> {
    let bytes = std::fs::read(path)?;
    // The JSON parser's "EOF while parsing" would hide the plain cause.
    if bytes.is_empty() {
        bail!("the file is empty");
    }
    // Required extensions we cannot decode (Draco, meshopt, …) would otherwise surface as
    // puzzling validation errors about missing accessor data: look before validating.
    if let Ok(raw) = gltf::Gltf::from_slice_without_validation(&bytes)
        && let Some(ext) = raw
            .extensions_required()
            .find(|e| !SUPPORTED_EXTENSIONS.contains(e))
    {
        bail!("the model requires the glTF extension `{ext}`, which sdf-bake does not support");
    }
    let parsed =
        gltf::Gltf::from_slice(&bytes).map_err(|e| anyhow::anyhow!("{}", gltf_error(e)))?;
    check_views(&parsed)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    // Name a missing external buffer or image before importing: the importer's own error does
    // not say which file it wanted (and panics on an undecodable percent-escape).
    let uris = parsed
        .buffers()
        .filter_map(|b| match b.source() {
            gltf::buffer::Source::Uri(u) => Some(("buffer", u)),
            gltf::buffer::Source::Bin => None,
        })
        .chain(parsed.images().filter_map(|i| match i.source() {
            gltf::image::Source::Uri { uri, .. } => Some(("image", uri)),
            gltf::image::Source::View { .. } => None,
        }));
    for (what, uri) in uris {
        if let Some(file) = uri_file(dir, what, uri)?
            && !file.exists()
        {
            bail!("the {what} file `{uri}` it refers to is missing");
        }
    }
    let gltf::Gltf {
        document: doc,
        blob,
    } = parsed;
    let buffers = gltf::import_buffers(&doc, Some(dir), blob)
        .map_err(|e| anyhow::anyhow!("{}", gltf_error(e)))?;
    // Decoded one by one (not by `gltf::import`) so that a corrupt image is named.
    for image in doc.images() {
        gltf::image::Data::from_source(image.source(), Some(dir), &buffers).map_err(|e| {
            anyhow::anyhow!(
                "image {}{} cannot be decoded: {}",
                image.index(),
                image
                    .name()
                    .map(|n| format!(" (`{n}`)"))
                    .unwrap_or_default(),
                gltf_error(e)
            )
        })?;
    }
    let mut out = Model::default();
    let json: serde_json::Value = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(&bytes)
            .map_err(|e| anyhow::anyhow!("{}", gltf_error(e)))?;
        serde_json::from_slice(&glb.json)?
    } else {
        serde_json::from_slice(&bytes)?
    };
    let mut image_files = Vec::new();
    for image in doc.images() {
        image_files.push(match image.source() {
            gltf::image::Source::Uri { uri, mime_type } => {
                Some(read_uri(uri_file(dir, "image", uri)?, uri, mime_type)?)
            }
            gltf::image::Source::View { .. } => None,
        });
    }
    let mut parts = Vec::new();
    let mut uvs: Vec<Vec2> = Vec::new();
    let mut all_uvs = true;
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .context("the glTF file has no scene")?;
    // Depth-first with the current path marked: a node that is its own ancestor would make
    // the walk endless (glTF requires the nodes to form strict trees).
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    let mut path_nodes: Vec<usize> = Vec::new();
    let mut on_path = vec![false; doc.nodes().len()];
    while let Some((node, parent, depth)) = stack.pop() {
        for left in path_nodes.drain(depth..) {
            on_path[left] = false;
        }
        if on_path[node.index()] {
            bail!(
                "malformed glTF: node {}{} is its own ancestor (a cycle in the node hierarchy)",
                node.index(),
                node.name().map(|n| format!(" (`{n}`)")).unwrap_or_default()
            );
        }
        on_path[node.index()] = true;
        path_nodes.push(node.index());
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            // A skinned mesh ignores its node's transform; in the bind pose every joint
            // matrix times its inverse bind matrix is the identity, so its vertices are
            // already where they belong.
            let world = if node.skin().is_some() {
                Mat4::IDENTITY
            } else {
                world
            };
            for prim in mesh.primitives() {
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    out.warnings.push(format!(
                        "mesh `{}`: a {:?} primitive is not triangles and was skipped",
                        mesh.name().unwrap_or("?"),
                        prim.mode()
                    ));
                    continue;
                }
                check_primitive(&mesh, &prim)?;
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let Some(positions) = reader.read_positions() else {
                    out.warnings
                        .push("a primitive without positions was skipped".into());
                    continue;
                };
                let base = out.positions.len() as u32;
                let local: Vec<Vec3> = positions.map(Vec3::from).collect();
                let n = local.len() as u32;
                out.positions
                    .extend(local.iter().map(|&p| world.transform_point3(p)));
                match reader.read_tex_coords(0) {
                    Some(t) => uvs.extend(t.into_f32().map(Vec2::from)),
                    None => all_uvs = false,
                }
                let indices: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..n).collect(),
                };
                if indices.iter().any(|&i| i >= n) {
                    bail!(
                        "malformed glTF: index out of range in mesh `{}`",
                        mesh.name().unwrap_or("?")
                    );
                }
                // A mirroring transform flips the winding; keep triangles facing outward.
                let flip = world.determinant() < 0.0;
                parts.push(Part {
                    node: node.index(),
                    mesh: mesh.index(),
                    primitive: prim.index(),
                    first_vertex: base,
                    vertex_count: n,
                    first_triangle: out.triangles.len() as u32,
                    triangle_count: (indices.len() / 3) as u32,
                    flipped: flip,
                });
                for t in indices.chunks_exact(3) {
                    let tri = [base + t[0], base + t[1], base + t[2]];
                    out.triangles
                        .push(if flip { [tri[0], tri[2], tri[1]] } else { tri });
                }
            }
        }
        for child in node.children() {
            stack.push((child, world, depth + 1));
        }
    }
    out.uvs = (all_uvs && uvs.len() == out.positions.len() && !uvs.is_empty()).then_some(uvs);
    out.document = Document {
        json,
        buffers: buffers.into_iter().map(|b| b.0).collect(),
        image_files,
        parts,
    };
    Ok(out)
}

/// The encoded bytes and MIME type of an image given by URI (a data URI or a file beside the
/// model), for embedding it in the output.
fn read_uri(file: Option<PathBuf>, uri: &str, mime: Option<&str>) -> Result<(Vec<u8>, String)> {
    use base64::Engine;
    let Some(file) = file else {
        let rest = uri.strip_prefix("data:").unwrap_or(uri);
        let (header, data) = rest
            .split_once(',')
            .context("malformed data URI for an image")?;
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(data)
            .context("malformed base64 in an image data URI")?;
        let mime = header.split(';').next().filter(|m| !m.is_empty());
        return Ok((bytes, mime.unwrap_or("image/png").to_string()));
    };
    let bytes = std::fs::read(&file).with_context(|| format!("cannot read image {uri}"))?;
    let mime = mime.map(str::to_string).unwrap_or_else(|| {
        match file
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("jpg" | "jpeg") => "image/jpeg",
            Some("ktx2") => "image/ktx2",
            Some("webp") => "image/webp",
            _ => "image/png",
        }
        .to_string()
    });
    Ok((bytes, mime))
}

/// The file a buffer or image URI names (`None` for a data URI), resolved as the glTF
/// importer resolves it: `file:` as is, anything else relative to `dir` with its
/// percent-escapes decoded. Decoding happens here only, so the existence check, the importer
/// and the image copy agree on the name.
fn uri_file(dir: &Path, what: &str, uri: &str) -> Result<Option<PathBuf>> {
    if uri.starts_with("data:") {
        return Ok(None);
    }
    if let Some(rest) = uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
    {
        return Ok(Some(PathBuf::from(rest)));
    }
    if uri.contains(':') {
        bail!(
            "the {what} URI `{uri}` uses an unsupported scheme (expected a relative path or a data URI)"
        );
    }
    Ok(Some(dir.join(percent_decode(uri).with_context(|| {
        format!("the {what} URI `{uri}` has a percent-escape that is not UTF-8")
    })?)))
}

/// Decodes `%XX` escapes as the glTF importer does (`urlencoding`): a `%` not followed by
/// two hex digits stays as it is; the result must be UTF-8.
fn percent_decode(s: &str) -> Result<String> {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && let (Some(hi), Some(lo)) = (
                b.get(i + 1).copied().and_then(hex),
                b.get(i + 2).copied().and_then(hex),
            )
        {
            out.push(hi << 4 | lo);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|e| anyhow::anyhow!("{e}"))
}

/// Every buffer view must lie inside its buffer (the importer slices images out of them
/// without checking).
fn check_views(doc: &gltf::Document) -> Result<()> {
    for view in doc.views() {
        let end = view.offset().checked_add(view.length());
        if end.is_none_or(|e| e > view.buffer().length()) {
            bail!(
                "malformed glTF: buffer view {} (offset {}, length {}) reaches past the end of buffer {} ({} bytes)",
                view.index(),
                view.offset(),
                view.length(),
                view.buffer().index(),
                view.buffer().length()
            );
        }
    }
    Ok(())
}

/// Checks the accessors of a triangle primitive that the loader reads, so that the glTF
/// reader neither panics (wrong component type, short stride) nor silently reads less than
/// the file claims (data past the end of its buffer view).
fn check_primitive(mesh: &gltf::Mesh, prim: &gltf::Primitive) -> Result<()> {
    use gltf::accessor::{DataType as D, Dimensions};
    let mesh_name = || match mesh.name() {
        Some(n) => format!("mesh {} (`{n}`)", mesh.index()),
        None => format!("mesh {}", mesh.index()),
    };
    let check = |semantic: &str, a: gltf::Accessor, types: &[D], dims: Dimensions| {
        let name = || format!("{}: {semantic} accessor {}", mesh_name(), a.index());
        if !types.contains(&a.data_type()) || a.dimensions() != dims {
            bail!(
                "malformed glTF: {} is {:?} {:?}, expected {dims:?} of {types:?}",
                name(),
                a.dimensions(),
                a.data_type()
            );
        }
        check_accessor(&a).map_err(|e| anyhow::anyhow!("malformed glTF: {}: {e}", name()))
    };
    for (semantic, a) in prim.attributes() {
        match semantic {
            gltf::Semantic::Positions => check("POSITION", a, &[D::F32], Dimensions::Vec3)?,
            gltf::Semantic::TexCoords(0) => {
                check("TEXCOORD_0", a, &[D::F32, D::U8, D::U16], Dimensions::Vec2)?
            }
            _ => {}
        }
    }
    if let Some(a) = prim.indices() {
        check("index", a, &[D::U8, D::U16, D::U32], Dimensions::Scalar)?;
    }
    Ok(())
}

/// Whether an accessor's elements (dense and sparse) lie inside their buffer views, with a
/// stride the reader can use.
fn check_accessor(a: &gltf::Accessor) -> std::result::Result<(), String> {
    let size = a.size();
    if let Some(view) = a.view() {
        fits(&view, a.offset(), a.count(), size)?;
    }
    if let Some(sparse) = a.sparse() {
        let n = sparse.count();
        let indices = sparse.indices();
        fits(
            &indices.view(),
            indices.offset(),
            n,
            indices.index_type().size(),
        )
        .map_err(|e| format!("sparse indices: {e}"))?;
        let values = sparse.values();
        fits(&values.view(), values.offset(), n, size)
            .map_err(|e| format!("sparse values: {e}"))?;
    }
    Ok(())
}

/// Whether `count` elements of `size` bytes from `offset` fit in `view`.
fn fits(
    view: &gltf::buffer::View,
    offset: usize,
    count: usize,
    size: usize,
) -> std::result::Result<(), String> {
    let stride = match view.stride() {
        Some(s) if s < size || s > 252 || s % 4 != 0 => {
            return Err(format!(
                "buffer view {} has byteStride {s} (must be a multiple of 4 from the element size {size} to 252)",
                view.index()
            ));
        }
        Some(s) => s,
        None => size,
    };
    if count == 0 {
        return Ok(());
    }
    let end = stride
        .checked_mul(count - 1)
        .and_then(|b| b.checked_add(offset))
        .and_then(|b| b.checked_add(size));
    if end.is_none_or(|e| e > view.length()) {
        return Err(format!(
            "{count} elements of {size} bytes from offset {offset} do not fit in buffer view {} ({} bytes)",
            view.index(),
            view.length()
        ));
    }
    Ok(())
}

fn gltf_error(e: gltf::Error) -> String {
    match e {
        gltf::Error::Io(e) => format!("cannot read a file the model needs: {e}"),
        gltf::Error::Deserialize(e) => format!("malformed glTF JSON: {e}"),
        gltf::Error::Validation(v) => {
            let first = v
                .first()
                .map(|(p, e)| format!("{p}: {e}"))
                .unwrap_or_default();
            format!("invalid glTF ({} problems, first: {first})", v.len())
        }
        gltf::Error::Binary(e) => format!("malformed GLB: {e}"),
        gltf::Error::BufferLength { .. } => {
            format!("a buffer is shorter than it claims (truncated file?): {e}")
        }
        gltf::Error::MissingBlob => "the GLB has no binary chunk".into(),
        other => other.to_string(),
    }
}
