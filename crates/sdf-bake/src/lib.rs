//! The library behind the `sdf-bake` command line: loading models, baking, writing glTF.
//! The binary (`main.rs`) parses arguments and calls these; the fuzz targets and tests call
//! them directly.

pub mod bake;
pub mod builtin;
pub mod document;
pub mod export;
pub mod load;
pub mod maps;
pub mod output;
pub mod pipeline;
pub mod preview;
pub mod prune;
pub mod raster;
