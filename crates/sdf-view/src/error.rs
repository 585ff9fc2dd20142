//! Typed errors of the library; the binary wraps them in `anyhow` for one-line messages.

use std::path::PathBuf;

/// Result alias for this crate.
pub type Result<T> = std::result::Result<T, ViewError>;

/// Everything that can go wrong when loading, rendering or comparing.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The named file does not exist.
    #[error("{}: not found", .0.display())]
    NotFound(PathBuf),
    /// An image could not be decoded or has an unusable layout.
    #[error("{}: cannot read image: {reason}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A file that cannot be read: outside its folder, special, too large.
    #[error(transparent)]
    File(#[from] sdf_io::Error),
    /// A model file could not be loaded.
    #[error("{}: {message}", path.display())]
    Model {
        /// The model file.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
    /// A scene file could not be parsed or names a bad value.
    #[error("{}: {message}", path.display())]
    Scene {
        /// The scene file.
        path: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
    /// An EXR could not be read or written.
    #[error("{}: {message}", path.display())]
    Exr {
        /// The EXR file.
        path: PathBuf,
        /// The codec's message.
        message: String,
    },
    /// An invalid value or argument; the message says which and why.
    #[error("{0}")]
    Invalid(String),
    /// Compared images differ in size: width and height of the first, then of the second.
    #[error("image sizes differ: {0}x{1} vs {2}x{3}")]
    SizeMismatch(u32, u32, u32, u32),
    /// The texture-state file for the reference pattern could not be loaded or does not fit the
    /// model.
    #[error("reference texture: {0}")]
    Reference(String),
}

/// A TOML error as `line N: <problem>` on one line: toml's own `Display` puts only
/// "TOML parse error at line N, column M" on its first line and the problem after a
/// source excerpt.
pub(crate) fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let problem = e.message().trim().replace('\n', "; ");
    match e.span() {
        Some(span) => {
            let before = text.get(..span.start).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("line {line}, column {column}: {problem}")
        }
        None => problem,
    }
}

impl ViewError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        let path = path.into();
        if source.kind() == std::io::ErrorKind::NotFound {
            ViewError::NotFound(path)
        } else {
            ViewError::Io { path, source }
        }
    }

    pub(crate) fn model(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        ViewError::Model {
            path: path.into(),
            message: message.into(),
        }
    }
}
