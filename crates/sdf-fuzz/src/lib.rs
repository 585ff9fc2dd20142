//! # sdf-fuzz
//!
//! Fuzzing the readers of files that come from strangers: glTF/GLB and OBJ models (both the
//! baker's and the viewer's loaders), preset TOML, texture-state files, and the plugin's C ABI.
//!
//! - [`targets`]: one function per target, taking arbitrary bytes. Each calls the real entry
//!   points and ignores their errors; a panic, abort, hang or huge allocation in one of them
//!   is a bug in the library.
//! - [`mutate`]: a small deterministic mutator, for the bounded mutation run in the normal test
//!   suite (`tests/mutation.rs`) where libFuzzer is not available.
//! - [`seeds`]: writes the seed corpus (`cargo run -p sdf-fuzz --example seeds`).
//!
//! The libFuzzer harness is the separate cargo-fuzz project in `fuzz/`; see
//! `docs/FUZZING.md`.

pub mod mutate;
pub mod seeds;
pub mod targets;

/// A fuzz target: arbitrary bytes in, nothing out.
pub type Target = fn(&[u8]);

/// The fuzz targets by name, as the corpus folders and the cargo-fuzz targets are named.
pub const TARGETS: &[(&str, Target)] = &[
    ("gltf", targets::gltf),
    ("obj", targets::obj),
    ("preset", targets::preset),
    ("state", targets::state),
    ("plugin", targets::plugin),
];
