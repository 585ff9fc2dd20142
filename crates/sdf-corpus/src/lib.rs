//! # sdf-corpus
//!
//! Messy meshes for tests and benchmarks of the surface pipeline (issue #14):
//!
//! | module | what it provides |
//! |---|---|
//! | [`soup`] | [`Soup`], a raw triangle soup, and clean shapes to start from (icosphere, torus) |
//! | [`defects`] | [`Defect`] and [`messy`]: deterministic, seeded defects a real asset has (fins, cracks, slivers, shells, holes, tiny parts, thin sheets, pinched vertices) |
//! | [`models`] | the public models in `../shared/models`, `None` (said out loud) when absent |
//! | [`metrics`] | figures of a surface graph computed from plain arrays, independently of the graph code under test: isolated points, hit rate, edge lengths, chord deviation, topology per closed component |
//!
//! The crate knows nothing of `sdf-surface`: everything goes in and out as positions and
//! triangle indices, so the metrics cannot share a bug with the code they measure.
//!
//! ```
//! use sdf_corpus::{Defect, messy, soup};
//!
//! let clean = soup::icosphere(1.0, 3);
//! let fins = messy(&clean, Defect::Fins, 7, 0.1);
//! assert!(fins.triangles.len() > clean.triangles.len());
//! // Deterministic: the same seed gives the same soup.
//! assert_eq!(fins, messy(&clean, Defect::Fins, 7, 0.1));
//! ```
#![warn(missing_docs)]

pub mod defects;
pub mod metrics;
pub mod models;
pub mod soup;

pub use defects::{Defect, messy};
pub use soup::Soup;
