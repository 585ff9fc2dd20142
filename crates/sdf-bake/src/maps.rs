//! The material maps a bake writes (`--maps`): which ones, MikkTSpace tangents, tangent-space
//! normals from the analytic height gradient, and the encodings (glTF conventions).

use anyhow::{Result, bail};
use glam::{Vec2, Vec3};

/// One map, named as Substance and Blender name them.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum MapKind {
    /// Base colour (sRGB).
    BaseColor,
    /// Height, 16-bit grey: 0 lowest, 65535 = `material.depth` above it.
    Height,
    /// Tangent-space normal, glTF convention (+X right, +Y up, OpenGL style).
    Normal,
    /// Roughness (linear).
    Roughness,
    /// Metallic (linear).
    Metallic,
    /// Flat colour per label (Substance ID map).
    Id,
}

impl MapKind {
    /// Every map, in the order of `--maps`' help.
    pub const ALL: [MapKind; 6] = [
        MapKind::BaseColor,
        MapKind::Height,
        MapKind::Normal,
        MapKind::Roughness,
        MapKind::Metallic,
        MapKind::Id,
    ];

    /// The map's name on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            MapKind::BaseColor => "basecolor",
            MapKind::Height => "height",
            MapKind::Normal => "normal",
            MapKind::Roughness => "roughness",
            MapKind::Metallic => "metallic",
            MapKind::Id => "id",
        }
    }
}

/// The maps to write.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapSet(Vec<MapKind>);

impl MapSet {
    /// The default set: what a glTF PBR material uses (`basecolor,normal,roughness,metallic`).
    pub const DEFAULT: &'static str = "basecolor,normal,roughness,metallic";

    /// Parses a comma-separated list of map names (at least one; repeats are fine).
    pub fn parse(list: &str) -> Result<MapSet> {
        let mut maps = Vec::new();
        for name in list.split(',').map(str::trim) {
            let Some(kind) = MapKind::ALL.iter().find(|k| k.name() == name) else {
                let names: Vec<&str> = MapKind::ALL.iter().map(|k| k.name()).collect();
                bail!("--maps: unknown map `{name}` (maps: {})", names.join(", "));
            };
            if !maps.contains(kind) {
                maps.push(*kind);
            }
        }
        maps.sort();
        Ok(MapSet(maps))
    }

    /// Whether `kind` is asked for.
    pub fn has(&self, kind: MapKind) -> bool {
        self.0.contains(&kind)
    }

    /// Whether the glTF gets a metallic-roughness texture (either of the two asked for:
    /// they travel together, G roughness, B metallic).
    pub fn metallic_roughness(&self) -> bool {
        self.has(MapKind::Roughness) || self.has(MapKind::Metallic)
    }

    /// The maps asked for.
    pub fn kinds(&self) -> &[MapKind] {
        &self.0
    }
}

/// Per-vertex MikkTSpace tangents `[x, y, z, w]` (`w`: bitangent sign) for triangles with
/// `positions`, unit `normals` and `uvs` in glTF's orientation (v down). The tangent follows
/// +u and the bitangent `w·(N × T)` follows −v (up the image), as glTF's normal maps expect
/// (the UVs are flipped to OpenGL's v-up for MikkTSpace, as glTF tools do). Where MikkTSpace
/// fails (degenerate input) any unit vector perpendicular to the normal is used.
pub fn tangents(
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
) -> Vec<[f32; 4]> {
    struct Geometry<'a> {
        positions: &'a [Vec3],
        normals: &'a [Vec3],
        uvs: &'a [Vec2],
        triangles: &'a [[u32; 3]],
        out: Vec<[f32; 4]>,
        set: Vec<bool>,
    }
    impl mikktspace::Geometry for Geometry<'_> {
        fn num_faces(&self) -> usize {
            self.triangles.len()
        }
        fn num_vertices_of_face(&self, _: usize) -> usize {
            3
        }
        fn position(&self, f: usize, v: usize) -> [f32; 3] {
            self.positions[self.triangles[f][v] as usize].to_array()
        }
        fn normal(&self, f: usize, v: usize) -> [f32; 3] {
            self.normals[self.triangles[f][v] as usize].to_array()
        }
        fn tex_coord(&self, f: usize, v: usize) -> [f32; 2] {
            let t = self.uvs[self.triangles[f][v] as usize];
            [t.x, 1.0 - t.y]
        }
        fn set_tangent_encoded(&mut self, tangent: [f32; 4], f: usize, v: usize) {
            let i = self.triangles[f][v] as usize;
            // The first face's value: an indexed vertex has one tangent.
            if !self.set[i] {
                self.out[i] = tangent;
                self.set[i] = true;
            }
        }
    }
    let mut g = Geometry {
        positions,
        normals,
        uvs,
        triangles,
        out: vec![[0.0; 4]; positions.len()],
        set: vec![false; positions.len()],
    };
    mikktspace::generate_tangents(&mut g);
    g.out
        .into_iter()
        .zip(normals)
        .map(|(t, &n)| {
            let v = Vec3::new(t[0], t[1], t[2]);
            let v = (v - n * v.dot(n)).normalize_or_zero();
            if v.is_finite() && v != Vec3::ZERO {
                let w = if t[3] < 0.0 { -1.0 } else { 1.0 };
                [v.x, v.y, v.z, w]
            } else {
                let any = n.any_orthonormal_vector();
                [any.x, any.y, any.z, 1.0]
            }
        })
        .collect()
}

/// The tangent-space normal of a height field with surface gradient `slope` (depth ×
/// gradient of the height, a vector in the tangent plane) in the frame of unit normal `n`
/// and tangent `t` (`w` the bitangent sign): `normalize(−slope·T, −slope·B, 1)`, with `T`
/// made perpendicular to `n` and `B = w·(n × T)`.
pub fn tangent_space_normal(slope: Vec3, n: Vec3, t: Vec3, w: f32) -> Vec3 {
    let n = n.normalize_or_zero();
    let mut t = (t - n * t.dot(n)).normalize_or_zero();
    if t == Vec3::ZERO || !t.is_finite() {
        t = n.any_orthonormal_vector();
    }
    let b = n.cross(t) * w;
    let s = slope - n * slope.dot(n);
    Vec3::new(-s.dot(t), -s.dot(b), 1.0).normalize()
}

/// A unit normal in `[−1, 1]³` as 8-bit RGB (`(n + 1)/2`, linear, as glTF reads it).
pub fn encode_normal(n: [f32; 3]) -> [u8; 3] {
    n.map(|c| ((c.clamp(-1.0, 1.0) * 0.5 + 0.5) * 255.0 + 0.5) as u8)
}

/// A value in `[0, 1]` as 8 bits (linear).
pub fn encode_unit8(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// A value in `[0, 1]` as 16 bits (linear).
pub fn encode_unit16(x: f32) -> u16 {
    (x.clamp(0.0, 1.0) * 65535.0 + 0.5) as u16
}

/// The flat ID colour of a label (`u32::MAX`: none, black): a hash spread over hues, bright
/// enough to tell apart.
pub fn id_colour(label: u32) -> [u8; 3] {
    if label == u32::MAX {
        return [0, 0, 0];
    }
    let h = sdf_core::style::hash_unit(label as u64, 0x6964);
    let s = sdf_core::style::hash_unit(label as u64, 0x7361);
    // HSV with v = 1, s in [0.5, 1].
    let (hue, sat) = (h * 6.0, 0.5 + 0.5 * s);
    let f = hue.fract();
    let (p, q, t) = (1.0 - sat, 1.0 - sat * f, 1.0 - sat * (1.0 - f));
    let rgb = match hue as u32 {
        0 => [1.0, t, p],
        1 => [q, 1.0, p],
        2 => [p, 1.0, t],
        3 => [p, q, 1.0],
        4 => [t, p, 1.0],
        _ => [1.0, p, q],
    };
    rgb.map(encode_unit8)
}

/// Writes 16-bit grey PNG bytes.
pub fn encode_png16(width: usize, height: usize, grey: &[u16]) -> Result<Vec<u8>> {
    // The image crate takes 16-bit samples in native byte order.
    let native: Vec<u8> = grey.iter().flat_map(|v| v.to_ne_bytes()).collect();
    crate::output::encode_png_as(width, height, &native, image::ExtendedColorType::L16)
}

/// Writes 8-bit grey PNG bytes.
pub fn encode_png8(width: usize, height: usize, grey: &[u8]) -> Result<Vec<u8>> {
    crate::output::encode_png_as(width, height, grey, image::ExtendedColorType::L8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_names_parse_and_unknown_ones_are_refused() {
        let set = MapSet::parse("normal,basecolor,normal").unwrap();
        assert_eq!(set.kinds(), &[MapKind::BaseColor, MapKind::Normal]);
        let err = MapSet::parse("basecolor,shiny").unwrap_err().to_string();
        assert!(err.contains("unknown map `shiny`"), "{err}");
        assert!(MapSet::parse(MapSet::DEFAULT).unwrap().metallic_roughness());
    }

    #[test]
    fn flat_height_gives_the_up_normal_and_slopes_tilt_it() {
        let (n, t) = (Vec3::Z, Vec3::X);
        assert_eq!(tangent_space_normal(Vec3::ZERO, n, t, 1.0), Vec3::Z);
        // Rising toward +T: the normal leans toward −T.
        let m = tangent_space_normal(Vec3::X * 0.5, n, t, 1.0);
        assert!(m.x < 0.0 && m.y.abs() < 1e-6 && (m.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn tangents_follow_u_and_bitangents_up_the_image() {
        // A quad in the xy plane, u along +x, v (down the image) along −y.
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let uv = [
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let t = tangents(&p, &[Vec3::Z; 4], &uv, &tris);
        for t in t {
            assert!(
                (Vec3::new(t[0], t[1], t[2]) - Vec3::X).length() < 1e-5,
                "{t:?}"
            );
            // B = w (N × T) = w·Y: up the image is +y here.
            assert_eq!(t[3], 1.0);
        }
    }
}
