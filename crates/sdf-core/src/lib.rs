//! # sdf-core
//!
//! Smooth signed distance field textures after Choy (2016), *Smooth Signed Distance Field
//! Textures*: points are triangulated, labelled and grouped; each group's interior and
//! exterior contours give smooth R-function distance fields; those combine into a C1 region
//! field `dN` whose zero set is the region boundary; regions blend into a texture.
//!
//! The pipeline, and which (private) module owns each step; everything is re-exported at the
//! crate root:
//!
//! | step | module | main types |
//! |---|---|---|
//! | points | `points` | [`PointSet`], [`Domain`] |
//! | mesh | `mesh`, `cells` | [`Mesh`], [`FaceLocator`] |
//! | connected components | `sets` | [`DisjointSets`] |
//! | labels | `label` | [`LabelGraph`], [`Labels`] |
//! | groups, contours, face index | `region` | [`Regions`] |
//! | field math | `field` | [`Segment`], [`FieldParams`], [`Batch`] |
//! | colours | `style` | [`Style`] |
//! | evaluation | `texture`, `flat` | [`Texture`], [`FlatTexture`], [`Sample`] |
//! | presets | `preset` | [`Preset`], [`PresetSpec`], [`BUILTIN`] |
//!
//! Two modules stay public because they are namespaces whose item names need them:
//! [`weld`] (`weld::weld`, `weld::key`, `weld::Welded`: the one exact-position weld every
//! crate shares) and [`report`] (`report::one_line`, how every binary prints an error, and
//! `report::process_cpu_time` for timing figures).
//!
//! Everything from labels to evaluation is generic over [`Position`], so the same code serves
//! flat textures (`Vec2`) and textures on surface graphs (`Vec3`).
//!
//! ```
//! use sdf_core::{BuildOptions, Evaluator, Preset};
//! let preset = Preset::builtin("spots")?;
//! let texture = preset.build_flat(&BuildOptions { seed: 1, tileable: true })?;
//! let pixels = texture.render(64, 64, Evaluator::Fast, None, |s| s.colour);
//! assert_eq!(pixels.len(), 64 * 64);
//! # Ok::<(), sdf_core::Error>(())
//! ```

mod cells;
mod error;
mod field;
mod flat;
mod geom;
mod label;
mod maps;
mod material;
mod mesh;
mod points;
mod preset;
mod region;
pub mod report;
mod sets;
mod simd;
mod style;
mod texture;
pub mod weld;

pub use error::{Error, Result};
pub use field::{
    Batch, FAR, FieldParams, LANES, Segment, Trim, blend_weight, contour_distance,
    contour_distances, region_field,
};
pub use flat::FlatTexture;
pub use geom::{Position, smoothstep};
pub use label::LabelGraph;
pub use maps::{MapSpec, ScalarMap};
pub use material::{MapParams, Material, MaterialBand};
pub use mesh::{FaceLocator, Mesh, NO_FACE, barycentric, delaunay};
pub use points::{Domain, PointSet};
pub use sets::DisjointSets;
// The schema types are the types of `PresetSpec`'s public fields, and the limits are the
// preset format's documented bounds, so both are public too.
pub use preset::{
    BUILTIN, BandSpec, BuildOptions, CircleSpec, FieldSpec, LabelSpec, MAX_BAND_DEPTH, MAX_BANDS,
    MAX_CENTRE, MAX_RING_RADIUS, MAX_SITE_SPACING, MAX_SPACING, MaterialBandSpec, MaterialSpec,
    MeshSpec, PointsSpec, Preset, PresetSpec, RingSpec, Stages, StyleMaterialSpec, StyleSpec,
};
pub use region::{FacePrimitives, FaceRegion, Labels, Region, Regions};
pub use style::{
    Band, Rgb, Style, encode_srgb8, hash_unit, linear_to_srgb, parse_hex_colour, srgb_to_linear,
};
pub use texture::{Evaluator, Sample, Texture, TextureParams};
