//! The typed preset: the serde schema of the TOML (unknown keys rejected), with the
//! defaults of omitted values.

#[cfg(doc)]
use super::MAX_SITE_SPACING;
use crate::field::{FieldParams, Trim};
use crate::maps::MapSpec;
use crate::material::{MapParams, Material};
use serde::Deserialize;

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
#[derive(Clone, Debug, Deserialize, strum::VariantNames)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
#[strum(serialize_all = "kebab-case")]
pub enum PointsSpec {
    /// Poisson disk with minimum spacing, optionally variable density.
    Poisson {
        /// Minimum distance between points where the density map is 1.
        spacing: f32,
        /// Where points are dense (1) or sparse (0); uniform when absent.
        density: Option<MapSpec>,
        /// Spacing multiplier where the density map is 0.
        #[serde(default = "default_sparse")]
        sparse: f32,
        /// Boundary rings of points on a circle.
        rings: Option<RingSpec>,
    },
    /// Independent uniform points, as many as a Poisson set of this spacing would have.
    Uniform {
        /// The Poisson spacing whose point count to match.
        spacing: f32,
    },
    /// Jittered regular grid.
    Grid {
        /// Distance between grid points.
        spacing: f32,
        /// Random offset, as a fraction of the spacing.
        #[serde(default)]
        jitter: f32,
    },
    /// Wavy rows (smooth stripes).
    SineRows {
        /// Distance between points along a row (columns).
        width: f32,
        /// Distance from the first row to the second (rows then grow by `step`).
        height: f32,
        /// How much taller each row is than the one below (graded stripes).
        #[serde(default)]
        step: f32,
        /// Waves per unit of x.
        #[serde(default)]
        frequency: f32,
        /// Wave height (`y + amplitude · sin(2π·frequency·x)`).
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
#[derive(Clone, Debug, Deserialize, Default, strum::VariantNames)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
#[strum(serialize_all = "kebab-case")]
pub enum MeshSpec {
    /// Delaunay triangulation of the points.
    #[default]
    Delaunay,
    /// Smooth Voronoi cells around the points (labels come with the mesh).
    VoronoiCells {
        /// Size of each cell's inner polygon, in `[0, 1)` (0: the site alone).
        #[serde(default)]
        shrink: f32,
    },
}

/// Labellings.
#[derive(Clone, Debug, Deserialize, strum::VariantNames)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
#[strum(serialize_all = "kebab-case")]
pub enum LabelSpec {
    /// Random binary with foreground probability `p`.
    Random {
        /// Foreground probability.
        p: f32,
        /// Only points inside this circle can be foreground.
        mask: Option<CircleSpec>,
    },
    /// BFS clusters of `size` points, or sizes from a map between `size-min` and `size`.
    Spots {
        /// Points per cluster (the largest, with a size map).
        size: u32,
        /// Cluster size from `size-min` (map 0) to `size` (map 1).
        #[serde(rename = "size-map")]
        size_map: Option<MapSpec>,
        /// Smallest cluster with a size map.
        #[serde(default, rename = "size-min")]
        size_min: u32,
    },
    /// DFS clusters of at most `length` points.
    Stripes {
        /// Most points per stripe.
        length: u32,
    },
    /// Round-robin clusters from `centres` seeds (more centres than points: one per point).
    Clusters {
        /// Seeds, one per cluster.
        centres: u32,
    },
    /// Approximate Steiner tree through `terminals` random points (more than there are
    /// points: every point), grown by `thickness` rings (thicker than the graph: everything).
    Branching {
        /// Random points the tree connects.
        terminals: u32,
        /// Rings of neighbours added around the tree.
        #[serde(default)]
        thickness: u32,
    },
    /// Irregular Voronoi cells, sites `site-spacing` apart (at most [`MAX_SITE_SPACING`]),
    /// with outlines `width` rings wide (wider than the cells: as wide as they allow).
    Voronoi {
        /// Distance between cell sites.
        #[serde(rename = "site-spacing")]
        site_spacing: f32,
        /// Outline width, in rings of points.
        #[serde(default = "one")]
        width: u32,
    },
    /// Every point its own label.
    Unique,
    /// Parallel bands across `direction` (x, y, z; z ignored on flat textures), `width` wide:
    /// stripes from a function of position.
    Bands {
        /// Across which the bands alternate.
        direction: [f32; 3],
        /// Band width.
        width: f32,
    },
    /// One label per point row (for sine-rows points).
    Rows,
    /// Foreground where a map exceeds `threshold`.
    Image {
        /// The map (usually an image).
        map: MapSpec,
        /// Foreground above this value.
        #[serde(default = "half")]
        threshold: f32,
    },
    /// Foreground with probability given by a map.
    ImageProbability {
        /// Foreground probability at each point.
        map: MapSpec,
    },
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
