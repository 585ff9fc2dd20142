//! The `sdf-view` binary's modules (the library's are beside this folder, in `src/`).

pub mod args;
pub mod compare;
pub mod render;
