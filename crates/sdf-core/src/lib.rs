//! # sdf-core
//!
//! Smooth signed distance field textures after Choy (2016), *Smooth Signed Distance Field
//! Textures*: points are triangulated, labelled and grouped; each group's interior and
//! exterior contours give smooth R-function distance fields; those combine into a C1 region
//! field `dN` whose zero set is the region boundary; regions blend into a texture.
//!
//! The pipeline, and which module owns each step:
//!
//! | step | module | main types |
//! |---|---|---|
//! | points | [`points`] | [`PointSet`], [`Domain`] |
//! | mesh | [`mesh`], [`cells`] | [`Mesh`], [`FaceLocator`] |
//! | labels | [`label`] | [`LabelGraph`], [`Labels`] |
//! | groups, contours, face index | [`region`] | [`Regions`] |
//! | field math | [`field`] | [`Segment`], [`FieldParams`] |
//! | colours | [`style`] | [`Style`] |
//! | evaluation | [`texture`], [`flat`] | [`Texture`], [`FlatTexture`], [`Sample`] |
//! | presets | [`preset`] | [`Preset`], [`PresetSpec`] |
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

pub mod cells;
pub mod error;
pub mod field;
pub mod flat;
pub mod geom;
pub mod label;
pub mod maps;
mod material;
pub mod mesh;
pub mod points;
pub mod preset;
pub mod region;
pub mod report;
mod simd;
pub mod style;
pub mod texture;
pub mod weld;

pub use error::{Error, Result};
pub use field::{FieldParams, Segment, Trim, blend_weight, contour_distance, region_field};
pub use flat::FlatTexture;
pub use geom::{Position, smoothstep};
pub use label::LabelGraph;
pub use maps::{MapSpec, ScalarMap};
pub use material::{MapParams, Material, MaterialBand};
pub use mesh::{FaceLocator, Mesh, delaunay};
pub use points::{Domain, PointSet};
pub use preset::{BuildOptions, Preset, PresetSpec, Stages};
pub use region::{Labels, Regions};
pub use style::{Rgb, Style, encode_srgb8, linear_to_srgb, parse_hex_colour, srgb_to_linear};
pub use texture::{Evaluator, Sample, Texture, TextureParams};
