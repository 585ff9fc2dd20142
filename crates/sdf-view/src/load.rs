//! Model loading: glTF/GLB and OBJ(+MTL) into a flat, world-space triangle soup.
//!
//! Everything is flattened to world space on load (node transforms applied), because the
//! renderer has a single BVH and the reference pattern is evaluated at world-space points.
//! Per-corner attributes are stored on the triangle so that seams (split UVs or normals) need no
//! index indirection while shading.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Mat3, Vec2, Vec3, Vec4};

use crate::error::{Result, ViewError};
use crate::texture::{ColourSpace, Filter, Image, Texture, WrapMode};

/// A texture slot of a material: which [`Model::textures`] entry and which UV set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    pub texture: usize,
    /// Which of the triangle's two UV slots ([`Triangle::uv`]) the texture reads. For glTF
    /// the base colour reads slot 0 and the metallic-roughness texture slot 1, each holding
    /// the `TEXCOORD_n` its material names ([`Material::uv_sets`]); OBJ has one set.
    pub texcoord: u32,
    /// `KHR_texture_transform`, applied to the UVs before the lookup.
    pub transform: Option<UvTransform>,
}

impl TextureRef {
    pub fn new(texture: usize, texcoord: u32) -> Self {
        TextureRef {
            texture,
            texcoord,
            transform: None,
        }
    }
}

/// `KHR_texture_transform`: `uv' = offset + R(rotation) · (scale ⊙ uv)`, with the extension's
/// rotation convention (counter-clockwise in UV space, which has `v` down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub offset: Vec2,
    pub rotation: f32,
    pub scale: Vec2,
}

impl UvTransform {
    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let (s, c) = self.rotation.sin_cos();
        let p = uv * self.scale;
        self.offset + Vec2::new(c * p.x + s * p.y, -s * p.x + c * p.y)
    }
}

/// glTF metallic-roughness material, reduced to what the integrator uses.
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// Linear RGBA factor, multiplied with the texture.
    pub base_colour: Vec4,
    pub base_colour_texture: Option<TextureRef>,
    pub metallic: f32,
    pub roughness: f32,
    /// glTF: roughness in G, metallic in B (linear).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// The `TEXCOORD_n` sets loaded into a triangle's UV slots 0 and 1 (glTF).
    pub uv_sets: [u32; 2],
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            base_colour: Vec4::new(0.8, 0.8, 0.8, 1.0),
            base_colour_texture: None,
            metallic: 0.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            uv_sets: [0, 1],
        }
    }
}

impl Material {
    /// Whether the file asks for a specular lobe (anything but a rough dielectric).
    pub fn wants_ggx(&self) -> bool {
        self.metallic > 0.0 || self.roughness < 1.0 || self.metallic_roughness_texture.is_some()
    }
}

/// One world-space triangle with per-corner shading attributes.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    pub p: [Vec3; 3],
    /// Unit shading normals (from the file, or area-weighted over welded positions).
    pub n: [Vec3; 3],
    /// Two UV slots (see [`TextureRef::texcoord`]), glTF orientation (v down).
    pub uv: [[Vec2; 3]; 2],
    pub material: u32,
}

impl Triangle {
    pub fn geometric_normal(&self) -> Vec3 {
        (self.p[1] - self.p[0])
            .cross(self.p[2] - self.p[0])
            .normalize_or_zero()
    }
}

/// Axis-aligned bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Bounds {
    pub fn centre(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }
    /// Radius of the bounding sphere around [`Bounds::centre`].
    pub fn radius(&self) -> f32 {
        0.5 * (self.max - self.min).length()
    }
}

pub use sdf_model::COORDINATE_LIMIT;

/// Options for [`Model::load`].
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Replace every material's base colour texture with this file (UV set 0, factor 1).
    pub texture: Option<PathBuf>,
    /// Whether the model may name files outside its folder.
    pub access: sdf_io::Access,
}

/// A loaded scene: triangles, materials and textures.
#[derive(Clone, Debug, Default)]
pub struct Model {
    pub triangles: Vec<Triangle>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    /// Non-fatal oddities met while loading (skipped primitives, missing MTL, ...).
    pub warnings: Vec<String>,
}

impl Model {
    /// Load a `.gltf`, `.glb` or `.obj` file by extension.
    pub fn load(path: &Path, options: &LoadOptions) -> Result<Model> {
        if !path.exists() {
            return Err(ViewError::NotFound(path.to_path_buf()));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        let mut model = match ext.as_str() {
            "gltf" | "glb" => load_gltf(path, options.access)?,
            "obj" => load_obj(path, options.access)?,
            _ => {
                return Err(ViewError::model(
                    path,
                    "unknown model format (expected .gltf, .glb or .obj)",
                ));
            }
        };
        // Non-finite vertices would poison the BVH bounds: drop those faces, say so.
        let before = model.triangles.len();
        model
            .triangles
            .retain(|t| t.p.iter().all(|p| p.is_finite()));
        if model.triangles.is_empty() && before > 0 {
            return Err(ViewError::model(
                path,
                format!(
                    "the vertex positions of all {before} faces are not finite (NaN or infinite)"
                ),
            ));
        }
        if model.triangles.len() < before {
            model.warnings.push(format!(
                "{} faces with non-finite vertices skipped",
                before - model.triangles.len()
            ));
        }
        if model.triangles.is_empty() {
            return Err(ViewError::model(path, "no triangles in the default scene"));
        }
        // Far-out coordinates overflow the BVH builder (obvhs panics) and the camera fit.
        let b = model.bounds();
        let largest = b.min.abs().max(b.max.abs()).max_element();
        sdf_model::check_coordinate_extent(largest)
            .map_err(|e| ViewError::model(path, e.to_string()))?;
        if let Some(tex) = &options.texture {
            model.override_texture(tex)?;
        }
        Ok(model)
    }

    /// Use `path` as base colour texture (UV set 0, factor white) on every material.
    pub fn override_texture(&mut self, path: &Path) -> Result<()> {
        let image = Arc::new(Image::load(path, ColourSpace::Srgb)?);
        let texture = self.textures.len();
        self.textures.push(Texture::new(image));
        if self.materials.is_empty() {
            self.materials.push(Material::default());
        }
        for m in &mut self.materials {
            m.base_colour = Vec4::ONE;
            m.base_colour_texture = Some(TextureRef::new(texture, 0));
        }
        Ok(())
    }

    pub fn bounds(&self) -> Bounds {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for t in &self.triangles {
            for p in t.p {
                min = min.min(p);
                max = max.max(p);
            }
        }
        Bounds { min, max }
    }

    /// Material of a triangle, tolerant of out-of-range indices.
    #[inline]
    pub fn material(&self, index: u32) -> &Material {
        static DEFAULT: std::sync::OnceLock<Material> = std::sync::OnceLock::new();
        self.materials
            .get(index as usize)
            .unwrap_or_else(|| DEFAULT.get_or_init(Material::default))
    }
}

/// Fill in area-weighted vertex normals for triangles whose file had none. Corners are welded
/// by exact position so UV seams do not show up as shading creases.
pub fn compute_normals(tris: &mut [Triangle]) {
    let key = |p: Vec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
    let mut acc: HashMap<[u32; 3], Vec3> = HashMap::with_capacity(tris.len());
    for t in tris.iter() {
        // |cross| is twice the area: the unnormalised cross product is the area weight.
        let n = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
        for p in t.p {
            *acc.entry(key(p)).or_insert(Vec3::ZERO) += n;
        }
    }
    for t in tris.iter_mut() {
        let ng = t.geometric_normal();
        for i in 0..3 {
            let n = acc[&key(t.p[i])].normalize_or_zero();
            t.n[i] = if n == Vec3::ZERO { ng } else { n };
        }
    }
}

// ---------------------------------------------------------------------------------------------
// glTF

fn wrap(mode: gltf::texture::WrappingMode) -> WrapMode {
    match mode {
        gltf::texture::WrappingMode::Repeat => WrapMode::Repeat,
        gltf::texture::WrappingMode::ClampToEdge => WrapMode::ClampToEdge,
        gltf::texture::WrappingMode::MirroredRepeat => WrapMode::MirroredRepeat,
    }
}

struct GltfTextures<'a> {
    images: &'a [image::DynamicImage],
    decoded: HashMap<(usize, ColourSpace), Arc<Image>>,
    textures: Vec<Texture>,
    warnings: Vec<String>,
}

impl GltfTextures<'_> {
    fn get(&mut self, info: &gltf::texture::Info, space: ColourSpace) -> Option<TextureRef> {
        let info_tex = info.texture();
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
        let index = info_tex.source().index();
        let data = self.images.get(index)?;
        let image = match self.decoded.get(&(index, space)) {
            Some(i) => i.clone(),
            None => {
                let img = Arc::new(Image::from_dynamic(data, space));
                self.decoded.insert((index, space), img.clone());
                img
            }
        };
        let sampler = info_tex.sampler();
        let texture = Texture {
            image,
            wrap_s: wrap(sampler.wrap_s()),
            wrap_t: wrap(sampler.wrap_t()),
            filter: match sampler.mag_filter() {
                Some(gltf::texture::MagFilter::Nearest) => Filter::Nearest,
                _ => Filter::Linear,
            },
        };
        self.textures.push(texture);
        Some(TextureRef {
            texture: self.textures.len() - 1,
            texcoord,
            transform,
        })
    }
}

fn load_gltf(path: &Path, access: sdf_io::Access) -> Result<Model> {
    let fail = |message: String| ViewError::model(path, message);
    let opened = sdf_model::open(path, access).map_err(|e| fail(e.to_string()))?;
    let doc = &opened.document;
    let images = doc
        .images()
        .map(|image| {
            opened
                .image(&image)
                .map(|i| i.pixels)
                .map_err(|e| fail(e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;
    let buffers = &opened.buffers;
    let mut tex = GltfTextures {
        images: &images,
        decoded: HashMap::new(),
        textures: Vec::new(),
        warnings: Vec::new(),
    };

    // Materials in file order; the glTF default material goes last.
    let mut materials = Vec::new();
    for m in doc.materials() {
        let pbr = m.pbr_metallic_roughness();
        let base_colour_texture = pbr
            .base_color_texture()
            .and_then(|i| tex.get(&i, ColourSpace::Srgb));
        let metallic_roughness_texture = pbr
            .metallic_roughness_texture()
            .and_then(|i| tex.get(&i, ColourSpace::Linear));
        // Each texture reads its own slot, holding the set its material names: any
        // `TEXCOORD_n` (a bake's atlas may be set 2) costs no more memory than two sets.
        let mut uv_sets = [0, 1];
        let mut slot = |t: Option<TextureRef>, k: usize| {
            t.map(|t| {
                uv_sets[k] = t.texcoord;
                TextureRef {
                    texcoord: k as u32,
                    ..t
                }
            })
        };
        let base_colour_texture = slot(base_colour_texture, 0);
        let metallic_roughness_texture = slot(metallic_roughness_texture, 1);
        materials.push(Material {
            name: m.name().unwrap_or("").to_string(),
            base_colour: Vec4::from_array(pbr.base_color_factor()),
            base_colour_texture,
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            metallic_roughness_texture,
            uv_sets,
        });
    }
    let default_material = materials.len() as u32;
    // Primitives without a material: white rough dielectric, closer to what viewers show than
    // the spec's fully metallic default.
    materials.push(Material {
        name: "gltf-default".into(),
        base_colour: Vec4::ONE,
        ..Material::default()
    });

    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .ok_or_else(|| ViewError::model(path, "glTF has no scene"))?;

    let mut triangles = Vec::new();
    let mut warnings = Vec::new();
    for (node, world) in
        sdf_model::scene_nodes(&scene, doc.nodes().len()).map_err(|e| fail(e.to_string()))?
    {
        let Some(mesh) = node.mesh() else { continue };
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        for prim in mesh.primitives() {
            sdf_model::check_primitive(&mesh, &prim).map_err(|e| fail(e.to_string()))?;
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
            let Some(positions) = reader.read_positions() else {
                warnings.push(format!(
                    "mesh {}: primitive without POSITION skipped",
                    mesh.index()
                ));
                continue;
            };
            let positions: Vec<Vec3> = positions
                .map(|p| world.transform_point3(Vec3::from_array(p)))
                .collect();
            let normals: Option<Vec<Vec3>> = reader.read_normals().map(|it| {
                it.map(|n| (normal_matrix * Vec3::from_array(n)).normalize_or_zero())
                    .collect()
            });
            let uv = |set: u32| -> Option<Vec<Vec2>> {
                reader
                    .read_tex_coords(set)
                    .map(|t| t.into_f32().map(Vec2::from_array).collect())
            };
            let material = prim
                .material()
                .index()
                .map_or(default_material, |i| i as u32);
            let m = &materials[material as usize];
            let sets = m.uv_sets;
            let uv0 = uv(sets[0]);
            let uv1 = uv(sets[1]);
            let used = [
                m.base_colour_texture.is_some(),
                m.metallic_roughness_texture.is_some(),
            ];
            for k in 0..2 {
                if used[k] && [&uv0, &uv1][k].is_none() {
                    warnings.push(format!(
                        "mesh {}: the material reads TEXCOORD_{}, which the primitive lacks",
                        mesh.index(),
                        sets[k]
                    ));
                }
            }
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..positions.len() as u32).collect(),
            };
            use gltf::mesh::Mode;
            let faces: Vec<[u32; 3]> = match prim.mode() {
                Mode::Triangles => indices
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect(),
                Mode::TriangleStrip => (2..indices.len())
                    .map(|i| {
                        if i % 2 == 0 {
                            [indices[i - 2], indices[i - 1], indices[i]]
                        } else {
                            [indices[i - 1], indices[i - 2], indices[i]]
                        }
                    })
                    .collect(),
                Mode::TriangleFan => (2..indices.len())
                    .map(|i| [indices[0], indices[i - 1], indices[i]])
                    .collect(),
                other => {
                    warnings.push(format!(
                        "mesh {}: {other:?} primitive skipped (not triangles)",
                        mesh.index()
                    ));
                    continue;
                }
            };
            let mut part = Vec::with_capacity(faces.len());
            let n_verts = positions.len() as u32;
            let mut bad = 0usize;
            for f in faces {
                if f.iter().any(|&i| i >= n_verts) {
                    bad += 1;
                    continue;
                }
                let get_uv = |set: &Option<Vec<Vec2>>, i: u32| {
                    set.as_ref()
                        .and_then(|s| s.get(i as usize).copied())
                        .unwrap_or(Vec2::ZERO)
                };
                let corner = |k: usize| f[k] as usize;
                part.push(Triangle {
                    p: [
                        positions[corner(0)],
                        positions[corner(1)],
                        positions[corner(2)],
                    ],
                    n: match &normals {
                        Some(n) => [
                            n.get(corner(0)).copied().unwrap_or(Vec3::ZERO),
                            n.get(corner(1)).copied().unwrap_or(Vec3::ZERO),
                            n.get(corner(2)).copied().unwrap_or(Vec3::ZERO),
                        ],
                        None => [Vec3::ZERO; 3],
                    },
                    uv: [
                        [get_uv(&uv0, f[0]), get_uv(&uv0, f[1]), get_uv(&uv0, f[2])],
                        [get_uv(&uv1, f[0]), get_uv(&uv1, f[1]), get_uv(&uv1, f[2])],
                    ],
                    material,
                });
            }
            if bad > 0 {
                warnings.push(format!(
                    "mesh {}: {bad} faces with bad indices skipped",
                    mesh.index()
                ));
            }
            if normals.is_none() {
                compute_normals(&mut part);
            } else {
                fix_zero_normals(&mut part);
            }
            triangles.extend(part);
        }
    }
    warnings.extend(tex.warnings);
    Ok(Model {
        triangles,
        materials,
        textures: tex.textures,
        warnings,
    })
}

/// Zero-length normals in a file (it happens) fall back to the face normal.
fn fix_zero_normals(tris: &mut [Triangle]) {
    for t in tris {
        let ng = t.geometric_normal();
        for n in &mut t.n {
            if !n.is_finite() || n.length_squared() < 1e-12 {
                *n = ng;
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// OBJ

/// The image a `map_Kd` names, inside `folder`: the whole value, or its last word
/// (`map_Kd -s 1 1 1 file.png` puts options before the file name). `None` if neither exists.
fn resolve_map(folder: &sdf_io::Folder, name: &str) -> Result<Option<PathBuf>> {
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

fn load_obj(path: &Path, access: sdf_io::Access) -> Result<Model> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let bytes = sdf_io::read_file("model", path, sdf_io::limits::MODEL)?;
    sdf_io::check_obj_indices(&bytes).map_err(|e| ViewError::model(path, format!("OBJ: {e}")))?;
    let folder = sdf_io::Folder::of(path, access)?;
    // tobj reports only "cannot open" for a material library; the real reason is kept here.
    let refused: std::cell::RefCell<Option<sdf_io::Error>> = Default::default();
    let (models, mtl) = tobj::load_obj_buf(&mut &bytes[..], &opts, |name| {
        let read = folder.read(
            "material library",
            &name.to_string_lossy(),
            sdf_io::limits::TEXT,
        );
        match read {
            Ok(text) => tobj::load_mtl_buf(&mut &text[..]),
            Err(e) => {
                if !matches!(e, sdf_io::Error::Missing { .. }) {
                    *refused.borrow_mut() = Some(e);
                }
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    })
    .map_err(|e| ViewError::model(path, format!("OBJ: {e}")))?;
    if let Some(e) = refused.into_inner() {
        return Err(e.into());
    }
    let mut warnings = Vec::new();
    let mut materials = Vec::new();
    let mut textures = Vec::new();
    match mtl {
        Ok(mtls) => {
            for m in mtls {
                let mut mat = Material {
                    name: m.name.clone(),
                    ..Material::default()
                };
                if let Some(kd) = m.diffuse {
                    mat.base_colour = Vec4::new(kd[0], kd[1], kd[2], 1.0);
                }
                if let Some(map) = m.diffuse_texture.as_deref().filter(|s| !s.is_empty()) {
                    match resolve_map(&folder, map)? {
                        Some(p) => {
                            let image = Arc::new(Image::load(&p, ColourSpace::Srgb)?);
                            textures.push(Texture::new(image));
                            // Exporters often write Kd 0.8 next to map_Kd; like most viewers we
                            // show the texture as is.
                            mat.base_colour = Vec4::ONE;
                            mat.base_colour_texture = Some(TextureRef::new(textures.len() - 1, 0));
                        }
                        None => warnings.push(format!("map_Kd {map}: not found, ignored")),
                    }
                }
                materials.push(mat);
            }
        }
        Err(tobj::LoadError::OpenFileFailed) | Err(tobj::LoadError::GenericFailure) => {}
        Err(e) => warnings.push(format!("MTL: {e}, using default material")),
    }
    let default_material = materials.len() as u32;
    materials.push(Material::default());

    let mut triangles = Vec::new();
    for m in models {
        let mesh = &m.mesh;
        let pos = |i: u32| {
            let i = i as usize * 3;
            Vec3::new(
                mesh.positions[i],
                mesh.positions[i + 1],
                mesh.positions[i + 2],
            )
        };
        let has_n = !mesh.normal_indices.is_empty() && !mesh.normals.is_empty();
        let has_uv = !mesh.texcoord_indices.is_empty() && !mesh.texcoords.is_empty();
        let material = mesh
            .material_id
            .filter(|&i| i < default_material as usize)
            .map_or(default_material, |i| i as u32);
        let n_pos = (mesh.positions.len() / 3) as u32;
        let mut part = Vec::with_capacity(mesh.indices.len() / 3);
        for (f, face) in mesh.indices.chunks_exact(3).enumerate() {
            if face.iter().any(|&i| i >= n_pos) {
                continue;
            }
            let mut t = Triangle {
                p: [pos(face[0]), pos(face[1]), pos(face[2])],
                n: [Vec3::ZERO; 3],
                uv: [[Vec2::ZERO; 3]; 2],
                material,
            };
            for k in 0..3 {
                if let Some(&ni) = mesh.normal_indices.get(3 * f + k).filter(|_| has_n)
                    && let Some(n) = mesh.normals.get(ni as usize * 3..ni as usize * 3 + 3)
                {
                    t.n[k] = Vec3::new(n[0], n[1], n[2]).normalize_or_zero();
                }
                if let Some(&ti) = mesh.texcoord_indices.get(3 * f + k).filter(|_| has_uv)
                    && let Some(uv) = mesh.texcoords.get(ti as usize * 2..ti as usize * 2 + 2)
                {
                    // OBJ v points up, glTF (our convention) down.
                    let uv = Vec2::new(uv[0], 1.0 - uv[1]);
                    t.uv[0][k] = uv;
                    t.uv[1][k] = uv;
                }
            }
            part.push(t);
        }
        if has_n {
            fix_zero_normals(&mut part);
        } else {
            compute_normals(&mut part);
        }
        triangles.extend(part);
    }
    Ok(Model {
        triangles,
        materials,
        textures,
        warnings,
    })
}
