//! What the reader returns: world-space primitives with every UV set, materials reduced to
//! what the tools use, and the images they name.

use glam::{Mat4, Vec2, Vec3};
use std::path::PathBuf;

/// A model as read: every triangle primitive of the default scene in world space.
pub struct Model {
    /// The primitives, in scene order (glTF: depth-first over nodes, then primitive order;
    /// OBJ: one per object and material).
    pub primitives: Vec<Primitive>,
    /// Materials, indexed by [`Primitive::material`].
    pub materials: Vec<Material>,
    /// Images, indexed by [`TextureSlot::image`]; decoded by [`Model::image`].
    pub images: Vec<ImageSource>,
    /// Things skipped or changed while reading, one line each.
    pub warnings: Vec<String>,
    /// Every file read (the model first), canonical, so that no output replaces one.
    pub files: Vec<PathBuf>,
    /// The parsed file, which writers of the model edit.
    pub source: Source,
}

/// The file a [`Model`] came from.
pub enum Source {
    /// A glTF or GLB file, with its buffers (compressed geometry decoded).
    Gltf(Box<crate::Opened>),
    /// A Wavefront OBJ file.
    Obj,
}

/// Triangles of one glTF primitive placed by one node (or of one OBJ object).
#[derive(Clone, Debug, Default)]
pub struct Primitive {
    /// Positions in world space (node transform or skin applied).
    pub positions: Vec<Vec3>,
    /// Unit normals in world space, where the file has them (zero where a file's are not
    /// usable).
    pub normals: Option<Vec<Vec3>>,
    /// glTF `TANGENT`s in world space where the file has them: unit `xyz` and the bitangent
    /// sign `w` (flipped under a mirroring transform), as normal maps read them.
    pub tangents: Option<Vec<[f32; 4]>>,
    /// Texture coordinates by set (`TEXCOORD_n` is `uvs[n]`), glTF orientation (v down),
    /// dequantised; `None` for a set this primitive lacks.
    pub uvs: Vec<Option<Vec<Vec2>>>,
    /// Triangles indexing `positions`, counter-clockwise seen from the front in world space
    /// (strips and fans triangulated, mirrored transforms turned round: see `flipped`).
    pub triangles: Vec<[u32; 3]>,
    /// Index into [`Model::materials`], `None` for the format's default material.
    pub material: Option<usize>,
    /// Where in the file it came from.
    pub origin: Origin,
    /// Whether the triangles were turned round against the file's order because the node
    /// transform mirrors; a writer that keeps that transform must turn them back.
    pub flipped: bool,
    /// The transform from the file's coordinates to world space (identity for OBJ and for
    /// skinned meshes, whose joints place them).
    pub world: Mat4,
}

impl Primitive {
    /// Texture coordinates of `set`, if this primitive has them.
    pub fn uv_set(&self, set: u32) -> Option<&[Vec2]> {
        self.uvs.get(set as usize)?.as_deref()
    }
}

/// Where a primitive came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Origin {
    /// glTF node (OBJ: 0).
    pub node: usize,
    /// glTF mesh (OBJ: the object).
    pub mesh: usize,
    /// Primitive within the mesh (OBJ: 0).
    pub primitive: usize,
}

/// A metallic-roughness material, as far as the tools read one.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Its name in the file (may be empty).
    pub name: String,
    /// Linear RGBA, multiplied with the texture.
    pub base_colour: [f32; 4],
    /// The base colour texture (sRGB).
    pub base_colour_texture: Option<TextureSlot>,
    /// Metalness factor.
    pub metallic: f32,
    /// Roughness factor.
    pub roughness: f32,
    /// Roughness in G, metalness in B (linear).
    pub metallic_roughness_texture: Option<TextureSlot>,
    /// The tangent-space normal map, with its `scale`.
    pub normal_texture: Option<(TextureSlot, f32)>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: String::new(),
            base_colour: [1.0; 4],
            base_colour_texture: None,
            metallic: 0.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            normal_texture: None,
        }
    }
}

/// A texture as a material uses it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureSlot {
    /// Index into [`Model::images`].
    pub image: usize,
    /// The `TEXCOORD_n` set it reads (after `KHR_texture_transform`'s override).
    pub texcoord: u32,
    /// `KHR_texture_transform`, applied to the coordinates before the lookup.
    pub transform: Option<UvTransform>,
    /// Wrapping in u and v.
    pub wrap: [Wrap; 2],
    /// Whether magnification is nearest-neighbour rather than linear.
    pub nearest: bool,
}

/// How coordinates outside [0, 1] wrap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// Tile.
    Repeat,
    /// Hold the edge texel.
    ClampToEdge,
    /// Tile, every other copy mirrored.
    MirroredRepeat,
}

/// `KHR_texture_transform`: `uv' = offset + R(rotation) · (scale ⊙ uv)`, with the
/// extension's rotation convention (counter-clockwise in UV space, which has v down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    /// Added last.
    pub offset: Vec2,
    /// Radians.
    pub rotation: f32,
    /// Applied first.
    pub scale: Vec2,
}

impl UvTransform {
    /// The transformed coordinates.
    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let (s, c) = self.rotation.sin_cos();
        let p = uv * self.scale;
        self.offset + Vec2::new(c * p.x + s * p.y, -s * p.x + c * p.y)
    }
}

/// Where an image's bytes are.
#[derive(Clone, Debug)]
pub enum ImageSource {
    /// Image `n` of the glTF document.
    Gltf(usize),
    /// A file (an OBJ material's `map_Kd`), already confined to the model's folder.
    File(PathBuf),
}

impl Model {
    /// Every triangle of the model as one list over one vertex array: (positions,
    /// triangles), primitives in order.
    pub fn soup(&self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for p in &self.primitives {
            let base = positions.len() as u32;
            positions.extend_from_slice(&p.positions);
            triangles.extend(p.triangles.iter().map(|t| t.map(|i| base + i)));
        }
        (positions, triangles)
    }

    /// Every triangle's world-space corners, primitives in order.
    pub fn triangle_corners(&self) -> Vec<[Vec3; 3]> {
        self.primitives
            .iter()
            .flat_map(|p| {
                p.triangles
                    .iter()
                    .map(|t| t.map(|i| p.positions[i as usize]))
            })
            .collect()
    }

    /// How many triangles the model has.
    pub fn triangle_count(&self) -> usize {
        self.primitives.iter().map(|p| p.triangles.len()).sum()
    }

    /// The glTF file this model was read from, if it was one.
    pub fn gltf(&self) -> Option<&crate::Opened> {
        match &self.source {
            Source::Gltf(o) => Some(o),
            Source::Obj => None,
        }
    }

    /// Image `i`: its bytes, decoded within [`sdf_io::decode_image`]'s limits.
    pub fn image(&self, i: usize) -> crate::Result<crate::Image> {
        match (&self.images[i], &self.source) {
            (ImageSource::Gltf(n), Source::Gltf(opened)) => {
                let image = opened
                    .document
                    .images()
                    .nth(*n)
                    .ok_or_else(|| crate::Error::Malformed(format!("no image {n}")))?;
                opened.image(&image)
            }
            (ImageSource::File(path), _) => {
                let bytes = sdf_io::read_file("texture map", path, sdf_io::limits::IMAGE)?;
                let pixels =
                    sdf_io::decode_image(&bytes, None).map_err(|reason| crate::Error::Image {
                        index: i,
                        name: format!(" (`{}`)", path.display()),
                        reason,
                    })?;
                Ok(crate::Image {
                    pixels,
                    bytes,
                    mime: String::new(),
                    file: Some(path.clone()),
                })
            }
            (ImageSource::Gltf(_), Source::Obj) => Err(crate::Error::Malformed(
                "a glTF image in an OBJ model".into(),
            )),
        }
    }
}
