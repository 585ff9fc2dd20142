//! The texture-state file: everything needed to rebuild a baked surface texture exactly, so a
//! viewer or another renderer can evaluate the pattern itself at any surface point.
//!
//! The file holds the welded surface in world space, the relaxed points on it, the preset
//! (as TOML, overrides applied) and the seed. Every later step (graph, labels, regions,
//! fields) is deterministic, so [`SurfaceTexture::from_state`](crate::SurfaceTexture::from_state)
//! rebuilds the very texture that was baked. Layout: the 8 bytes `SDFSTATE`, a little-endian
//! `u32` format version, then the [`TextureState`] fields encoded with `postcard`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

const MAGIC: &[u8; 8] = b"SDFSTATE";
/// Format version; bumped whenever the fields or their meaning change.
pub const STATE_VERSION: u32 = 1;

/// The contents of a texture-state file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextureState {
    /// Name of the preset (for messages).
    pub preset_name: String,
    /// The preset as TOML text, overrides applied.
    pub preset_toml: String,
    /// Random seed.
    pub seed: u64,
    /// Welded vertex positions, world space.
    pub positions: Vec<[f32; 3]>,
    /// Welded triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Relaxed points as (triangle, barycentric coordinates).
    pub points: Vec<(u32, [f32; 3])>,
}

impl TextureState {
    /// Encodes the state as the bytes of a texture-state file.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&STATE_VERSION.to_le_bytes());
        let body = postcard::to_stdvec(self).expect("plain data always serialises");
        bytes.extend_from_slice(&body);
        bytes
    }

    /// Decodes the bytes of a texture-state file.
    pub fn from_bytes(bytes: &[u8]) -> Result<TextureState> {
        let bad = |reason: String| Error::State(reason);
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(bad("not a texture-state file (no SDFSTATE header)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != STATE_VERSION {
            return Err(bad(format!(
                "texture-state format version {version}, but this build reads version {STATE_VERSION}"
            )));
        }
        let (state, rest): (TextureState, &[u8]) = postcard::take_from_bytes(&bytes[12..])
            .map_err(|e| bad(format!("truncated or corrupt texture state ({e})")))?;
        if !rest.is_empty() {
            return Err(bad(format!(
                "{} unexpected bytes after the texture state",
                rest.len()
            )));
        }
        Ok(state)
    }

    /// Reads a texture-state file.
    pub fn read(path: &Path) -> Result<TextureState> {
        let bytes = std::fs::read(path)
            .map_err(|e| Error::State(format!("cannot read {}: {e}", path.display())))?;
        TextureState::from_bytes(&bytes)
            .map_err(|e| Error::State(format!("{}: {e}", path.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> TextureState {
        TextureState {
            preset_name: "giraffe".into(),
            preset_toml: "x = 1\n".into(),
            seed: 7,
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, -0.5]],
            triangles: vec![[0, 1, 2]],
            points: vec![(0, [0.2, 0.3, 0.5])],
        }
    }

    #[test]
    fn bytes_round_trip_exactly() {
        let state = sample();
        assert_eq!(TextureState::from_bytes(&state.to_bytes()).unwrap(), state);
    }

    #[test]
    fn damaged_files_are_reported() {
        let bytes = sample().to_bytes();
        for cut in [0, 5, 12, bytes.len() - 1] {
            assert!(matches!(
                TextureState::from_bytes(&bytes[..cut]),
                Err(Error::State(_))
            ));
        }
        let mut wrong = bytes.clone();
        wrong[8] = 99;
        let e = TextureState::from_bytes(&wrong).unwrap_err().to_string();
        assert!(e.contains("version 99"), "{e}");
        let mut longer = bytes;
        longer.push(0);
        assert!(TextureState::from_bytes(&longer).is_err());
    }
}
