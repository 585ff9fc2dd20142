//! The texture-state file: everything needed to rebuild a baked surface texture exactly, so a
//! viewer or another renderer can evaluate the pattern itself at any surface point.
//!
//! The file holds the welded surface in world space, the relaxed points on it, the preset
//! (as TOML, overrides applied), the seed and the spacing the graph was built for. Every later step (graph, labels, regions,
//! fields) is deterministic, so [`SurfaceTexture::from_state`](crate::SurfaceTexture::from_state)
//! rebuilds the very texture that was baked. Layout: the 8 bytes `SDFSTATE`, a little-endian
//! `u32` format version, then the [`TextureState`] fields encoded with `postcard`.
//! Version 1 files (without [`TextureState::spacing`]) and version 2 files (without
//! [`TextureState::revision`]) are still read.
//!
//! A state stores points, not the graph: a build whose graph or pattern steps differ from
//! the baking build's evaluates the same state slightly differently where they differ. The
//! state records the [`PATTERN_REVISION`] it was baked with, and
//! [`TextureState::revision_note`] says when the reading build's differs.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

const MAGIC: &[u8; 8] = b"SDFSTATE";
/// Format version; bumped whenever the fields or their meaning change. 2 added
/// [`TextureState::spacing`], 3 [`TextureState::revision`].
pub const STATE_VERSION: u32 = 3;

/// Revision of the deterministic steps from a state's points to its pattern (surface graph,
/// labels, regions, fields), bumped whenever a change makes the same state evaluate
/// differently, so that a build can tell a state baked with other steps. 1: everything
/// before revisions were recorded (format 1 and 2 files); 2: graph edges whose chords leave
/// the surface are flipped (2026-12-24).
pub const PATTERN_REVISION: u32 = 2;

/// Most points a texture state may hold (what `sdf-bake --points` allows).
pub const MAX_POINTS: usize = 1_000_000;
/// Most triangles a texture state may hold (what the model loaders allow).
pub const MAX_TRIANGLES: usize = 10_000_000;
/// Most vertex positions a texture state may hold (a welded mesh has about half as many
/// vertices as triangles; every triangle with its own three is the most that makes sense).
pub const MAX_POSITIONS: usize = 3 * MAX_TRIANGLES;
/// How far a stored barycentric coordinate may lie below zero, and their sum from one
/// (relaxed points are clamped and normalised, so only rounding is expected).
const BARY_TOLERANCE: f32 = 1e-3;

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
    /// The point spacing the surface graph was built for (world units). The fitting adds
    /// and drops points, but builds every graph for the spacing of the points it started
    /// with; `None` (format 1): the hexagonal spacing of the point count.
    pub spacing: Option<f32>,
    /// The [`PATTERN_REVISION`] of the build that baked it; `None` (formats 1 and 2): made
    /// before revisions were recorded.
    pub revision: Option<u32>,
}

/// Format 1: the fields before the spacing.
#[derive(Deserialize)]
struct StateV1 {
    preset_name: String,
    preset_toml: String,
    seed: u64,
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    points: Vec<(u32, [f32; 3])>,
}

/// Format 2: format 1's fields and the spacing (postcard writes a nested struct's fields in
/// line, so these are the bytes of the flat fields).
#[derive(Deserialize)]
struct StateV2 {
    v1: StateV1,
    spacing: Option<f32>,
}

impl StateV1 {
    /// The state with the fields later formats added.
    fn with(self, spacing: Option<f32>, revision: Option<u32>) -> TextureState {
        TextureState {
            preset_name: self.preset_name,
            preset_toml: self.preset_toml,
            seed: self.seed,
            positions: self.positions,
            triangles: self.triangles,
            points: self.points,
            spacing,
            revision,
        }
    }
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
        if !(1..=STATE_VERSION).contains(&version) {
            return Err(bad(format!(
                "texture-state format version {version}, but this build reads versions 1 to {STATE_VERSION}"
            )));
        }
        // The element counts are read first, so that a count no file of this length could
        // hold (or no texture state should) is refused before anything is allocated.
        check_counts(&bytes[12..]).map_err(|e| bad(format!("corrupt texture state: {e}")))?;
        let corrupt = |e: postcard::Error| bad(format!("truncated or corrupt texture state ({e})"));
        let body = &bytes[12..];
        let (state, rest): (TextureState, &[u8]) = match version {
            1 => {
                let (v1, rest): (StateV1, &[u8]) =
                    postcard::take_from_bytes(body).map_err(corrupt)?;
                (v1.with(None, None), rest)
            }
            2 => {
                let (v2, rest): (StateV2, &[u8]) =
                    postcard::take_from_bytes(body).map_err(corrupt)?;
                (v2.v1.with(v2.spacing, None), rest)
            }
            _ => postcard::take_from_bytes(body).map_err(corrupt)?,
        };
        if !rest.is_empty() {
            return Err(bad(format!(
                "{} unexpected bytes after the texture state",
                rest.len()
            )));
        }
        Ok(state)
    }

    /// What a reader should tell its user when this build's [`PATTERN_REVISION`] differs
    /// from the one the state was baked with: the texture is still rebuilt, but where the
    /// steps changed in between (typically a few places of the surface graph) the pattern
    /// evaluated from the state can differ from the baked texture. `None` when they agree.
    pub fn revision_note(&self) -> Option<String> {
        let made = match self.revision {
            Some(r) if r == PATTERN_REVISION => return None,
            Some(r) => format!("pattern revision {r}"),
            None => "a build before pattern revisions were recorded".to_string(),
        };
        Some(format!(
            "the texture state was baked with {made}, this build has pattern revision \
             {PATTERN_REVISION}: the pattern evaluated from it can differ slightly from the \
             baked texture where the steps changed; bake again to match"
        ))
    }

    /// Checks what decoding cannot: counts within the limits, points on existing triangles
    /// with finite, non-negative barycentrics summing to one (up to rounding). Vertex
    /// indices and positions are checked when the mesh is built.
    pub fn check(&self) -> Result<()> {
        let bad = |reason: String| Err(Error::State(format!("texture state: {reason}")));
        for (what, n, max) in [
            ("points", self.points.len(), MAX_POINTS),
            ("triangles", self.triangles.len(), MAX_TRIANGLES),
            ("vertex positions", self.positions.len(), MAX_POSITIONS),
        ] {
            if n > max {
                return bad(format!("{n} {what}, more than the {max} allowed"));
            }
        }
        if let Some(s) = self.spacing
            && !(s.is_finite() && s > 0.0)
        {
            return bad(format!(
                "point spacing {s} (it must be finite and positive)"
            ));
        }
        let nt = self.triangles.len();
        for (i, &(t, b)) in self.points.iter().enumerate() {
            if t as usize >= nt {
                return Err(Error::PointOutOfRange {
                    point: i,
                    triangle: t,
                    triangle_count: nt,
                });
            }
            let sum = b.iter().map(|&x| x as f64).sum::<f64>();
            if !b.iter().all(|x| x.is_finite() && *x >= -BARY_TOLERANCE)
                || (sum - 1.0).abs() > BARY_TOLERANCE as f64
            {
                return bad(format!(
                    "point {i} has barycentric coordinates {b:?} (they must be non-negative and sum to 1)"
                ));
            }
        }
        Ok(())
    }

    /// Reads a texture-state file.
    pub fn read(path: &Path) -> Result<TextureState> {
        // A file far larger than the largest state is refused before it is read.
        let max_len = 12
            + 2 * (1 << 20)
            + 12 * MAX_POSITIONS as u64
            + 15 * MAX_TRIANGLES as u64
            + 17 * MAX_POINTS as u64
            + 5;
        // Only a regular file, its size checked on the open file (`/dev/zero` reports 0).
        let bytes = sdf_io::read_file("texture state", path, max_len + (64 << 20))
            .map_err(|e| Error::State(e.to_string()))?;
        TextureState::from_bytes(&bytes)
            .map_err(|e| Error::State(format!("{}: {e}", path.display())))
    }
}

/// Reads postcard's varint encoding of an unsigned integer.
fn varint(bytes: &mut &[u8]) -> Result<u64, String> {
    let mut value = 0u64;
    for i in 0..10 {
        let (&b, rest) = bytes.split_first().ok_or("truncated")?;
        *bytes = rest;
        value |= ((b & 0x7f) as u64) << (7 * i);
        if b & 0x80 == 0 {
            return Ok(value);
        }
    }
    Err("overlong varint".into())
}

/// Walks the postcard encoding of a [`TextureState`] reading only the lengths, and checks
/// each against the limits and against the bytes left (every position takes 12 bytes, every
/// triangle at least 3, every point at least 13): decoding then allocates no more than the
/// file's own size warrants.
fn check_counts(body: &[u8]) -> Result<(), String> {
    let mut at = body;
    let count = |at: &mut &[u8], what: &str, max: usize, min_bytes: usize| {
        let n = varint(at)?;
        if n > max as u64 {
            return Err(format!("{n} {what}, more than the {max} allowed"));
        }
        let n = n as usize;
        if n * min_bytes > at.len() {
            return Err(format!(
                "{n} {what} claimed, but only {} bytes follow",
                at.len()
            ));
        }
        Ok(n)
    };
    for what in ["preset name", "preset text"] {
        let n = count(&mut at, &format!("bytes of {what}"), usize::MAX >> 8, 1)?;
        at = &at[n..];
    }
    varint(&mut at)?;
    let n = count(&mut at, "vertex positions", MAX_POSITIONS, 12)?;
    at = &at[12 * n..];
    let n = count(&mut at, "triangles", MAX_TRIANGLES, 3)?;
    for _ in 0..3 * n {
        varint(&mut at)?;
    }
    count(&mut at, "points", MAX_POINTS, 13)?;
    Ok(())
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
            spacing: Some(0.25),
            revision: Some(PATTERN_REVISION),
        }
    }

    #[test]
    fn bytes_round_trip_exactly() {
        let state = sample();
        assert_eq!(TextureState::from_bytes(&state.to_bytes()).unwrap(), state);
    }

    /// Format-1 and format-2 files (the same bytes without the spacing and the revision,
    /// or without the revision) still read, without them.
    #[test]
    fn version_1_and_2_files_are_read() {
        let mut state = sample();
        let bytes = state.to_bytes();
        // The revision is the last field (`Some` is a 1 byte, then a 1-byte varint), the
        // spacing before it (`Some`, then 4 bytes of f32).
        let strip = |n: usize, version: u32| {
            let mut old = bytes[..bytes.len() - n].to_vec();
            old[8..12].copy_from_slice(&version.to_le_bytes());
            old
        };
        state.revision = None;
        assert_eq!(TextureState::from_bytes(&strip(2, 2)).unwrap(), state);
        state.spacing = None;
        assert_eq!(TextureState::from_bytes(&strip(7, 1)).unwrap(), state);
        // A file of this format cut before its revision is damaged, not version 2.
        assert!(TextureState::from_bytes(&strip(2, STATE_VERSION)).is_err());
    }

    #[test]
    fn the_revision_note_names_both_revisions() {
        let mut state = sample();
        assert_eq!(state.revision_note(), None);
        state.revision = Some(PATTERN_REVISION + 1);
        let note = state.revision_note().unwrap();
        assert!(
            note.contains(&format!("revision {}", PATTERN_REVISION + 1)),
            "{note}"
        );
        assert!(
            note.contains(&format!("revision {PATTERN_REVISION}")),
            "{note}"
        );
        state.revision = None;
        assert!(
            state
                .revision_note()
                .unwrap()
                .contains("before pattern revisions")
        );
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
