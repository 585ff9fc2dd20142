//! Presets: TOML descriptions of a whole pattern (points, mesh, labels, field, styles), the
//! built-in ones embedded in the binary, `--set key=value` overrides, and building a
//! [`FlatTexture`] from them.

use crate::cells::voronoi_cells;
use crate::error::{Error, Result};
use crate::field::{FieldParams, Trim};
use crate::flat::FlatTexture;
use crate::geom::Position;
use crate::label::{self, LabelGraph};
use crate::maps::{MapSpec, ScalarMap};
use crate::mesh::{FaceLocator, Mesh, delaunay};
use crate::points::{self, Domain, PointSet};
use crate::region::Labels;
use crate::style::{Band, Style, parse_hex_colour};
use crate::texture::{Texture, TextureParams};
use glam::Vec2;
use rand::SeedableRng;
use serde::Deserialize;
use std::path::{Path, PathBuf};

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
    base: Option<PathBuf>,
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

    /// A built-in preset by name, or else a TOML file at that path.
    pub fn load(name_or_path: &str) -> Result<Preset> {
        if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
            return Preset::builtin(name_or_path);
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
                path: path.to_path_buf(),
                source,
            })?;
            let name = path
                .file_stem()
                .map_or(name_or_path.to_string(), |s| s.to_string_lossy().into());
            return Preset::parse(&name, &text, path.parent().map(Path::to_path_buf));
        }
        Preset::builtin(name_or_path)
    }

    /// Parses preset TOML; `base` resolves relative image paths.
    pub fn parse(name: &str, text: &str, base: Option<PathBuf>) -> Result<Preset> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| Error::Preset {
            name: name.into(),
            reason: e.message().to_string(),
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

    /// The directory relative image paths are resolved against.
    pub fn base(&self) -> Option<&Path> {
        self.base.as_deref()
    }

    /// The validated, typed preset.
    pub fn spec(&self) -> Result<PresetSpec> {
        let spec: PresetSpec =
            toml::Value::Table(self.table.clone())
                .try_into()
                .map_err(|e: toml::de::Error| Error::Preset {
                    name: self.name.clone(),
                    reason: e.message().to_string(),
                })?;
        if spec.style.is_empty() {
            return Err(Error::Preset {
                name: self.name.clone(),
                reason: "at least one [[style]] is needed".into(),
            });
        }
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
        spec.build_flat(self.base.as_deref(), options).map_err(wrap)
    }

    /// As [`Preset::build_flat`], recording stage timings.
    pub fn build_flat_timed(
        &self,
        options: &BuildOptions,
        stages: &mut Stages,
    ) -> Result<FlatTexture> {
        self.spec()?
            .build_flat_timed(self.base.as_deref(), options, stages)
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
    /// Round-robin clusters from `centres` seeds.
    Clusters { centres: u32 },
    /// Approximate Steiner tree through `terminals` random points.
    Branching {
        terminals: u32,
        #[serde(default)]
        thickness: u32,
    },
    /// Irregular Voronoi cells with outlines `width` rings wide.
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
    pub fn build_flat(&self, base: Option<&Path>, options: &BuildOptions) -> Result<FlatTexture> {
        self.build_flat_timed(base, options, &mut Stages::default())
    }

    /// Builds the flat texture, recording how long each stage took.
    pub fn build_flat_timed(
        &self,
        base: Option<&Path>,
        options: &BuildOptions,
        stages: &mut Stages,
    ) -> Result<FlatTexture> {
        let spacing = self.spacing();
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(Error::param("spacing", "must be > 0"));
        }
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

    fn points(&self, domain: Domain, base: Option<&Path>, seed: u64) -> Result<PointSet> {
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
                )?;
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
                let pts = points::uniform(domain, count, &mut rng)?;
                (pts, vec![0; count])
            }
            PointsSpec::Grid { spacing, jitter } => {
                points::grid(domain, *spacing, *jitter, &mut rng)?
            }
            PointsSpec::SineRows {
                width,
                height,
                step,
                frequency,
                amplitude,
            } => points::sine_rows(domain, *width, *height, *step, *frequency, *amplitude)?,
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
            )?;
        }
        Ok(points::finish(pts, tags, domain))
    }

    fn mesh_and_labels(
        &self,
        set: &PointSet,
        base: Option<&Path>,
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
