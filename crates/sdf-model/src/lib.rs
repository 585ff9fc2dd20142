//! # sdf-model
//!
//! The one model reader of the tools (sdf-bake, sdf-view, the plugin's model check). [`read`]
//! turns an OBJ, glTF or GLB file from a stranger into world-space [`Primitive`]s with
//! normals, every texture coordinate set, materials and the images they name, plus warnings
//! and a typed [`Error`]:
//!
//! - glTF: every node instance of the default scene; strips and fans triangulated;
//!   mirrored transforms turned round (and marked, so writers can turn them back); skins
//!   posed where the scene places their joints; `KHR_mesh_quantization` dequantised;
//!   `KHR_texture_transform` read; every `TEXCOORD_n`.
//! - OBJ (tobj): one primitive per object and material, the material library and its
//!   `map_Kd` images read from the model's folder.
//!
//! Underneath, [`open`] reads a glTF file within size limits, decodes Draco- and
//! meshopt-compressed geometry into plain buffers ([`DECODED_EXTENSIONS`]), refuses other
//! extensions that change how geometry is stored, checks what the `gltf` crate would panic
//! on, and reads the buffers and images the file names from inside its own folder only
//! ([`sdf_io::Folder`]). [`check_primitive`] and [`scene_nodes`] guard each read: accessor
//! types, strides and bounds, node cycles, and limits on what a scene may place.

#![warn(missing_docs)]

mod accessor;
mod check;
mod decompress;
mod error;
mod gltf_read;
mod model;
mod obj_read;
mod open;
mod read;
pub mod tangent;

pub use check::{
    COORDINATE_LIMIT, MAX_NODE_INSTANCES, MAX_TRIANGLES, MAX_VERTICES, check_coordinate_extent,
    check_primitive, check_views, scene_nodes,
};
pub use error::{Error, Result};
pub use gltf_read::MAX_UV_SETS;
pub use model::{
    ImageSource, Material, Model, Origin, Primitive, Source, TextureSlot, UvTransform, Wrap,
};
pub use open::{DECODED_EXTENSIONS, Image, Opened, SUPPORTED_EXTENSIONS, open};
pub use read::{MIN_EXTENT, read};
