//! glTF and GLB into world-space primitives: every node instance of the default scene,
//! strips and fans triangulated, mirrored transforms turned round, skins posed as the file
//! places their joints, quantised attributes dequantised.

use crate::accessor::{Buffers, read_floats, read_indices, triangles};
use crate::error::{Error, Result};
use crate::model::{
    ImageSource, Material, Model, Origin, Primitive, Source, TextureSlot, UvTransform, Wrap,
};
use glam::{Mat3, Mat4, Vec2, Vec3};
use sdf_io::Access;
use std::path::Path;

/// Texture coordinate sets read per primitive; a higher `TEXCOORD_n` is skipped with a
/// warning (the glTF specification asks viewers to support two; real files have up to four).
pub const MAX_UV_SETS: u32 = 8;

pub(crate) fn read(path: &Path, access: Access) -> Result<Model> {
    let opened = crate::open(path, access)?;
    let doc = &opened.document;
    let buffers: Buffers = &opened.buffers;
    let mut warnings = Vec::new();
    let materials = doc.materials().map(|m| material(&m)).collect();
    let images = (0..doc.images().len()).map(ImageSource::Gltf).collect();
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .ok_or_else(|| Error::Malformed("the glTF file has no scene".into()))?;
    let nodes = crate::scene_nodes(&scene, doc.nodes().len())?;
    // Joints are posed where the scene places them (the first placement of a node).
    let mut placed: Vec<Option<Mat4>> = vec![None; doc.nodes().len()];
    for (node, world) in &nodes {
        placed[node.index()].get_or_insert(*world);
    }
    let mut primitives = Vec::new();
    for (node, world) in &nodes {
        let Some(mesh) = node.mesh() else { continue };
        let joints = match node.skin() {
            Some(skin) => joint_matrices(&skin, &placed, buffers, &mut warnings)?,
            None => None,
        };
        for prim in mesh.primitives() {
            crate::check_primitive(&mesh, &prim)?;
            let origin = Origin {
                node: node.index(),
                mesh: mesh.index(),
                primitive: prim.index(),
            };
            let name = || match mesh.name() {
                Some(n) => format!("mesh {} (`{n}`)", mesh.index()),
                None => format!("mesh {}", mesh.index()),
            };
            if let Some(p) = primitive(&prim, *world, joints.as_deref(), buffers, &mut warnings)
                .map_err(|e| Error::Malformed(format!("{}: {e}", name())))?
            {
                primitives.push(Primitive { origin, ..p });
            } else {
                warnings.push(format!(
                    "{}: a {:?} primitive is not triangles and was skipped",
                    name(),
                    prim.mode()
                ));
            }
        }
    }
    Ok(Model {
        primitives,
        materials,
        images,
        warnings,
        files: opened.files.clone(),
        source: Source::Gltf(Box::new(opened)),
    })
}

/// One primitive in world space; `None` for points and lines.
fn primitive(
    prim: &gltf::Primitive,
    world: Mat4,
    joints: Option<&[Mat4]>,
    buffers: Buffers,
    warnings: &mut Vec<String>,
) -> Result<Option<Primitive>, String> {
    let fail = |e: Error| e.to_string();
    let Some(position) = prim.get(&gltf::Semantic::Positions) else {
        return Err("a primitive has no POSITION".into());
    };
    let local: Vec<Vec3> = read_floats::<3>(&position, buffers, "POSITION")
        .map_err(fail)?
        .into_iter()
        .map(Vec3::from)
        .collect();
    let n = local.len() as u32;
    let indices = match prim.indices() {
        Some(a) => read_indices(&a, buffers).map_err(fail)?,
        None => (0..n).collect(),
    };
    if let Some(&i) = indices.iter().find(|&&i| i >= n) {
        return Err(format!("index {i} is out of range ({n} vertices)"));
    }
    let Some(mut tris) = triangles(prim.mode(), &indices) else {
        return Ok(None);
    };
    // Per vertex: the matrix taking it to world space (one for all unless skinned).
    let skin = match joints {
        Some(j) => skin_matrices(prim, j, n as usize, buffers)?,
        None => None,
    };
    let matrix = |v: usize| skin.as_ref().map_or(world, |m| m[v]);
    let positions: Vec<Vec3> = (0..local.len())
        .map(|v| matrix(v).transform_point3(local[v]))
        .collect();
    let normals = match prim.get(&gltf::Semantic::Normals) {
        Some(a) => {
            let raw = read_floats::<3>(&a, buffers, "NORMAL").map_err(fail)?;
            let fixed = Mat3::from_mat4(world).inverse().transpose();
            Some(
                raw.into_iter()
                    .enumerate()
                    .map(|(v, n)| {
                        let m = match &skin {
                            Some(s) => Mat3::from_mat4(s[v]).inverse().transpose(),
                            None => fixed,
                        };
                        (m * Vec3::from(n)).normalize_or_zero()
                    })
                    .collect(),
            )
        }
        None => None,
    };
    // Tangents follow the positions' linear part; a mirror reverses the bitangent.
    let tangents = match prim.get(&gltf::Semantic::Tangents) {
        Some(a) => {
            let raw = read_floats::<4>(&a, buffers, "TANGENT").map_err(fail)?;
            Some(
                raw.into_iter()
                    .enumerate()
                    .map(|(v, t)| {
                        let m = Mat3::from_mat4(matrix(v));
                        let xyz = (m * Vec3::new(t[0], t[1], t[2])).normalize_or_zero();
                        let sign = if m.determinant() < 0.0 { -1.0 } else { 1.0 };
                        let w = if t[3] < 0.0 { -sign } else { sign };
                        [xyz.x, xyz.y, xyz.z, w]
                    })
                    .collect(),
            )
        }
        None => None,
    };
    let mut uvs: Vec<Option<Vec<Vec2>>> = Vec::new();
    for (semantic, a) in prim.attributes() {
        let gltf::Semantic::TexCoords(set) = semantic else {
            continue;
        };
        if set >= MAX_UV_SETS {
            warnings.push(format!(
                "TEXCOORD_{set} skipped (sets from {MAX_UV_SETS} up are not read)"
            ));
            continue;
        }
        let what = format!("TEXCOORD_{set}");
        let t = read_floats::<2>(&a, buffers, &what).map_err(fail)?;
        if uvs.len() <= set as usize {
            uvs.resize(set as usize + 1, None);
        }
        uvs[set as usize] = Some(t.into_iter().map(Vec2::from).collect());
    }
    // A mirroring transform reverses the winding; turn the triangles back to face outward.
    let mirrored = match &skin {
        Some(m) => 2 * m.iter().filter(|m| m.determinant() < 0.0).count() > m.len(),
        None => world.determinant() < 0.0,
    };
    if mirrored {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    Ok(Some(Primitive {
        positions,
        normals,
        tangents,
        uvs,
        triangles: tris,
        material: prim.material().index(),
        origin: Origin::default(),
        flipped: mirrored,
        world: if skin.is_some() {
            Mat4::IDENTITY
        } else {
            world
        },
    }))
}

/// A skin's joint matrices (joint's world transform times its inverse bind matrix), or
/// `None` with a warning when the skin cannot be posed (the mesh is then placed as stored).
fn joint_matrices(
    skin: &gltf::Skin,
    placed: &[Option<Mat4>],
    buffers: Buffers,
    warnings: &mut Vec<String>,
) -> Result<Option<Vec<Mat4>>> {
    let count = skin.joints().len();
    let inverse_bind: Vec<Mat4> = match skin.inverse_bind_matrices() {
        Some(a) => {
            crate::check::check_matrices(&a, count)?;
            let reader = skin.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
            reader
                .read_inverse_bind_matrices()
                .map(|m| m.map(|m| Mat4::from_cols_array_2d(&m)).collect())
                .unwrap_or_default()
        }
        None => vec![Mat4::IDENTITY; count],
    };
    let mut out = Vec::with_capacity(count);
    for (joint, ibm) in skin.joints().zip(&inverse_bind) {
        let Some(world) = placed[joint.index()] else {
            warnings.push(format!(
                "skin {}: joint node {} is not in the scene; the skinned mesh is placed as stored",
                skin.index(),
                joint.index()
            ));
            return Ok(None);
        };
        out.push(world * *ibm);
    }
    if out.len() < count {
        return Ok(None);
    }
    Ok(Some(out))
}

/// Per vertex, the blend of its joints' matrices (`JOINTS_0` and `WEIGHTS_0`), or `None`
/// when the primitive has no skin attributes.
fn skin_matrices(
    prim: &gltf::Primitive,
    joints: &[Mat4],
    n: usize,
    buffers: Buffers,
) -> Result<Option<Vec<Mat4>>, String> {
    let (Some(j), Some(w)) = (
        prim.get(&gltf::Semantic::Joints(0)),
        prim.get(&gltf::Semantic::Weights(0)),
    ) else {
        return Ok(None);
    };
    let fail = |e: Error| e.to_string();
    let index = read_floats::<4>(&j, buffers, "JOINTS_0").map_err(fail)?;
    let weight = read_floats::<4>(&w, buffers, "WEIGHTS_0").map_err(fail)?;
    let mut out = Vec::with_capacity(n);
    for v in 0..n {
        let (mut sum, mut total) = (Mat4::ZERO, 0.0);
        for k in 0..4 {
            let (j, w) = (index[v][k] as usize, weight[v][k]);
            if w == 0.0 {
                continue;
            }
            let m = joints.get(j).ok_or_else(|| {
                format!(
                    "vertex {v} names joint {j}, but the skin has {}",
                    joints.len()
                )
            })?;
            sum += *m * w;
            total += w;
        }
        // Weights should sum to one; normalise, and leave a vertex without any in place.
        out.push(if total > 0.0 && total.is_finite() {
            sum * (1.0 / total)
        } else {
            Mat4::IDENTITY
        });
    }
    Ok(Some(out))
}

fn material(m: &gltf::Material) -> Material {
    let pbr = m.pbr_metallic_roughness();
    Material {
        name: m.name().unwrap_or("").into(),
        base_colour: pbr.base_color_factor(),
        base_colour_texture: pbr.base_color_texture().map(|i| slot(&i)),
        metallic: pbr.metallic_factor(),
        roughness: pbr.roughness_factor(),
        metallic_roughness_texture: pbr.metallic_roughness_texture().map(|i| slot(&i)),
        normal_texture: m.normal_texture().map(|n| {
            let s = sampled(&n.texture(), n.tex_coord(), None);
            (s, n.scale())
        }),
    }
}

fn slot(info: &gltf::texture::Info) -> TextureSlot {
    let transform = info.texture_transform();
    let texcoord = transform
        .as_ref()
        .and_then(|t| t.tex_coord())
        .unwrap_or(info.tex_coord());
    let transform = transform.map(|t| UvTransform {
        offset: Vec2::from_array(t.offset()),
        rotation: t.rotation(),
        scale: Vec2::from_array(t.scale()),
    });
    sampled(&info.texture(), texcoord, transform)
}

fn sampled(texture: &gltf::Texture, texcoord: u32, transform: Option<UvTransform>) -> TextureSlot {
    let wrap = |w: gltf::texture::WrappingMode| match w {
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
    };
    let sampler = texture.sampler();
    TextureSlot {
        image: texture.source().index(),
        texcoord,
        transform,
        wrap: [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())],
        nearest: sampler.mag_filter() == Some(gltf::texture::MagFilter::Nearest),
    }
}
