//! Model loading: what [`sdf_model::read`] gives, as a flat, world-space triangle soup.
//!
//! Everything is flattened to world space on load (node transforms applied), because the
//! renderer has a single BVH and the reference pattern is evaluated at world-space points.
//! Per-corner attributes are stored on the triangle so that seams (split UVs or normals) need no
//! index indirection while shading.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};

use crate::error::{Result, ViewError};
use crate::texture::{ColourSpace, Filter, Image, Texture, WrapMode};

/// A texture slot of a material: which [`Model::textures`] entry and which UV set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    /// Index into [`Model::textures`].
    pub texture: usize,
    /// Which of the triangle's UV slots ([`Triangle::uv`]) the texture reads. For glTF the
    /// base colour reads slot 0, the metallic-roughness texture slot 1 and the normal map
    /// slot 2, each holding the `TEXCOORD_n` its material names ([`Material::uv_sets`]);
    /// OBJ has one set.
    pub texcoord: u32,
    /// `KHR_texture_transform`, applied to the UVs before the lookup.
    pub transform: Option<UvTransform>,
}

impl TextureRef {
    /// A slot reading `texture` through UV set `texcoord`, untransformed.
    pub fn new(texture: usize, texcoord: u32) -> Self {
        TextureRef {
            texture,
            texcoord,
            transform: None,
        }
    }
}

pub use sdf_model::UvTransform;

/// glTF metallic-roughness material, reduced to what the integrator uses.
#[derive(Clone, Debug)]
pub struct Material {
    /// The file's material name (for messages).
    pub name: String,
    /// Linear RGBA factor, multiplied with the texture.
    pub base_colour: Vec4,
    /// Base colour texture (sRGB), multiplied by `base_colour`.
    pub base_colour_texture: Option<TextureRef>,
    /// Metalness factor (multiplies the texture's B).
    pub metallic: f32,
    /// Roughness factor (multiplies the texture's G).
    pub roughness: f32,
    /// glTF: roughness in G, metallic in B (linear).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// Tangent-space normal map (glTF convention), read with the triangle's tangents.
    pub normal_texture: Option<TextureRef>,
    /// `normalTexture.scale`: multiplies the map's x and y.
    pub normal_scale: f32,
    /// The `TEXCOORD_n` sets loaded into a triangle's UV slots (glTF).
    pub uv_sets: [u32; UV_SLOTS],
}

/// UV slots per triangle corner: base colour, metallic-roughness, normal map.
pub const UV_SLOTS: usize = 3;

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            base_colour: Vec4::new(0.8, 0.8, 0.8, 1.0),
            base_colour_texture: None,
            metallic: 0.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
            uv_sets: [0, 1, 2],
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
#[derive(Clone, Copy, Debug, Default)]
pub struct Triangle {
    /// World-space corner positions.
    pub p: [Vec3; 3],
    /// Unit shading normals (from the file, or area-weighted over welded positions).
    pub n: [Vec3; 3],
    /// UV slots (see [`TextureRef::texcoord`]), glTF orientation (v down).
    pub uv: [[Vec2; 3]; UV_SLOTS],
    /// Tangents for the normal map: unit `xyz`, bitangent sign `w` (zero without a map).
    pub t: [Vec4; 3],
    /// Index into [`Model::materials`].
    pub material: u32,
}

impl Triangle {
    /// The unit face normal from the winding (zero for a degenerate triangle).
    pub fn geometric_normal(&self) -> Vec3 {
        (self.p[1] - self.p[0])
            .cross(self.p[2] - self.p[0])
            .normalize_or_zero()
    }
}

/// Axis-aligned bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Bounds {
    /// The box's centre.
    pub fn centre(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }
    /// Radius of the bounding sphere around [`Bounds::centre`].
    pub fn radius(&self) -> f32 {
        0.5 * (self.max - self.min).length()
    }
}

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
    /// World-space triangles, each naming its material.
    pub triangles: Vec<Triangle>,
    /// Materials, indexed by [`Triangle::material`].
    pub materials: Vec<Material>,
    /// Textures, indexed by [`TextureRef::texture`].
    pub textures: Vec<Texture>,
    /// Non-fatal oddities met while loading (skipped primitives, missing MTL, ...).
    pub warnings: Vec<String>,
}

impl Model {
    /// Loads a `.gltf`, `.glb` or `.obj` file through the one model reader
    /// ([`sdf_model::read`]), which sdf-bake uses too.
    pub fn load(path: &Path, options: &LoadOptions) -> Result<Model> {
        if !path.exists() {
            return Err(ViewError::NotFound(path.to_path_buf()));
        }
        let read = sdf_model::read(path, options.access)
            .map_err(|e| ViewError::model(path, e.to_string()))?;
        let mut model = from_read(&read).map_err(|e| ViewError::model(path, e.to_string()))?;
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

    /// The bounds of every triangle corner.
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
/// by position so UV seams do not show up as shading creases.
pub fn compute_normals(tris: &mut [Triangle]) {
    let key = |p: Vec3| sdf_core::weld::key(p);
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

/// MikkTSpace tangents of the normal map's UV slot (2) on a triangle soup (MikkTSpace
/// itself merges corners with equal attributes).
fn mikktspace_tangents(tris: &mut [Triangle]) {
    let uvs: Vec<Vec2> = tris.iter().flat_map(|t| t.uv[2]).collect();
    let positions: Vec<Vec3> = tris.iter().flat_map(|t| t.p).collect();
    let normals: Vec<Vec3> = tris.iter().flat_map(|t| t.n).collect();
    let faces: Vec<[u32; 3]> = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let tangents = sdf_model::tangent::tangents(&positions, &normals, &uvs, &faces);
    for (t, frame) in tris.iter_mut().zip(tangents.chunks_exact(3)) {
        t.t = [0, 1, 2].map(|k| Vec4::from_array(frame[k]));
    }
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

/// Textures decoded once per (image, colour space), one [`Texture`] per material slot.
struct Textures<'a> {
    read: &'a sdf_model::Model,
    decoded: HashMap<(usize, ColourSpace), Arc<Image>>,
    textures: Vec<Texture>,
}

impl Textures<'_> {
    fn get(
        &mut self,
        slot: &sdf_model::TextureSlot,
        space: ColourSpace,
    ) -> sdf_model::Result<TextureRef> {
        let image = match self.decoded.get(&(slot.image, space)) {
            Some(i) => i.clone(),
            None => {
                let pixels = self.read.image(slot.image)?.pixels;
                let image = Arc::new(Image::from_dynamic(&pixels, space));
                self.decoded.insert((slot.image, space), image.clone());
                image
            }
        };
        let wrap = |w: sdf_model::Wrap| match w {
            sdf_model::Wrap::Repeat => WrapMode::Repeat,
            sdf_model::Wrap::ClampToEdge => WrapMode::ClampToEdge,
            sdf_model::Wrap::MirroredRepeat => WrapMode::MirroredRepeat,
        };
        self.textures.push(Texture {
            image,
            wrap_s: wrap(slot.wrap[0]),
            wrap_t: wrap(slot.wrap[1]),
            filter: if slot.nearest {
                Filter::Nearest
            } else {
                Filter::Linear
            },
        });
        Ok(TextureRef {
            texture: self.textures.len() - 1,
            texcoord: slot.texcoord,
            transform: slot.transform,
        })
    }
}

/// The renderer's scene from the reader's primitives.
fn from_read(read: &sdf_model::Model) -> sdf_model::Result<Model> {
    let mut textures = Textures {
        read,
        decoded: HashMap::new(),
        textures: Vec::new(),
    };
    let mut materials = Vec::with_capacity(read.materials.len() + 1);
    for m in &read.materials {
        let base = m
            .base_colour_texture
            .as_ref()
            .map(|s| textures.get(s, ColourSpace::Srgb))
            .transpose()?;
        let mr = m
            .metallic_roughness_texture
            .as_ref()
            .map(|s| textures.get(s, ColourSpace::Linear))
            .transpose()?;
        let normal = m
            .normal_texture
            .as_ref()
            .map(|(s, _)| textures.get(s, ColourSpace::Linear))
            .transpose()?;
        // Each texture reads its own slot, holding the set its material names: any
        // `TEXCOORD_n` (a bake's atlas may be set 2) costs no more memory than three sets.
        let mut uv_sets = [0, 1, 2];
        let mut slot = |t: Option<TextureRef>, k: usize| {
            t.map(|t| {
                uv_sets[k] = t.texcoord;
                TextureRef {
                    texcoord: k as u32,
                    ..t
                }
            })
        };
        let base_colour_texture = slot(base, 0);
        let metallic_roughness_texture = slot(mr, 1);
        let normal_texture = slot(normal, 2);
        materials.push(Material {
            name: m.name.clone(),
            base_colour: Vec4::from_array(m.base_colour),
            base_colour_texture,
            metallic: m.metallic,
            roughness: m.roughness,
            metallic_roughness_texture,
            normal_texture,
            normal_scale: m.normal_texture.map_or(1.0, |(_, s)| s),
            uv_sets,
        });
    }
    let default_material = materials.len() as u32;
    materials.push(match read.source {
        // Primitives without a material: white rough dielectric, closer to what viewers
        // show than the spec's fully metallic default.
        sdf_model::Source::Gltf(_) => Material {
            name: "gltf-default".into(),
            base_colour: Vec4::ONE,
            ..Material::default()
        },
        sdf_model::Source::Obj => Material::default(),
    });
    let mut triangles = Vec::with_capacity(read.triangle_count());
    let mut warnings = read.warnings.clone();
    // OBJ triangles wound against their neighbours are turned round, as the bake writes them.
    let mut turned = match read.source {
        sdf_model::Source::Obj => {
            let (positions, tris) = read.soup();
            sdf_surface::winding::against_neighbours(&positions, &tris)
        }
        sdf_model::Source::Gltf(_) => Vec::new(),
    }
    .into_iter();
    for prim in &read.primitives {
        let material = prim.material.map_or(default_material, |m| m as u32);
        let m = &materials[material as usize];
        let sets = m.uv_sets.map(|s| prim.uv_set(s));
        let used = [
            m.base_colour_texture.is_some(),
            m.metallic_roughness_texture.is_some(),
            m.normal_texture.is_some(),
        ];
        // OBJ maps often come without `vt` (the texture then shows its corner texel):
        // only a glTF material that names a set the primitive lacks is worth a warning.
        let gltf = matches!(read.source, sdf_model::Source::Gltf(_));
        for k in 0..UV_SLOTS {
            if gltf && used[k] && sets[k].is_none() {
                warnings.push(format!(
                    "mesh {}: the material reads TEXCOORD_{}, which the primitive lacks",
                    prim.origin.mesh, m.uv_sets[k]
                ));
            }
        }
        let uv = |k: usize, i: u32| sets[k].map_or(Vec2::ZERO, |s| s[i as usize]);
        let mut part: Vec<Triangle> = prim
            .triangles
            .iter()
            .map(|&f| match turned.next() {
                Some(true) => [f[0], f[2], f[1]],
                _ => f,
            })
            .map(|f| Triangle {
                p: f.map(|i| prim.positions[i as usize]),
                n: match &prim.normals {
                    Some(n) => f.map(|i| n[i as usize]),
                    None => [Vec3::ZERO; 3],
                },
                uv: [0, 1, 2].map(|k| f.map(|i| uv(k, i))),
                t: match &prim.tangents {
                    Some(t) => f.map(|i| Vec4::from_array(t[i as usize])),
                    None => [Vec4::ZERO; 3],
                },
                material,
            })
            .collect();
        if prim.normals.is_some() {
            fix_zero_normals(&mut part);
        } else {
            compute_normals(&mut part);
        }
        // glTF: "when tangents are not specified, client implementations SHOULD calculate
        // tangents using default MikkTSpace algorithms" (on the normal map's UVs).
        if used[2] && sets[2].is_some() && prim.tangents.is_none() {
            mikktspace_tangents(&mut part);
        }
        triangles.extend(part);
    }
    Ok(Model {
        triangles,
        materials,
        textures: textures.textures,
        warnings,
    })
}
