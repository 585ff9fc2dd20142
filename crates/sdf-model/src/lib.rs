//! # sdf-model
//!
//! Reading a glTF file from a stranger, for both model loaders (sdf-bake's and sdf-view's).
//! [`open`] reads the file within size limits, decodes Draco- and meshopt-compressed geometry
//! into plain buffers ([`DECODED_EXTENSIONS`]), refuses other extensions that change how
//! geometry is stored, checks what the `gltf` crate would panic on, and reads the buffers and images
//! the file names from inside its own folder only ([`sdf_io::Folder`]). The checks in
//! [`check_primitive`] and [`scene_nodes`] then guard each read: accessor types, strides and
//! bounds, node cycles, and limits on what a scene may place.

#![warn(missing_docs)]

mod check;
mod decompress;
mod error;
mod open;

pub use check::{
    COORDINATE_LIMIT, MAX_NODE_INSTANCES, MAX_TRIANGLES, MAX_VERTICES, check_coordinate_extent,
    check_primitive, check_views, scene_nodes,
};
pub use error::{Error, Result};
pub use open::{DECODED_EXTENSIONS, Image, Opened, SUPPORTED_EXTENSIONS, open};
