//! Presets: TOML descriptions of a whole pattern (points, mesh, labels, field, styles), the
//! built-in ones embedded in the binary, `--set key=value` overrides, and building a
//! [`FlatTexture`] from them.
//!
//! `Preset` (here) holds the TOML table and its overrides; `schema` types it (serde),
//! `words` puts serde's messages in the preset's terms, `validate` checks a `PresetSpec`,
//! `build` turns it into a texture, and `builtin` embeds the shipped presets.

mod build;
mod builtin;
mod schema;
mod validate;
mod words;

pub use builtin::BUILTIN;
pub use schema::{
    BandSpec, CircleSpec, FieldSpec, LabelSpec, MaterialBandSpec, MaterialSpec, MeshSpec,
    PointsSpec, PresetSpec, RingSpec, StyleMaterialSpec, StyleSpec,
};
pub use validate::{
    MAX_BAND_DEPTH, MAX_BANDS, MAX_CENTRE, MAX_RING_RADIUS, MAX_SITE_SPACING, MAX_SPACING,
};

use crate::error::{Error, Result};
use crate::flat::FlatTexture;
use sdf_io::{Access, Folder};
use std::path::Path;
use words::{check_finite, user_words};

/// Random streams, one per stage, so changing labels does not move the points.
const STREAM_POINTS: u64 = 0x706f_696e_7473;
const STREAM_LABELS: u64 = 0x6c61_6265_6c73;

/// A preset as a TOML table, before validation; overrides edit the table.
#[derive(Clone, Debug)]
pub struct Preset {
    name: String,
    table: toml::Table,
    /// The preset file's folder: its image maps resolve (and stay) there.
    base: Option<Folder>,
}

/// How long each build stage took, in order.
#[derive(Clone, Debug, Default)]
pub struct Stages(pub Vec<(&'static str, std::time::Duration)>);

/// Options that are not part of a preset.
#[derive(Copy, Clone, Debug, Default)]
pub struct BuildOptions {
    /// Random seed.
    pub seed: u64,
    /// Make the texture tile the unit square.
    pub tileable: bool,
}

impl Preset {
    /// A built-in preset by name.
    pub fn builtin(name: &str) -> Result<Preset> {
        let (_, text) = BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| Error::Preset {
                name: name.into(),
                reason: format!(
                    "no such preset (built-in presets: {})",
                    BUILTIN
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
        Preset::parse(name, text, None)
    }

    /// A built-in preset by name, or else a TOML file at that path, whose image maps must lie
    /// in its folder unless `access` allows any file.
    pub fn load(name_or_path: &str, access: Access) -> Result<Preset> {
        if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
            return Preset::builtin(name_or_path);
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            let bytes = sdf_io::read_file("preset", path, sdf_io::limits::TEXT)?;
            let text = String::from_utf8(bytes).map_err(|_| Error::Preset {
                name: name_or_path.into(),
                reason: "the file is not UTF-8 text".into(),
            })?;
            let name = path
                .file_stem()
                .map_or(name_or_path.to_string(), |s| s.to_string_lossy().into());
            let folder = Folder::of(path, access)?;
            return Preset::parse(&name, &text, Some(folder));
        }
        Preset::builtin(name_or_path)
    }

    /// Parses preset TOML; relative image paths resolve in `base` (without one, from the
    /// working folder).
    pub fn parse(name: &str, text: &str, base: Option<Folder>) -> Result<Preset> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            // toml's own Display puts only "TOML parse error at line N" on its first line.
            let at = e.span().map(|span| {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
                format!("line {line}, column {column}: ")
            });
            Error::Preset {
                name: name.into(),
                reason: format!("{}{}", at.unwrap_or_default(), e.message()),
            }
        })?;
        let preset = Preset {
            name: name.into(),
            table,
            base,
        };
        preset.spec()?;
        Ok(preset)
    }

    /// The preset's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The one-line description.
    pub fn description(&self) -> String {
        self.table
            .get("description")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string()
    }

    /// Overrides one parameter: `key` is a dotted path (`labels.p`, `style.1.fill`), `value` is
    /// TOML (`0.3`, `true`, `"text"`; a bare word is taken as a string). The result is
    /// validated, so unknown keys and bad values are reported here.
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        let err = |reason: String| Error::Preset {
            name: self.name.clone(),
            reason,
        };
        let parsed: toml::Value = match format!("v = {value}").parse::<toml::Table>() {
            Ok(mut t) => t.remove("v").unwrap(),
            Err(_) => toml::Value::String(value.to_string()),
        };
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(err(format!("`{key}` is not a valid key")));
        }
        let mut updated = self.table.clone();
        let mut slot: &mut toml::Value = {
            let first = parts[0];
            if parts.len() == 1 {
                updated.insert(first.to_string(), parsed);
                return self.commit(updated, key);
            }
            updated
                .get_mut(first)
                .ok_or_else(|| err(format!("unknown key `{key}`: no section `{first}`")))?
        };
        for (i, part) in parts[1..].iter().enumerate() {
            let last = i == parts.len() - 2;
            let next = match slot {
                toml::Value::Table(t) => {
                    if last {
                        t.insert(part.to_string(), parsed);
                        return self.commit(updated, key);
                    }
                    t.get_mut(*part)
                }
                toml::Value::Array(a) => {
                    let idx: usize = part
                        .parse()
                        .map_err(|_| err(format!("`{part}` in `{key}` should be an index")))?;
                    let len = a.len();
                    let item = a.get_mut(idx).ok_or_else(|| {
                        err(format!("index {idx} in `{key}` is out of range (0..{len})"))
                    })?;
                    if last {
                        *item = parsed;
                        return self.commit(updated, key);
                    }
                    Some(item)
                }
                _ => None,
            };
            slot = next.ok_or_else(|| err(format!("unknown key `{key}`")))?;
        }
        unreachable!("the loop returns on the last part")
    }

    fn commit(&mut self, table: toml::Table, key: &str) -> Result<()> {
        let candidate = Preset {
            name: self.name.clone(),
            table,
            base: self.base.clone(),
        };
        candidate.spec().map_err(|e| match e {
            Error::Preset { name, reason } => Error::Preset {
                name,
                reason: format!("after `--set {key}`: {reason}"),
            },
            other => other,
        })?;
        *self = candidate;
        Ok(())
    }

    /// The preset as TOML text, with every override applied: `Preset::parse` of it gives
    /// the same preset back.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.table).expect("a TOML table always serialises")
    }

    /// The folder relative image paths are resolved in.
    pub fn base(&self) -> Option<&Folder> {
        self.base.as_ref()
    }

    /// The validated, typed preset.
    pub fn spec(&self) -> Result<PresetSpec> {
        let table = toml::Value::Table(self.table.clone());
        check_finite(&table, "")?;
        let spec: PresetSpec = table
            .try_into()
            .map_err(|e: toml::de::Error| Error::Preset {
                name: self.name.clone(),
                reason: user_words(e.message()),
            })?;
        if spec.style.is_empty() {
            return Err(Error::Preset {
                name: self.name.clone(),
                reason: "at least one [[style]] is needed".into(),
            });
        }
        spec.validate()?;
        Ok(spec)
    }

    /// Builds the flat texture this preset describes.
    pub fn build_flat(&self, options: &BuildOptions) -> Result<FlatTexture> {
        let spec = self.spec()?;
        let wrap = |e: Error| match e {
            Error::InvalidParameter { name, reason } => Error::Preset {
                name: self.name.clone(),
                reason: format!("parameter `{name}`: {reason}"),
            },
            other => other,
        };
        spec.build_flat(self.base.as_ref(), options).map_err(wrap)
    }

    /// As [`Preset::build_flat`], recording stage timings.
    pub fn build_flat_timed(
        &self,
        options: &BuildOptions,
        stages: &mut Stages,
    ) -> Result<FlatTexture> {
        self.spec()?
            .build_flat_timed(self.base.as_ref(), options, stages)
    }
}
