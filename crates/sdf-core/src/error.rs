//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong while building or evaluating a texture.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of its valid range; the message names it.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter, as the user wrote it.
        name: String,
        /// Why the value is refused.
        reason: String,
    },
    /// Input geometry cannot be triangulated or is degenerate.
    #[error("degenerate geometry: {0}")]
    Degenerate(String),
    /// A preset could not be parsed.
    #[error("preset `{name}`: {reason}")]
    Preset {
        /// The preset's name or file.
        name: String,
        /// What is wrong, in preset terms.
        reason: String,
    },
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be read (missing, outside the preset's folder, too large).
    #[error(transparent)]
    File(#[from] sdf_io::Error),
    /// An image (for labels or densities) could not be decoded.
    #[error("{}: {reason}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// The decoder's message.
        reason: String,
    },
}

impl Error {
    pub(crate) fn param(name: &str, reason: impl Into<String>) -> Error {
        Error::InvalidParameter {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}

/// `Ok(v)` when `v` is finite, else the error naming `name`. NaN fails every comparison, so
/// a range test written as `v < lo` lets it through, and infinities pass `v > 0`: every float
/// parameter goes through here (or through [`in_range`]) first.
pub(crate) fn finite(name: &str, v: f32) -> Result<f32> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::param(
            name,
            format!("must be a finite number, not {v}"),
        ))
    }
}

/// `Ok(v)` when `v` is finite and in `lo..=hi`, else the error naming `name` and the range.
pub(crate) fn in_range(name: &str, v: f32, lo: f32, hi: f32) -> Result<f32> {
    finite(name, v)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(Error::param(
            name,
            format!("{v} is out of range: must be between {lo} and {hi}"),
        ))
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;
