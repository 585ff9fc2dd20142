//! Presets: TOML descriptions of a whole pattern (points, mesh, labels, field, styles), the
//! built-in ones embedded in the binary, `--set key=value` overrides, and building a
//! [`FlatTexture`] from them.

use crate::cells::voronoi_cells;
use crate::error::{Error, Result, finite, in_range};
use crate::field::{FieldParams, Trim};
use crate::flat::FlatTexture;
use crate::geom::Position;
use crate::label::{self, LabelGraph};
use crate::maps::{MapSpec, ScalarMap};
use crate::material::{MapParams, Material, MaterialBand};
use crate::mesh::{FaceLocator, Mesh, delaunay};
use crate::points::{self, Domain, PointSet};
use crate::region::Labels;
use crate::style::{Band, Style, parse_hex_colour};
use crate::texture::{Texture, TextureParams};
use glam::Vec2;
use rand::SeedableRng;
use sdf_io::{Access, Folder};
use serde::Deserialize;
use std::path::Path;

/// The presets compiled into the crate, as `(name, TOML text)`.
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "random-binary",
        include_str!("../presets/random-binary.toml"),
    ),
    ("blend-radius", include_str!("../presets/blend-radius.toml")),
    ("offset-grow", include_str!("../presets/offset-grow.toml")),
    ("spots", include_str!("../presets/spots.toml")),
    ("stripes", include_str!("../presets/stripes.toml")),
    ("branching", include_str!("../presets/branching.toml")),
    ("clusters", include_str!("../presets/clusters.toml")),
    (
        "uniform-points",
        include_str!("../presets/uniform-points.toml"),
    ),
    (
        "density-spots",
        include_str!("../presets/density-spots.toml"),
    ),
    (
        "outlined-spots",
        include_str!("../presets/outlined-spots.toml"),
    ),
    (
        "rounded-spots",
        include_str!("../presets/rounded-spots.toml"),
    ),
    (
        "smooth-stripes",
        include_str!("../presets/smooth-stripes.toml"),
    ),
    ("giraffe", include_str!("../presets/giraffe.toml")),
    (
        "smooth-voronoi",
        include_str!("../presets/smooth-voronoi.toml"),
    ),
    ("maze", include_str!("../presets/maze.toml")),
    ("grayscale", include_str!("../presets/grayscale.toml")),
    (
        "cluster-size-map",
        include_str!("../presets/cluster-size-map.toml"),
    ),
    (
        "ring-boundary",
        include_str!("../presets/ring-boundary.toml"),
    ),
    ("leopard", include_str!("../presets/leopard.toml")),
    ("cheetah", include_str!("../presets/cheetah.toml")),
    ("zebra", include_str!("../presets/zebra.toml")),
    ("holstein", include_str!("../presets/holstein.toml")),
    ("spotted-frog", include_str!("../presets/spotted-frog.toml")),
    (
        "poison-dart-frog",
        include_str!("../presets/poison-dart-frog.toml"),
    ),
    ("pufferfish", include_str!("../presets/pufferfish.toml")),
    (
        "clown-triggerfish",
        include_str!("../presets/clown-triggerfish.toml"),
    ),
    ("angelfish", include_str!("../presets/angelfish.toml")),
    (
        "tortoise-shell",
        include_str!("../presets/tortoise-shell.toml"),
    ),
    ("coral-maze", include_str!("../presets/coral-maze.toml")),
    (
        "dragonfly-wing",
        include_str!("../presets/dragonfly-wing.toml"),
    ),
];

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

/// Every float in the preset must be finite, as f32 too (`1e39` is infinite there): NaN and
/// infinities pass serde and then hang the build or blacken the image. One walk over the
/// table catches them all, named by their `--set` key path (`style.1.bands.0.at`).
fn check_finite(value: &toml::Value, path: &str) -> Result<()> {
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
fn user_words(message: &str) -> String {
    const KINDS: &[(&str, &str)] = &[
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
            "a style's material must be a table (height, roughness, metallic, roughness-variation, bands)",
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
        ("struct PresetSpec", "the preset must be a table"),
        ("enum Trim", "field.trim must be \"smooth\" or \"thesis\""),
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
        && let Some((_, words)) = KINDS.iter().find(|(rust, _)| expected.trim() == *rust)
    {
        return format!("{words}, not {got}");
    }
    let mut out = message.to_string();
    for (rust, words) in KINDS.iter().chain(TYPES) {
        out = out.replace(rust, words);
    }
    out
}

/// Largest point spacing, sine-row column width, row height and row step, in units of the
/// unit square: a Poisson set this sparse has about 0.7 / 0.5² ≈ 3 points there, and sparser
/// ones leave too few to triangulate (and, past √2, sized the sampler's search grid from
/// spacing / cell and asked for terabytes).
pub const MAX_SPACING: f32 = 0.5;

/// Largest Voronoi site spacing: one site already claims the whole texture.
pub const MAX_SITE_SPACING: f32 = 1.0;

/// Largest ring radius: a ring this wide lies far outside the texture (at most 2 units
/// across) wherever it is centred near it, and the ring points grow with the radius.
pub const MAX_RING_RADIUS: f32 = 10.0;

/// Largest coordinate of a ring or mask centre and sine-row
/// amplitude: far beyond the texture, while sums of squares stay well inside f32.
pub const MAX_CENTRE: f32 = 1000.0;

/// Most bands per unit of length (`|direction| / width`): far narrower than any point
/// spacing, and it keeps band numbers within a label's range.
pub const MAX_BANDS: f32 = 1.0e6;

/// The error for a spacing-like `key` of `value` above `max`; `what` are the things it spaces.
fn too_sparse(key: &str, value: f32, max: f32, what: &str) -> Error {
    Error::param(
        key,
        format!("{value} leaves fewer than {what} in the unit square; use at most {max}"),
    )
}

/// `v` must be finite and in `(0, max]`; `what`: what a larger one leaves too few of.
fn spacing_in_range(key: &str, v: f32, max: f32, what: &str) -> Result<()> {
    if finite(key, v)? <= 0.0 {
        return Err(Error::param(key, format!("{v} must be > 0")));
    }
    if v > max {
        return Err(too_sparse(key, v, max, what));
    }
    Ok(())
}

/// How deep inside a region (in point spacings) a band may reach without creasing: deeper,
/// `dN` stops being a distance (the far contour's segment windows fade and `dN` runs off
/// toward −∞ within a fraction of a spacing), so a band still changing there is squeezed into
/// that sliver and creases the relief and the colour (docs/smoothness.md). Every built-in
/// preset keeps within it ([`PresetSpec::deep_bands`]); a finer `points.spacing` brings the
/// limit closer, so it is reported rather than refused.
pub const MAX_BAND_DEPTH: f32 = 1.5;

fn not_a_colour(c: &str) -> String {
    format!("`{c}` is not a #rrggbb colour")
}

/// Renames a point generator's error (they name their own argument) to the preset key.
fn rekey(key: &str, value: f32) -> impl Fn(Error) -> Error + '_ {
    move |e| match e {
        Error::InvalidParameter { reason, .. } => Error::param(key, format!("{value} {reason}")),
        other => other,
    }
}

/// A whole preset, typed.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct PresetSpec {
    /// One line saying what the preset shows.
    #[serde(default)]
    pub description: String,
    /// Colour of points no region claims (default: the first style's fill).
    pub background: Option<String>,
    /// Point distribution.
    pub points: PointsSpec,
    /// Mesh construction.
    #[serde(default)]
    pub mesh: MeshSpec,
    /// Labelling.
    pub labels: LabelSpec,
    /// Field and blending.
    #[serde(default)]
    pub field: FieldSpec,
    /// One style per style index.
    #[serde(default)]
    pub style: Vec<StyleSpec>,
    /// Texture-wide settings of the material maps.
    #[serde(default)]
    pub material: MaterialSpec,
}

/// `[material]`: texture-wide settings of the material maps (each style's own values are in
/// `[style.material]`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct MaterialSpec {
    /// Relief of a height of 1, in texture lengths (default 0.002).
    pub depth: f32,
    /// Blend radius of the maps; they blend over `max(field.blend, blend)` (default 0).
    pub blend: f32,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        let m = MapParams::default();
        MaterialSpec {
            depth: m.depth,
            blend: m.blend,
        }
    }
}

/// `[style.material]`: one style's height, roughness and metallic, deep inside its regions
/// and in bands toward the edge. Every value is in `[0, 1]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct StyleMaterialSpec {
    /// Height deep inside (default 0).
    pub height: f32,
    /// Roughness deep inside (default 0.8).
    pub roughness: f32,
    /// Metallic deep inside (default 0).
    pub metallic: f32,
    /// Random roughness change per label, ± this (default 0).
    pub roughness_variation: f32,
    /// Changes toward the edge.
    pub bands: Vec<MaterialBandSpec>,
}

impl Default for StyleMaterialSpec {
    fn default() -> Self {
        let m = Material::default();
        StyleMaterialSpec {
            height: m.height,
            roughness: m.roughness,
            metallic: m.metallic,
            roughness_variation: m.roughness_variation,
            bands: Vec::new(),
        }
    }
}

/// A material band: from `at` outward the given values are approached over width `soft`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialBandSpec {
    /// Where along `dN` the change is centred.
    pub at: f32,
    /// Transition width (> 0).
    pub soft: f32,
    /// Height beyond `at`.
    pub height: Option<f32>,
    /// Roughness beyond `at`.
    pub roughness: Option<f32>,
    /// Metallic beyond `at`.
    pub metallic: Option<f32>,
}

/// Point distributions.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PointsSpec {
    /// Poisson disk with minimum spacing, optionally variable density.
    Poisson {
        spacing: f32,
        density: Option<MapSpec>,
        /// Spacing multiplier where the density map is 0.
        #[serde(default = "default_sparse")]
        sparse: f32,
        rings: Option<RingSpec>,
    },
    /// Independent uniform points, as many as a Poisson set of this spacing would have.
    Uniform { spacing: f32 },
    /// Jittered regular grid.
    Grid {
        spacing: f32,
        #[serde(default)]
        jitter: f32,
    },
    /// Wavy rows (smooth stripes).
    SineRows {
        width: f32,
        height: f32,
        #[serde(default)]
        step: f32,
        #[serde(default)]
        frequency: f32,
        #[serde(default)]
        amplitude: f32,
    },
}

fn default_sparse() -> f32 {
    3.0
}

/// Boundary rings on a circle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RingSpec {
    /// Circle centre.
    pub centre: [f32; 2],
    /// Circle radius.
    pub radius: f32,
    /// 1 or 2 rings.
    #[serde(default = "one")]
    pub count: u32,
}

fn one() -> u32 {
    1
}

/// How the mesh is built from the points.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MeshSpec {
    /// Delaunay triangulation of the points.
    #[default]
    Delaunay,
    /// Smooth Voronoi cells around the points (labels come with the mesh).
    VoronoiCells {
        #[serde(default)]
        shrink: f32,
    },
}

/// Labellings.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LabelSpec {
    /// Random binary with foreground probability `p`.
    Random { p: f32, mask: Option<CircleSpec> },
    /// BFS clusters of `size` points, or sizes from a map between `size-min` and `size`.
    Spots {
        size: u32,
        #[serde(rename = "size-map")]
        size_map: Option<MapSpec>,
        #[serde(default, rename = "size-min")]
        size_min: u32,
    },
    /// DFS clusters of at most `length` points.
    Stripes { length: u32 },
    /// Round-robin clusters from `centres` seeds (more centres than points: one per point).
    Clusters { centres: u32 },
    /// Approximate Steiner tree through `terminals` random points (more than there are
    /// points: every point), grown by `thickness` rings (thicker than the graph: everything).
    Branching {
        terminals: u32,
        #[serde(default)]
        thickness: u32,
    },
    /// Irregular Voronoi cells, sites `site-spacing` apart (at most [`MAX_SITE_SPACING`]),
    /// with outlines `width` rings wide (wider than the cells: as wide as they allow).
    Voronoi {
        #[serde(rename = "site-spacing")]
        site_spacing: f32,
        #[serde(default = "one")]
        width: u32,
    },
    /// Every point its own label.
    Unique,
    /// Parallel bands across `direction` (x, y, z; z ignored on flat textures), `width` wide:
    /// stripes from a function of position.
    Bands { direction: [f32; 3], width: f32 },
    /// One label per point row (for sine-rows points).
    Rows,
    /// Foreground where a map exceeds `threshold`.
    Image {
        map: MapSpec,
        #[serde(default = "half")]
        threshold: f32,
    },
    /// Foreground with probability given by a map.
    ImageProbability { map: MapSpec },
    /// Labels come with the mesh (Voronoi cells).
    Cells,
}

fn half() -> f32 {
    0.5
}

/// A circle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleSpec {
    /// Centre.
    pub centre: [f32; 2],
    /// Radius.
    pub radius: f32,
}

/// Field and blending parameters.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct FieldSpec {
    /// R-equivalence order.
    pub m: f32,
    /// Trimming variant.
    pub trim: Trim,
    /// Window radius factor.
    pub window: f32,
    /// Blend radius `r`.
    pub blend: f32,
    /// Offset `K`.
    pub offset: f32,
}

impl Default for FieldSpec {
    fn default() -> Self {
        let f = FieldParams::default();
        FieldSpec {
            m: f.m,
            trim: f.trim,
            window: f.window,
            blend: 0.0,
            offset: 0.0,
        }
    }
}

/// A style: fill, per-label variation, extra offset and colour bands.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct StyleSpec {
    /// Fill colour, `#rrggbb`.
    pub fill: String,
    /// Brightness variation per label.
    #[serde(default)]
    pub variation: f32,
    /// Extra offset for this style.
    #[serde(default)]
    pub offset: f32,
    /// Colour bands along the field.
    #[serde(default)]
    pub bands: Vec<BandSpec>,
    /// Height, roughness and metallic (default: flat, roughness 0.8, not metallic).
    #[serde(default)]
    pub material: StyleMaterialSpec,
}

/// A colour band.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandSpec {
    /// Where along `dN` the band starts.
    pub at: f32,
    /// Its colour.
    pub colour: String,
    /// Transition width.
    #[serde(default)]
    pub soft: f32,
}

impl PresetSpec {
    /// Checks every parameter that does not depend on the build (the point-count limit
    /// does, on the domain: [`PresetSpec::build_flat`] checks it), naming each by its
    /// `--set` key. [`Preset::spec`] calls this; specs built by hand should too.
    pub fn validate(&self) -> Result<()> {
        let pair = |key: &str, p: &[f32; 2]| -> Result<()> {
            for (i, &c) in p.iter().enumerate() {
                in_range(&format!("{key}.{i}"), c, -MAX_CENTRE, MAX_CENTRE)?;
            }
            Ok(())
        };
        let points = "about 3 points";
        match &self.points {
            PointsSpec::Poisson {
                spacing,
                density,
                sparse,
                rings,
            } => {
                spacing_in_range("points.spacing", *spacing, MAX_SPACING, points)?;
                finite("points.sparse", *sparse)?;
                if let Some(d) = density {
                    in_range("points.sparse", *sparse, 1.0, 20.0)?;
                    d.validate("points.density")?;
                }
                if let Some(r) = rings {
                    pair("points.rings.centre", &r.centre)?;
                    let radius = finite("points.rings.radius", r.radius)?;
                    if !(radius > 0.0 && radius <= MAX_RING_RADIUS) {
                        return Err(Error::param(
                            "points.rings.radius",
                            format!(
                                "{radius} is out of range: must be > 0 and at most \
                                 {MAX_RING_RADIUS} (a wider ring lies far outside the texture)"
                            ),
                        ));
                    }
                    if !(1..=2).contains(&r.count) {
                        return Err(Error::param("points.rings.count", "must be 1 or 2"));
                    }
                }
            }
            PointsSpec::Uniform { spacing } => {
                spacing_in_range("points.spacing", *spacing, MAX_SPACING, points)?;
            }
            PointsSpec::Grid { spacing, jitter } => {
                spacing_in_range("points.spacing", *spacing, MAX_SPACING, "4 points")?;
                finite("points.jitter", *jitter)?;
            }
            PointsSpec::SineRows {
                width,
                height,
                step,
                frequency,
                amplitude,
            } => {
                spacing_in_range("points.width", *width, MAX_SPACING, "2 columns")?;
                spacing_in_range("points.height", *height, MAX_SPACING, "2 rows")?;
                finite("points.step", *step)?;
                if *step > MAX_SPACING {
                    return Err(too_sparse("points.step", *step, MAX_SPACING, "3 rows"));
                }
                if height + step * 10.0 <= 0.0 {
                    return Err(Error::param(
                        "points.step",
                        format!(
                            "{step} shrinks the rows to nothing: points.height + 10 · \
                             points.step must be > 0"
                        ),
                    ));
                }
                finite("points.frequency", *frequency)?;
                // Far beyond the texture, the rows' points lose the precision to stay apart.
                in_range("points.amplitude", *amplitude, -MAX_CENTRE, MAX_CENTRE)?;
            }
        }
        if let MeshSpec::VoronoiCells { shrink } = self.mesh
            && !(0.0..0.95).contains(&finite("mesh.shrink", shrink)?)
        {
            return Err(Error::param("mesh.shrink", "must be in [0, 0.95)"));
        }
        match &self.labels {
            LabelSpec::Random { p, mask } => {
                in_range("labels.p", *p, 0.0, 1.0)?;
                if let Some(m) = mask {
                    pair("labels.mask.centre", &m.centre)?;
                    finite("labels.mask.radius", m.radius)?;
                }
            }
            LabelSpec::Spots {
                size,
                size_map,
                size_min,
            } => {
                // The work does not grow with the size (each point joins one cluster), but
                // a spot of more than 100000 points is a mistake.
                for (key, v) in [("labels.size", *size), ("labels.size-min", *size_min)] {
                    if v > 100_000 || (key == "labels.size" && v == 0) {
                        return Err(Error::param(
                            key,
                            format!("{v} is out of range: must be between 1 and 100000"),
                        ));
                    }
                }
                if let Some(m) = size_map {
                    m.validate("labels.size-map")?;
                }
            }
            LabelSpec::Stripes { length } => {
                if *length == 0 || *length > 100_000 {
                    return Err(Error::param(
                        "labels.length",
                        format!("{length} is out of range: must be between 1 and 100000"),
                    ));
                }
            }
            // More centres than points means one cluster per point.
            LabelSpec::Clusters { centres } => {
                if *centres == 0 {
                    return Err(Error::param("labels.centres", "must be at least 1"));
                }
            }
            // More terminals than points means every point; any thickness costs one pass.
            LabelSpec::Branching { .. } => {}
            // Any width costs at most what fills the cells.
            LabelSpec::Voronoi { site_spacing, .. } => {
                spacing_in_range(
                    "labels.site-spacing",
                    *site_spacing,
                    MAX_SITE_SPACING,
                    "2 cells",
                )?;
            }
            LabelSpec::Bands { direction, width } => {
                for (i, &d) in direction.iter().enumerate() {
                    in_range(&format!("labels.direction.{i}"), d, -MAX_BANDS, MAX_BANDS)?;
                }
                // A width wider than the texture is one band.
                if finite("labels.width", *width)? <= 0.0 {
                    return Err(Error::param("labels.width", format!("{width} must be > 0")));
                }
                let length = Vec2::new(direction[0], direction[1]).length() + direction[2].abs();
                if length > MAX_BANDS * width {
                    return Err(Error::param(
                        "labels.width",
                        format!(
                            "{width} makes more than {MAX_BANDS} bands per unit (along \
                             labels.direction); use at least {}",
                            length / MAX_BANDS
                        ),
                    ));
                }
            }
            LabelSpec::Image { map, threshold } => {
                map.validate("labels.map")?;
                finite("labels.threshold", *threshold)?;
            }
            LabelSpec::ImageProbability { map } => map.validate("labels.map")?,
            LabelSpec::Unique | LabelSpec::Rows | LabelSpec::Cells => {}
        }
        // The texture checks these too, but by their bare names.
        let f = &self.field;
        in_range("field.m", f.m, 1.0, 32.0)?;
        in_range("field.window", f.window, 1.0, 16.0)?;
        if finite("field.blend", f.blend)? < 0.0 {
            return Err(Error::param("field.blend", "must be >= 0"));
        }
        finite("field.offset", f.offset)?;
        if let Some(c) = &self.background {
            parse_hex_colour(c).map_err(|_| Error::param("background", not_a_colour(c)))?;
        }
        for (i, st) in self.style.iter().enumerate() {
            let key = format!("style.{i}");
            parse_hex_colour(&st.fill)
                .map_err(|_| Error::param(&format!("{key}.fill"), not_a_colour(&st.fill)))?;
            finite(&format!("{key}.variation"), st.variation)?;
            finite(&format!("{key}.offset"), st.offset)?;
            for (j, b) in st.bands.iter().enumerate() {
                let key = format!("{key}.bands.{j}");
                parse_hex_colour(&b.colour)
                    .map_err(|_| Error::param(&format!("{key}.colour"), not_a_colour(&b.colour)))?;
                finite(&format!("{key}.at"), b.at)?;
                finite(&format!("{key}.soft"), b.soft)?;
            }
            let m = &st.material;
            let key = format!("{key}.material");
            for (name, v) in [
                ("height", m.height),
                ("roughness", m.roughness),
                ("metallic", m.metallic),
            ] {
                in_range(&format!("{key}.{name}"), v, 0.0, 1.0)?;
            }
            in_range(
                &format!("{key}.roughness-variation"),
                m.roughness_variation,
                0.0,
                1.0,
            )?;
            for (j, b) in m.bands.iter().enumerate() {
                let key = format!("{key}.bands.{j}");
                finite(&format!("{key}.at"), b.at)?;
                if finite(&format!("{key}.soft"), b.soft)? <= 0.0 {
                    return Err(Error::param(
                        &format!("{key}.soft"),
                        "must be > 0 (a hard step would crease the relief)",
                    ));
                }
                for (name, v) in [
                    ("height", b.height),
                    ("roughness", b.roughness),
                    ("metallic", b.metallic),
                ] {
                    if let Some(v) = v {
                        in_range(&format!("{key}.{name}"), v, 0.0, 1.0)?;
                    }
                }
            }
        }
        let mat = &self.material;
        if finite("material.depth", mat.depth)? < 0.0 {
            return Err(Error::param("material.depth", "must be >= 0"));
        }
        if finite("material.blend", mat.blend)? < 0.0 {
            return Err(Error::param("material.blend", "must be >= 0"));
        }
        Ok(())
    }

    /// The bands (colour and material, by `--set` key) that reach deeper inside their region
    /// than [`MAX_BAND_DEPTH`] spacings, with how deep, in spacings: they crease there.
    pub fn deep_bands(&self) -> Vec<(String, f32)> {
        let spacing = self.spacing();
        let mut deep = Vec::new();
        for (i, st) in self.style.iter().enumerate() {
            let offset = self.field.offset + st.offset;
            let colour = st.bands.iter().map(|b| (b.at, b.soft.max(0.0)));
            let material = st.material.bands.iter().map(|b| (b.at, b.soft));
            let keys = (0..st.bands.len())
                .map(|j| format!("style.{i}.bands.{j}"))
                .chain(
                    (0..st.material.bands.len()).map(|j| format!("style.{i}.material.bands.{j}")),
                );
            for (key, (at, soft)) in keys.zip(colour.chain(material)) {
                let depth = -(at - soft / 2.0 + offset) / spacing;
                if depth > MAX_BAND_DEPTH {
                    deep.push((key, depth));
                }
            }
        }
        deep
    }

    /// Typical point spacing, in units of the texture width (flat) or of the square root of
    /// the surface area (surfaces).
    pub fn spacing(&self) -> f32 {
        match &self.points {
            PointsSpec::Poisson {
                spacing,
                density,
                sparse,
                ..
            } => spacing * if density.is_some() { *sparse } else { 1.0 },
            PointsSpec::Uniform { spacing } | PointsSpec::Grid { spacing, .. } => *spacing,
            PointsSpec::SineRows {
                width,
                height,
                step,
                ..
            } => width.max(*height + step.max(0.0) * 10.0),
        }
    }

    /// The random stream labelling draws from for `seed`.
    pub fn label_rng(seed: u64) -> rand_pcg::Pcg64Mcg {
        rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ STREAM_LABELS)
    }

    /// Whether the preset builds its own mesh (smooth Voronoi cells), which only exists flat.
    pub fn is_flat_only(&self) -> bool {
        matches!(self.mesh, MeshSpec::VoronoiCells { .. }) || matches!(self.labels, LabelSpec::Rows)
    }

    /// What of this preset a surface does not use, one phrase each: a surface spreads its
    /// points evenly by relaxation at the preset's spacing, so density maps, boundary rings
    /// and other point layouts of the flat square have no effect there.
    pub fn surface_ignores(&self) -> Vec<&'static str> {
        let mut ignored = Vec::new();
        match &self.points {
            PointsSpec::Poisson { density, rings, .. } => {
                if density.is_some() {
                    ignored.push("points.density (a map of the flat square)");
                }
                if rings.is_some() {
                    ignored.push("points.rings (circles in the flat square)");
                }
            }
            PointsSpec::Uniform { .. } => ignored.push("points.kind = \"uniform\""),
            PointsSpec::Grid { .. } => ignored.push("points.kind = \"grid\""),
            PointsSpec::SineRows { .. } => ignored.push("points.kind = \"sine-rows\""),
        }
        ignored
    }

    /// The texture parameters.
    pub fn texture_params(&self) -> TextureParams {
        TextureParams {
            field: FieldParams {
                m: self.field.m,
                trim: self.field.trim,
                window: self.field.window,
            },
            blend: self.field.blend,
            offset: self.field.offset,
            maps: MapParams {
                depth: self.material.depth,
                blend: self.material.blend,
            },
        }
    }

    /// The styles and background colour.
    pub fn styles(&self) -> Result<(Vec<Style>, [f32; 3])> {
        let styles = self
            .style
            .iter()
            .map(|s| {
                Ok(Style {
                    fill: parse_hex_colour(&s.fill)?,
                    variation: s.variation,
                    offset: s.offset,
                    bands: s
                        .bands
                        .iter()
                        .map(|b| {
                            Ok(Band {
                                at: b.at,
                                colour: parse_hex_colour(&b.colour)?,
                                soft: b.soft.max(0.0),
                            })
                        })
                        .collect::<Result<_>>()?,
                    material: Material {
                        height: s.material.height,
                        roughness: s.material.roughness,
                        metallic: s.material.metallic,
                        roughness_variation: s.material.roughness_variation,
                        bands: s
                            .material
                            .bands
                            .iter()
                            .map(|b| MaterialBand {
                                at: b.at,
                                soft: b.soft,
                                height: b.height,
                                roughness: b.roughness,
                                metallic: b.metallic,
                            })
                            .collect(),
                    },
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let background = match &self.background {
            Some(c) => parse_hex_colour(c)?,
            None => styles.first().map_or([0.0; 3], |s| s.fill),
        };
        Ok((styles, background))
    }

    /// Builds the flat texture.
    pub fn build_flat(&self, base: Option<&Folder>, options: &BuildOptions) -> Result<FlatTexture> {
        self.build_flat_timed(base, options, &mut Stages::default())
    }

    /// Builds the flat texture, recording how long each stage took.
    pub fn build_flat_timed(
        &self,
        base: Option<&Folder>,
        options: &BuildOptions,
        stages: &mut Stages,
    ) -> Result<FlatTexture> {
        self.validate()?;
        let spacing = self.spacing();
        let site_spacing = match &self.labels {
            LabelSpec::Voronoi { site_spacing, .. } => *site_spacing,
            _ => 0.0,
        };
        // Ghosts and margins reach past every window and support ring near the square.
        let margin = if options.tileable {
            8.0 * spacing
        } else {
            4.0 * spacing
        }
        .max(0.5 * site_spacing)
        .clamp(0.03, 0.5);
        let domain = Domain {
            periodic: options.tileable,
            margin,
        };
        let mut clock = std::time::Instant::now();
        let mut lap = |name: &'static str, stages: &mut Stages| {
            stages.0.push((name, clock.elapsed()));
            clock = std::time::Instant::now();
        };
        let set = self.points(domain, base, options.seed)?;
        lap("points", stages);
        let (mesh, labels) = self.mesh_and_labels(&set, base, options.seed)?;
        lap("mesh+labels", stages);
        let (styles, background) = self.styles()?;
        // The locator needs only the mesh: built while the regions are.
        let (texture, locator) = Texture::new_alongside(
            mesh,
            labels,
            styles,
            background,
            self.texture_params(),
            options.seed,
            FaceLocator::new,
        )?;
        lap("regions+index+locator", stages);
        let flat = FlatTexture::with_locator(texture, locator, options.tileable);
        Ok(flat)
    }

    fn points(&self, domain: Domain, base: Option<&Folder>, seed: u64) -> Result<PointSet> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ STREAM_POINTS);
        let (mut pts, mut tags) = match &self.points {
            PointsSpec::Poisson {
                spacing,
                density,
                sparse,
                ..
            } => {
                let map = density
                    .as_ref()
                    .map(|d| ScalarMap::load(d, base, seed))
                    .transpose()?;
                let pts = points::poisson(
                    domain,
                    *spacing,
                    map.as_ref().map(|m| (m, *sparse)),
                    &mut rng,
                )
                .map_err(rekey("points.spacing", *spacing))?;
                let n = pts.len();
                (pts, vec![0; n])
            }
            PointsSpec::Uniform { spacing } => {
                if !(spacing.is_finite() && *spacing > 0.0) {
                    return Err(Error::param("spacing", "must be > 0"));
                }
                let side = if domain.periodic {
                    1.0
                } else {
                    1.0 + 2.0 * domain.margin
                };
                let count = (0.7 * side * side / (spacing * spacing)) as usize;
                let pts = points::uniform(domain, count, &mut rng)
                    .map_err(rekey("points.spacing", *spacing))?;
                (pts, vec![0; count])
            }
            PointsSpec::Grid { spacing, jitter } => {
                points::grid(domain, *spacing, *jitter, &mut rng)
                    .map_err(rekey("points.spacing", *spacing))?
            }
            PointsSpec::SineRows {
                width,
                height,
                step,
                frequency,
                amplitude,
            } => points::sine_rows(domain, *width, *height, *step, *frequency, *amplitude)
                .map_err(|e| match e {
                    Error::InvalidParameter { reason, .. } => Error::param(
                        "points.width",
                        format!("{width} (with points.height = {height}) {reason}"),
                    ),
                    other => other,
                })?,
        };
        if let PointsSpec::Poisson {
            spacing,
            rings: Some(r),
            ..
        } = &self.points
        {
            points::add_rings(
                &mut pts,
                &mut tags,
                Vec2::from(r.centre),
                r.radius,
                r.count,
                *spacing,
            )
            .map_err(rekey("points.rings.radius", r.radius))?;
        }
        Ok(points::finish(pts, tags, domain))
    }

    fn mesh_and_labels(
        &self,
        set: &PointSet,
        base: Option<&Folder>,
        seed: u64,
    ) -> Result<(Mesh<Vec2>, Labels)> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ STREAM_LABELS);
        if let MeshSpec::VoronoiCells { shrink } = self.mesh {
            if !matches!(self.labels, LabelSpec::Cells) {
                return Err(Error::param(
                    "labels.kind",
                    "a voronoi-cells mesh takes kind = \"cells\"",
                ));
            }
            return voronoi_cells(set, shrink);
        }
        let mesh = delaunay(&set.points, Some(set.canonical.clone()))?;
        let graph = LabelGraph::from_mesh(&mesh, set.n_canonical);
        let maps = |map: &MapSpec| -> Result<Vec<f32>> {
            let m = ScalarMap::load(map, base, seed)?;
            Ok(graph.positions().iter().map(|&p| m.sample(p)).collect())
        };
        // Branching terminals inside the visible square, so the tree shows.
        let visible = |p: Vec2| (0.05..=0.95).contains(&p.x) && (0.05..=0.95).contains(&p.y);
        let mut labels = self.label_graph(
            &graph,
            Some(&set.tags[..set.n_canonical]),
            &maps,
            &visible,
            &mut rng,
        )?;
        // Boundary rings: the outer ring and everything outside it are background.
        if let PointsSpec::Poisson { rings: Some(r), .. } = &self.points {
            let c = Vec2::from(r.centre);
            for v in 0..set.n_canonical {
                if set.tags[v] == 1 || (set.points[v] - c).length() > r.radius {
                    labels.label[v] = 0;
                    labels.style[v] = 0;
                }
            }
        }
        if let LabelSpec::Random { mask: Some(m), .. } = &self.labels {
            let c = Vec2::from(m.centre);
            for v in 0..set.n_canonical {
                if (set.points[v] - c).length() > m.radius {
                    labels.label[v] = 0;
                    labels.style[v] = 0;
                }
            }
        }
        // Ghosts copy their originals.
        let full = Labels {
            label: set
                .canonical
                .iter()
                .map(|&c| labels.label[c as usize])
                .collect(),
            style: set
                .canonical
                .iter()
                .map(|&c| labels.style[c as usize])
                .collect(),
        };
        Ok((mesh, full))
    }

    /// Labels the vertices of `graph` as the preset's `[labels]` says; the same code labels
    /// flat meshes and surface graphs. `tags`: per-vertex tags (grid rows) where the points
    /// have them; `maps`: the value of a scalar map at every vertex; `visible`: where
    /// branching terminals may go.
    pub fn label_graph<P: Position>(
        &self,
        graph: &LabelGraph<P>,
        tags: Option<&[u32]>,
        maps: &dyn Fn(&MapSpec) -> Result<Vec<f32>>,
        visible: &dyn Fn(P) -> bool,
        rng: &mut rand_pcg::Pcg64Mcg,
    ) -> Result<Labels> {
        let n_styles = self.style.len();
        let labels = match &self.labels {
            LabelSpec::Random { p, .. } => {
                if !(0.0..=1.0).contains(p) {
                    return Err(Error::param("labels.p", "must be in [0, 1]"));
                }
                label::random_binary(graph, *p, rng)
            }
            LabelSpec::Spots {
                size,
                size_map,
                size_min,
            } => {
                if *size == 0 || *size > 100_000 {
                    return Err(Error::param("labels.size", "must be between 1 and 100000"));
                }
                match size_map {
                    None => label::grow_clusters(graph, |_| *size as usize, true, rng),
                    Some(map) => {
                        let v = maps(map)?;
                        let (lo, hi) = (*size_min as f32, *size as f32);
                        label::grow_clusters(
                            graph,
                            |s| (lo + (hi - lo) * v[s as usize]).round() as usize,
                            true,
                            rng,
                        )
                    }
                }
            }
            LabelSpec::Stripes { length } => {
                if *length == 0 || *length > 100_000 {
                    return Err(Error::param(
                        "labels.length",
                        "must be between 1 and 100000",
                    ));
                }
                label::grow_clusters(graph, |_| *length as usize, false, rng)
            }
            LabelSpec::Clusters { centres } => {
                if *centres == 0 {
                    return Err(Error::param("labels.centres", "must be at least 1"));
                }
                label::round_robin(graph, *centres as usize, n_styles, rng)
            }
            LabelSpec::Branching {
                terminals,
                thickness,
            } => {
                use rand::seq::index::sample;
                let n = graph.len();
                let k = (*terminals as usize).min(n);
                let inside: Vec<u32> = (0..n as u32)
                    .filter(|&v| visible(graph.positions()[v as usize]))
                    .collect();
                let pool = if inside.len() >= k {
                    inside
                } else {
                    (0..n as u32).collect()
                };
                let picks: Vec<u32> = sample(rng, pool.len(), k)
                    .into_iter()
                    .map(|i| pool[i])
                    .collect();
                label::branching(graph, &picks, *thickness)
            }
            LabelSpec::Voronoi {
                site_spacing,
                width,
            } => {
                if site_spacing.is_nan() || *site_spacing <= 0.0 {
                    return Err(Error::param("labels.site-spacing", "must be > 0"));
                }
                label::voronoi(graph, *site_spacing, *width, rng)
            }
            LabelSpec::Unique => label::unique(graph),
            LabelSpec::Bands { direction, width } => {
                if width.is_nan() || *width <= 0.0 {
                    return Err(Error::param("labels.width", "must be > 0"));
                }
                label::bands(graph, *direction, *width, n_styles)
            }
            LabelSpec::Rows => match tags {
                Some(t) => label::by_tag(t, n_styles),
                None => {
                    return Err(Error::param(
                        "labels.kind",
                        "\"rows\" needs row points (points kind = \"sine-rows\")",
                    ));
                }
            },
            LabelSpec::Image { map, threshold } => label::threshold(&maps(map)?, *threshold),
            LabelSpec::ImageProbability { map } => label::probabilistic(&maps(map)?, rng),
            LabelSpec::Cells => {
                return Err(Error::param(
                    "labels.kind",
                    "\"cells\" needs mesh kind = \"voronoi-cells\"",
                ));
            }
        };
        Ok(labels)
    }
}
