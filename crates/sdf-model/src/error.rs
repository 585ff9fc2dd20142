//! What can be wrong with a glTF file.

/// A glTF file that cannot be read, with the part at fault named.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The file breaks the glTF rules or this reader's limits; the message names the part.
    #[error("{0}")]
    Malformed(String),
    /// The file, or one it names, cannot be read (outside the folder, missing, too large).
    #[error(transparent)]
    File(#[from] sdf_io::Error),
    /// The model needs an extension that changes how geometry is stored.
    #[error(
        "the model requires the glTF extension `{0}`, which is not supported; export the model without mesh compression or quantisation"
    )]
    Extension(String),
    /// An image cannot be decoded.
    #[error("image {index}{name} cannot be decoded: {reason}")]
    Image {
        /// The image's index.
        index: usize,
        /// ` (`name`)` or empty.
        name: String,
        /// Why.
        reason: String,
    },
}

/// The result of reading a glTF file.
pub type Result<T, E = Error> = std::result::Result<T, E>;
