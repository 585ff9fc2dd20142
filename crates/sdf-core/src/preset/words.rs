//! Checks and messages that speak the preset's language: non-finite numbers by their
//! `--set` key, and serde's errors without Rust type names.

use super::schema::{
    BandSpec, CircleSpec, FieldSpec, LabelSpec, MaterialBandSpec, MaterialSpec, MeshSpec,
    PointsSpec, RingSpec, StyleMaterialSpec, StyleSpec,
};
use crate::error::{Error, Result};
use crate::field::Trim;
use crate::maps::MapSpec;
use serde::de::{self, DeserializeOwned, Deserializer, Visitor};
use strum::VariantNames;

/// Every float in the preset must be finite, as f32 too (`1e39` is infinite there): NaN and
/// infinities pass serde and then hang the build or blacken the image. One walk over the
/// table catches them all, named by their `--set` key path (`style.1.bands.0.at`).
pub(super) fn check_finite(value: &toml::Value, path: &str) -> Result<()> {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match value {
        toml::Value::Float(f) if !f.is_finite() => Err(Error::param(
            path,
            format!("must be a finite number, not {f}"),
        )),
        toml::Value::Float(f) if !(*f as f32).is_finite() => Err(Error::param(
            path,
            format!("{f} is too large (at most {:e})", f32::MAX),
        )),
        toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| check_finite(v, &join(k))),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| check_finite(v, &join(&i.to_string()))),
        _ => Ok(()),
    }
}

/// Serde's messages in the preset's words: its types' Rust names mean nothing to a user.
/// The kinds and keys they list come from the types themselves.
pub(super) fn user_words(message: &str) -> String {
    let kinds = |what: &str, names: &[&str]| {
        format!(
            "{what} must be a table with a `kind` ({})",
            names.join(", ")
        )
    };
    let table =
        |what: &str, fields: &[&str]| format!("{what} must be a table ({})", fields.join(", "));
    let trims: Vec<String> = Trim::VARIANTS.iter().map(|t| format!("\"{t}\"")).collect();
    let (last_trim, trims) = trims.split_last().expect("Trim has variants");
    let kinds: &[(&str, String)] = &[
        (
            "internally tagged enum PointsSpec",
            kinds("points", PointsSpec::VARIANTS),
        ),
        (
            "internally tagged enum MeshSpec",
            kinds("mesh", MeshSpec::VARIANTS),
        ),
        (
            "internally tagged enum LabelSpec",
            kinds("labels", LabelSpec::VARIANTS),
        ),
        (
            "internally tagged enum MapSpec",
            kinds("a map", MapSpec::VARIANTS),
        ),
        (
            "struct RingSpec",
            table("points.rings", fields::<RingSpec>()),
        ),
        (
            "struct CircleSpec",
            table("labels.mask", fields::<CircleSpec>()),
        ),
        ("struct FieldSpec", table("field", fields::<FieldSpec>())),
        (
            "struct StyleSpec",
            table("each style", fields::<StyleSpec>()),
        ),
        (
            "struct StyleMaterialSpec",
            table("a style's material", fields::<StyleMaterialSpec>()),
        ),
        (
            "struct MaterialBandSpec",
            table("each material band", fields::<MaterialBandSpec>()),
        ),
        (
            "struct MaterialSpec",
            table("material", fields::<MaterialSpec>()),
        ),
        ("struct BandSpec", table("each band", fields::<BandSpec>())),
        ("struct PresetSpec", "the preset must be a table".into()),
        (
            "enum Trim",
            format!("field.trim must be {} or {last_trim}", trims.join(", ")),
        ),
    ];
    const TYPES: &[(&str, &str)] = &[
        (
            "expected u32",
            "expected a whole number from 0 to 4294967295",
        ),
        ("expected f32", "expected a number"),
    ];
    // "invalid type: integer `3`, expected internally tagged enum PointsSpec" becomes
    // "points must be a table with a `kind` (…), not integer `3`".
    if let Some((got, expected)) = message
        .strip_prefix("invalid type: ")
        .and_then(|m| m.split_once(", expected "))
        && let Some((_, words)) = kinds.iter().find(|(rust, _)| expected.trim() == *rust)
    {
        return format!("{words}, not {got}");
    }
    let mut out = message.to_string();
    for (rust, words) in kinds
        .iter()
        .map(|(r, w)| (*r, w.as_str()))
        .chain(TYPES.iter().copied())
    {
        out = out.replace(rust, words);
    }
    out
}

/// The keys of struct `T` as its serde derive names them (renames applied): `T` is asked to
/// deserialize itself from a deserializer that only notes the fields it is offered.
fn fields<T: DeserializeOwned>() -> &'static [&'static str] {
    struct Probe<'a>(&'a mut &'static [&'static str]);
    impl<'de> Deserializer<'de> for Probe<'_> {
        type Error = serde::de::value::Error;
        fn deserialize_any<V: Visitor<'de>>(
            self,
            _: V,
        ) -> std::result::Result<V::Value, Self::Error> {
            Err(de::Error::custom("only structs are probed"))
        }
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> std::result::Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(de::Error::custom("probed"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
            identifier ignored_any
        }
    }
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(Probe(&mut fields));
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The derived lists read as the hand-written ones did (tests and users match on them).
    #[test]
    fn derived_lists_keep_their_wording() {
        let cases = [
            (
                "internally tagged enum PointsSpec",
                "points must be a table with a `kind` (poisson, uniform, grid, sine-rows)",
            ),
            (
                "internally tagged enum MeshSpec",
                "mesh must be a table with a `kind` (delaunay, voronoi-cells)",
            ),
            (
                "internally tagged enum LabelSpec",
                "labels must be a table with a `kind` (random, spots, stripes, clusters, \
                 branching, voronoi, unique, bands, rows, image, image-probability, cells)",
            ),
            (
                "internally tagged enum MapSpec",
                "a map must be a table with a `kind` (constant, gradient, radial, noise, maze, \
                 image)",
            ),
            (
                "struct RingSpec",
                "points.rings must be a table (centre, radius, count)",
            ),
            (
                "struct CircleSpec",
                "labels.mask must be a table (centre, radius)",
            ),
            (
                "struct FieldSpec",
                "field must be a table (m, trim, window, blend, offset)",
            ),
            (
                "struct StyleSpec",
                "each style must be a table (fill, variation, offset, bands, material)",
            ),
            (
                "struct StyleMaterialSpec",
                "a style's material must be a table (height, roughness, metallic, \
                 roughness-variation, bands)",
            ),
            (
                "struct MaterialBandSpec",
                "each material band must be a table (at, soft, height, roughness, metallic)",
            ),
            (
                "struct MaterialSpec",
                "material must be a table (depth, blend)",
            ),
            (
                "struct BandSpec",
                "each band must be a table (at, colour, soft)",
            ),
            ("enum Trim", "field.trim must be \"smooth\" or \"thesis\""),
        ];
        for (rust, words) in cases {
            assert_eq!(
                user_words(&format!("invalid type: integer `3`, expected {rust}")),
                format!("{words}, not integer `3`")
            );
        }
    }

    /// Every listed kind is one serde accepts.
    #[test]
    fn listed_kinds_parse() {
        for kind in PointsSpec::VARIANTS {
            let e = toml::from_str::<PointsSpec>(&format!("kind = \"{kind}\""));
            assert!(
                e.as_ref()
                    .map_or_else(|e| !e.message().contains("unknown variant"), |_| true),
                "{kind}: {e:?}"
            );
        }
        for kind in LabelSpec::VARIANTS {
            let e = toml::from_str::<LabelSpec>(&format!("kind = \"{kind}\""));
            assert!(
                e.as_ref()
                    .map_or_else(|e| !e.message().contains("unknown variant"), |_| true),
                "{kind}: {e:?}"
            );
        }
        for kind in MeshSpec::VARIANTS {
            assert!(
                toml::from_str::<MeshSpec>(&format!("kind = \"{kind}\"")).is_ok(),
                "{kind}"
            );
        }
        for kind in MapSpec::VARIANTS {
            let e = toml::from_str::<MapSpec>(&format!("kind = \"{kind}\""));
            assert!(
                e.as_ref()
                    .map_or_else(|e| !e.message().contains("unknown variant"), |_| true),
                "{kind}: {e:?}"
            );
        }
        for trim in Trim::VARIANTS {
            assert!(
                toml::from_str::<FieldSpec>(&format!("trim = \"{trim}\"")).is_ok(),
                "{trim}"
            );
        }
    }
}
