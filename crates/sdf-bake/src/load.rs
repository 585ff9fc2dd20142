//! Loading models through the one model reader into one flat triangle list in world space,
//! with texture coordinates where every vertex has them, and the glTF document the output
//! edits.

use crate::document::{self, Document, ObjObject, Part};
use anyhow::{Context, Result, bail};
use glam::{Vec2, Vec3};
use sdf_io::Access;
use std::path::{Path, PathBuf};

/// A model as loaded: triangles in world space (glTF node transforms applied, bind pose).
#[derive(Clone, Debug, Default)]
pub struct Model {
    /// Vertex positions (split at UV seams, as in the file).
    pub positions: Vec<Vec3>,
    /// Triangles, indexing `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Unit vertex normals in world space, as the output file has them: the file's own,
    /// else smooth ones (area-weighted face normals averaged over every vertex at one
    /// position, as an OBJ's document gets them).
    pub normals: Vec<Vec3>,
    /// Per-vertex texture coordinates in glTF's convention (v pointing down), if every vertex
    /// has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Things skipped while loading, each worth a warning.
    pub warnings: Vec<String>,
    /// The file as a glTF document, which the output edits.
    pub document: Document,
    /// Every file read (the model and what it names), so that no output replaces one.
    pub files: Vec<PathBuf>,
    /// The surface mesh of exactly `positions` and `triangles`, where loading built it
    /// already (an OBJ's winding check does, and on a million triangles that costs a second).
    pub mesh: Option<sdf_surface::TriMesh>,
}

/// Loads an `.obj`, `.gltf` or `.glb` file through the one model reader
/// ([`sdf_model::read`], which sdf-view uses too); the files a model names must lie in its
/// folder unless `access` allows any.
pub fn load(path: &Path, access: Access) -> Result<Model> {
    if let Some(name) = path.to_str().and_then(|p| p.strip_prefix("builtin:")) {
        return crate::builtin::model(name);
    }
    if !path.exists() {
        bail!("{}: no such file", path.display());
    }
    let read =
        sdf_model::read(path, access).with_context(|| format!("cannot load {}", path.display()))?;
    let mut model = match read.source {
        sdf_model::Source::Obj => from_obj(read, path),
        sdf_model::Source::Gltf(_) => from_gltf(read),
    }
    .with_context(|| format!("cannot load {}", path.display()))?;
    if model.triangles.is_empty() {
        bail!("{}: the model has no triangles", path.display());
    }
    model.uvs = model
        .uvs
        .take()
        .filter(|u| u.len() == model.positions.len());
    Ok(model)
}

/// Vertex normals in world space: each primitive's own where it has them, else smooth
/// normals over the whole model (welded by position, area-weighted).
fn vertex_normals(
    read: &sdf_model::Model,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> Vec<Vec3> {
    // The weld behind smooth normals only where some primitive has none of its own.
    let mut out = if read.primitives.iter().all(|p| p.normals.is_some()) {
        vec![Vec3::Y; positions.len()]
    } else {
        smooth_normals(positions, triangles)
    };
    let mut base = 0;
    for p in &read.primitives {
        if let Some(ns) = &p.normals {
            for (o, n) in out[base..base + ns.len()].iter_mut().zip(ns) {
                *o = document::unit(*n);
            }
        }
        base += p.positions.len();
    }
    out
}

/// Smooth unit normals: area-weighted face normals averaged over every vertex at one
/// position (bit-equal), +Y where they cancel.
pub(crate) fn smooth_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let weld = sdf_core::weld::weld(positions);
    let mut accum = vec![Vec3::ZERO; weld.first.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        if n.is_finite() {
            for &i in t {
                accum[weld.map[i as usize] as usize] += n;
            }
        }
    }
    weld.map
        .iter()
        .map(|&w| document::unit(accum[w as usize]))
        .collect()
}

/// The model's own layout: `TEXCOORD_0` when every primitive has it.
fn own_uvs(read: &sdf_model::Model) -> Option<Vec<Vec2>> {
    let mut uvs = Vec::new();
    for p in &read.primitives {
        uvs.extend_from_slice(p.uv_set(0)?);
    }
    (!uvs.is_empty()).then_some(uvs)
}

fn from_obj(read: sdf_model::Model, path: &Path) -> Result<Model> {
    let (positions, triangles) = read.soup();
    let mut out = Model {
        uvs: own_uvs(&read),
        positions,
        triangles,
        normals: Vec::new(),
        warnings: read.warnings.clone(),
        files: read.files.clone(),
        ..Model::default()
    };
    let mut objects: Vec<Vec<[u32; 3]>> = read
        .primitives
        .iter()
        .map(|p| p.triangles.clone())
        .collect();
    let name = path
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    // One set of normals for the bake and the document (smooth ones need a weld), made
    // with the document beside the surface mesh, and again in the rare file with turned
    // triangles (the winding changes smooth normals).
    let normals_and_document = |out: &Model, objects: &[Vec<[u32; 3]>]| -> Result<_> {
        let normals = vertex_normals(&read, &out.positions, &out.triangles);
        let document = obj_document(&read, objects, &normals, out.uvs.is_some(), &name)?;
        Ok((normals, document))
    };
    // Triangles wound against their neighbours are turned round in the output, as the viewer
    // shows them (glTF input keeps its own index buffers; the surface is oriented internally
    // either way).
    let (mesh, made) = rayon::join(
        || sdf_surface::TriMesh::new(&out.positions, &out.triangles).ok(),
        || normals_and_document(&out, &objects),
    );
    let turned = mesh.as_ref().map_or_else(
        || vec![false; out.triangles.len()],
        |m| sdf_surface::winding::turned_by(m, out.triangles.len()),
    );
    // Turned triangles make a mesh of other input triangles: the bake builds its own then.
    out.mesh = mesh.filter(|_| !turned.contains(&true));
    let (normals, document) = if turned.iter().any(|&t| t) {
        let per_object = objects.iter_mut().flatten();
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
        normals_and_document(&out, &objects)?
    } else {
        made?
    };
    out.normals = normals;
    out.document = document;
    Ok(out)
}

/// The glTF document of an OBJ's objects, with `normals` for all of their vertices.
fn obj_document(
    read: &sdf_model::Model,
    objects: &[Vec<[u32; 3]>],
    normals: &[Vec3],
    with_uvs: bool,
    name: &str,
) -> Result<Document> {
    let mut base = 0;
    let views: Vec<ObjObject> = read
        .primitives
        .iter()
        .zip(objects)
        .map(|(p, tri)| {
            let normals = &normals[base..base + p.positions.len()];
            base += p.positions.len();
            ObjObject {
                positions: &p.positions,
                normals,
                uvs: if with_uvs { p.uv_set(0) } else { None },
                triangles: tri,
            }
        })
        .collect();
    document::from_obj(&views, name)
}

fn from_gltf(read: sdf_model::Model) -> Result<Model> {
    let opened = read.gltf().expect("a glTF model");
    let json: serde_json::Value = serde_json::from_slice(&opened.json)?;
    // Each image is decoded once, so that a corrupt one is named now rather than in a viewer.
    let mut image_files = Vec::new();
    let mut files = read.files.clone();
    for image in opened.document.images() {
        let data = opened.image(&image)?;
        files.extend(data.file);
        // Images in buffers travel with the buffers; the others are embedded from these bytes.
        image_files.push(match image.source() {
            gltf::image::Source::Uri { .. } => Some((data.bytes, data.mime)),
            gltf::image::Source::View { .. } => None,
        });
    }
    let (positions, triangles) = read.soup();
    let (mut first_vertex, mut first_triangle) = (0u32, 0u32);
    let parts = read
        .primitives
        .iter()
        .map(|p| {
            let part = Part {
                node: p.origin.node,
                mesh: p.origin.mesh,
                primitive: p.origin.primitive,
                first_vertex,
                vertex_count: p.positions.len() as u32,
                first_triangle,
                triangle_count: p.triangles.len() as u32,
                flipped: p.flipped,
                world: p.world,
                has_normals: p.normals.is_some(),
            };
            first_vertex += part.vertex_count;
            first_triangle += part.triangle_count;
            part
        })
        .collect();
    Ok(Model {
        uvs: own_uvs(&read),
        normals: vertex_normals(&read, &positions, &triangles),
        positions,
        triangles,
        warnings: read.warnings.clone(),
        files,
        document: Document {
            json,
            buffers: opened.buffers.clone(),
            image_files,
            parts,
        },
        mesh: None,
    })
}
