//! Loading models: OBJ (tobj) and glTF 2.0 / GLB (gltf) into one flat triangle list in world
//! space, with texture coordinates where every vertex has them.

use crate::document::{self, Document, ObjObject, Part};
use anyhow::{Context, Result, bail};
use glam::{Mat4, Vec2, Vec3};
use sdf_io::Access;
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
    /// Every file read (the model and what it names), so that no output replaces one.
    pub files: Vec<PathBuf>,
}

/// Loads an `.obj`, `.gltf` or `.glb` file; the files a glTF names must lie in its folder
/// unless `access` allows any.
pub fn load(path: &Path, access: Access) -> Result<Model> {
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
        "gltf" | "glb" => load_gltf(path, access),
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

/// Smallest model (bounding-box diagonal) the bake handles: below about 1e-11 the surface
/// code's area and length tolerances swallow every triangle. Real models are far larger.
const MIN_EXTENT: f32 = 1e-9;

/// Rejects models whose used vertices are not finite, lie too far out or span too little,
/// after node transforms: later stages would fail with puzzling messages or not at all.
fn check_coordinates(positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<()> {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &i in triangles.iter().flatten() {
        let p = positions[i as usize];
        if !p.is_finite() {
            bail!("vertex {i} has a non-finite position {p} (after node transforms)");
        }
        (lo, hi) = (lo.min(p), hi.max(p));
    }
    if triangles.is_empty() {
        return Ok(());
    }
    let largest = lo.abs().max(hi.abs()).max_element();
    sdf_model::check_coordinate_extent(largest)?;
    let extent = (hi - lo).length();
    if extent < MIN_EXTENT {
        bail!(
            "the model is only {extent:e} across (at least {MIN_EXTENT:e} is needed); scale it up"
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
    let bytes = sdf_io::read_file("model", path, sdf_io::limits::MODEL)?;
    sdf_io::check_obj_indices(&bytes).map_err(|e| anyhow::anyhow!("malformed OBJ: {e}"))?;
    // Materials are not used: the material library is not even opened.
    let (models, _materials) = tobj::load_obj_buf(&mut &bytes[..], &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| anyhow::anyhow!("malformed OBJ: {e}"))?;
    let mut out = Model {
        files: vec![path.canonicalize()?],
        ..Model::default()
    };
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

fn load_gltf(path: &Path, access: Access) -> Result<Model> {
    let opened = sdf_model::open(path, access)?;
    let json: serde_json::Value = serde_json::from_slice(&opened.json)?;
    let doc = &opened.document;
    // Each image is decoded once, so that a corrupt one is named now rather than in a viewer.
    let mut image_files = Vec::new();
    let mut image_paths = Vec::new();
    for image in doc.images() {
        let data = opened.image(&image)?;
        image_paths.extend(data.file);
        // Images in buffers travel with the buffers; the others are embedded from these bytes.
        image_files.push(match image.source() {
            gltf::image::Source::Uri { .. } => Some((data.bytes, data.mime)),
            gltf::image::Source::View { .. } => None,
        });
    }
    let buffers = &opened.buffers;
    let mut out = Model::default();
    let mut parts = Vec::new();
    let mut uvs: Vec<Vec2> = Vec::new();
    let mut all_uvs = true;
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .context("the glTF file has no scene")?;
    for (node, world) in sdf_model::scene_nodes(&scene, doc.nodes().len())? {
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
                sdf_model::check_primitive(&mesh, &prim)?;
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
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
    }
    out.uvs = (all_uvs && uvs.len() == out.positions.len() && !uvs.is_empty()).then_some(uvs);
    out.files = opened.files;
    out.files.extend(image_paths);
    out.document = Document {
        json,
        buffers: opened.buffers,
        image_files,
        parts,
    };
    Ok(out)
}
