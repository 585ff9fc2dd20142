//! The material maps a bake writes (`--maps`): which ones, MikkTSpace tangents, tangent-space
//! normals from the analytic height gradient, and the encodings (glTF conventions).

pub use sdf_model::tangent::{tangent_space_normal, tangents};

use anyhow::{Result, bail};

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

/// A linear RGB colour as 8-bit sRGB, the way every PNG the bake writes encodes it.
pub fn encode_srgb(c: [f32; 3]) -> [u8; 3] {
    c.map(sdf_core::encode_srgb8)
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
    let h = sdf_core::hash_unit(label as u64, 0x6964);
    let s = sdf_core::hash_unit(label as u64, 0x7361);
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
}
