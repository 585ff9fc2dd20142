//! The errors of reading and writing, each one line naming the file.

use std::path::PathBuf;

/// A failure to read or write a file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file named inside another file lies outside that file's folder.
    #[error(
        "the {what} `{reference}` lies outside the folder {}; only files inside it are read (--allow-outside-paths allows others)",
        folder.display()
    )]
    Outside {
        /// What the reference is ("buffer URI", "material library", ...).
        what: String,
        /// The reference as written.
        reference: String,
        /// The folder it had to stay in.
        folder: PathBuf,
    },
    /// A reference is an absolute path or a `file:` URL.
    #[error(
        "the {what} `{reference}` is an absolute path; only files inside the folder {} are read (--allow-outside-paths allows others)",
        folder.display()
    )]
    Absolute {
        /// What the reference is.
        what: String,
        /// The reference as written.
        reference: String,
        /// The folder it had to stay in.
        folder: PathBuf,
    },
    /// A named file does not exist.
    #[error("the {what} `{}` is missing", path.display())]
    Missing {
        /// What the file is.
        what: String,
        /// The path looked for.
        path: PathBuf,
    },
    /// A named file is a folder, FIFO, device or socket.
    #[error("the {what} `{}` is not a regular file", path.display())]
    NotRegular {
        /// What the file is.
        what: String,
        /// The path.
        path: PathBuf,
    },
    /// A file is larger than its kind may be.
    #[error("the {what} `{}` is {size} bytes, more than the {limit} allowed", path.display())]
    TooLarge {
        /// What the file is.
        what: String,
        /// The path.
        path: PathBuf,
        /// Its size in bytes (at least this much).
        size: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// An output path cannot be used (wrong extension, missing folder, an input, a duplicate).
    #[error("{0}")]
    Output(String),
    /// Reading or writing failed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// "read" or "write".
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Producing an output's contents failed.
    #[error("cannot write {}: {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// The result of reading or writing.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Error {
        Error::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
