//! Wavefront OBJ (tobj) into primitives: one per object and material, vertices split where
//! their texture coordinates or normals differ, the material library and its `map_Kd`
//! images read from inside the model's folder only.

use crate::error::{Error, Result};
use crate::model::{ImageSource, Material, Model, Origin, Primitive, Source, TextureSlot, Wrap};
use glam::{Mat4, Vec2, Vec3};
use sdf_io::{Access, Folder, limits};
use std::cell::RefCell;
use std::path::{Path, PathBuf};

pub(crate) fn read(path: &Path, access: Access) -> Result<Model> {
    let malformed = |e: String| Error::Malformed(format!("malformed OBJ: {e}"));
    let bytes = sdf_io::read_file("model", path, limits::MODEL)?;
    sdf_io::check_obj_indices(&bytes).map_err(malformed)?;
    let folder = Folder::of(path, access)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // tobj reports only "cannot open" for a material library; the real reason is kept here.
    let refused: RefCell<Option<sdf_io::Error>> = RefCell::default();
    let library: RefCell<Option<PathBuf>> = RefCell::default();
    let (objects, mtl) = tobj::load_obj_buf(&mut &bytes[..], &options, |name| {
        let what = "material library";
        let read = folder
            .resolve(what, &name.to_string_lossy())
            .and_then(|p| Ok((sdf_io::read_file(what, &p, limits::TEXT)?, p)));
        match read {
            Ok((text, p)) => {
                *library.borrow_mut() = Some(p);
                tobj::load_mtl_buf(&mut &text[..])
            }
            Err(e) => {
                if !matches!(e, sdf_io::Error::Missing { .. }) {
                    *refused.borrow_mut() = Some(e);
                }
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    })
    .map_err(|e| malformed(e.to_string()))?;
    if let Some(e) = refused.into_inner() {
        return Err(e.into());
    }
    let mut files = vec![path.canonicalize().unwrap_or_else(|_| path.to_path_buf())];
    files.extend(library.into_inner());
    let mut warnings = Vec::new();
    let mut materials = Vec::new();
    let mut images = Vec::new();
    match mtl {
        Ok(mtls) => {
            for m in mtls {
                materials.push(material(&m, &folder, &mut images, &mut warnings)?);
            }
        }
        Err(tobj::LoadError::OpenFileFailed) | Err(tobj::LoadError::GenericFailure) => {}
        Err(e) => warnings.push(format!("material library: {e}; default material used")),
    }
    files.extend(images.iter().filter_map(|i| match i {
        ImageSource::File(p) => Some(p.clone()),
        ImageSource::Gltf(_) => None,
    }));
    let mut primitives = Vec::with_capacity(objects.len());
    for (o, object) in objects.iter().enumerate() {
        let mesh = &object.mesh;
        let n = mesh.positions.len() / 3;
        let positions: Vec<Vec3> = mesh
            .positions
            .chunks_exact(3)
            .map(|p| Vec3::new(p[0], p[1], p[2]))
            .collect();
        let normals = (mesh.normals.len() == 3 * n && n > 0).then(|| {
            mesh.normals
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2]).normalize_or_zero())
                .collect()
        });
        // OBJ's v points up, glTF's down.
        let uv = (mesh.texcoords.len() == 2 * n && n > 0).then(|| {
            mesh.texcoords
                .chunks_exact(2)
                .map(|t| Vec2::new(t[0], 1.0 - t[1]))
                .collect()
        });
        let mut triangles = Vec::with_capacity(mesh.indices.len() / 3);
        for tri in mesh.indices.chunks_exact(3) {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(malformed(format!(
                    "object `{}`: face index {i} is out of range ({n} vertices)",
                    object.name
                )));
            }
            triangles.push([tri[0], tri[1], tri[2]]);
        }
        primitives.push(Primitive {
            positions,
            normals,
            tangents: None,
            uvs: vec![uv],
            triangles,
            material: mesh.material_id.filter(|&m| m < materials.len()),
            origin: Origin {
                node: 0,
                mesh: o,
                primitive: 0,
            },
            flipped: false,
            world: Mat4::IDENTITY,
        });
    }
    Ok(Model {
        primitives,
        materials,
        images,
        warnings,
        files,
        source: Source::Obj,
    })
}

fn material(
    m: &tobj::Material,
    folder: &Folder,
    images: &mut Vec<ImageSource>,
    warnings: &mut Vec<String>,
) -> Result<Material> {
    let mut out = Material {
        name: m.name.clone(),
        base_colour: [0.8, 0.8, 0.8, 1.0],
        ..Material::default()
    };
    if let Some(kd) = m.diffuse {
        out.base_colour = [kd[0], kd[1], kd[2], 1.0];
    }
    if let Some(map) = m.diffuse_texture.as_deref().filter(|s| !s.is_empty()) {
        match resolve_map(folder, map)? {
            Some(p) => {
                images.push(ImageSource::File(p));
                // Exporters often write Kd 0.8 next to map_Kd; like most viewers, the
                // texture is shown as it is.
                out.base_colour = [1.0; 4];
                out.base_colour_texture = Some(TextureSlot {
                    image: images.len() - 1,
                    texcoord: 0,
                    transform: None,
                    wrap: [Wrap::Repeat; 2],
                    nearest: false,
                });
            }
            None => warnings.push(format!("map_Kd {map}: not found, ignored")),
        }
    }
    Ok(out)
}

/// The image a `map_Kd` names, inside `folder`: the whole value, or its last word
/// (`map_Kd -s 1 1 1 file.png` puts options before the file name). `None` if neither exists.
fn resolve_map(folder: &Folder, name: &str) -> Result<Option<PathBuf>> {
    let what = "texture map";
    let last = name.split_whitespace().last().unwrap_or(name);
    for candidate in [name, last] {
        match folder.resolve(what, candidate) {
            Ok(p) => return Ok(Some(p)),
            Err(sdf_io::Error::Missing { .. }) => continue,
            Err(e) => return Err(e.into()),
        }
    }
    Ok(None)
}
