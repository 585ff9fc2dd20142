//! Bounded reads of regular files, and the folder a model's references must stay in.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// Size limits, in bytes, for the kinds of file the tools read. Each is far above what real
/// assets need and far below what would exhaust a 24 GiB machine.
pub mod limits {
    /// A model (OBJ, glTF, GLB) or one glTF buffer: 10 million triangles, the scene limit,
    /// take well under 1 GiB.
    pub const MODEL: u64 = 2 << 30;
    /// An encoded image (PNG, JPEG).
    pub const IMAGE: u64 = 512 << 20;
    /// A text file that names other files or holds settings: presets, scenes, MTL files.
    pub const TEXT: u64 = 64 << 20;
    /// A texture-state file.
    pub const STATE: u64 = 2 << 30;
    /// How much larger than its declared `byteLength` a glTF buffer file may be (padding).
    pub const BUFFER_SLACK: u64 = 4096;
}

/// Whether a file may name files outside its own folder.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Access {
    /// Only regular files inside the folder (or its subfolders), after following links.
    #[default]
    Confined,
    /// Any readable regular file, absolute paths and `file:` URLs included
    /// (`--allow-outside-paths`).
    Anywhere,
}

/// The folder of a file that names other files (a glTF, an OBJ, a preset, a scene); every
/// name in it resolves here.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Folder {
    root: PathBuf,
    access: Access,
}

impl Folder {
    /// The folder holding `file`, with links resolved.
    pub fn of(file: &Path, access: Access) -> Result<Folder> {
        let dir = match file.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let root = dir.canonicalize().map_err(|e| Error::io("read", dir, e))?;
        Ok(Folder { root, access })
    }

    /// The folder, canonical.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// What the folder allows.
    pub fn access(&self) -> Access {
        self.access
    }

    /// The regular file that `reference` (a path as written in the file, already
    /// percent-decoded) names. `what` names the reference in errors ("buffer URI").
    pub fn resolve(&self, what: &str, reference: &str) -> Result<PathBuf> {
        let path = Path::new(reference);
        let rooted = path
            .components()
            .next()
            .is_some_and(|c| matches!(c, Component::RootDir | Component::Prefix(_)));
        if rooted && self.access == Access::Confined {
            return Err(Error::Absolute {
                what: what.into(),
                reference: reference.into(),
                folder: self.root.clone(),
            });
        }
        let joined = self.root.join(path);
        let canonical = joined
            .canonicalize()
            .map_err(|e| not_found(e, what.into(), &joined, "read"))?;
        self.inside(what, reference, &canonical)?;
        regular(what, &canonical)?;
        Ok(canonical)
    }

    /// Where an output that `reference` names goes (a scene's image): its folder must exist
    /// and lie inside this one; the file itself need not exist yet.
    pub fn output(&self, what: &str, reference: &str) -> Result<PathBuf> {
        let path = Path::new(reference);
        if self.access == Access::Confined && path.has_root() {
            return Err(Error::Absolute {
                what: what.into(),
                reference: reference.into(),
                folder: self.root.clone(),
            });
        }
        let joined = self.root.join(path);
        let (Some(dir), Some(name)) = (joined.parent(), joined.file_name()) else {
            return Err(Error::Output(format!(
                "the {what} `{reference}` names no file"
            )));
        };
        let dir = dir
            .canonicalize()
            .map_err(|e| not_found(e, format!("folder of the {what}"), dir, "write"))?;
        self.inside(what, reference, &dir)?;
        Ok(dir.join(name))
    }

    /// Refuses a canonical path outside the folder (unless any is allowed).
    fn inside(&self, what: &str, reference: &str, canonical: &Path) -> Result<()> {
        if self.access == Access::Confined && !canonical.starts_with(&self.root) {
            return Err(Error::Outside {
                what: what.into(),
                reference: reference.into(),
                folder: self.root.clone(),
            });
        }
        Ok(())
    }

    /// The bytes of the file `reference` names, at most `limit` of them.
    pub fn read(&self, what: &str, reference: &str, limit: u64) -> Result<Vec<u8>> {
        read_file(what, &self.resolve(what, reference)?, limit)
    }
}

/// [`Error::Missing`] for a missing file, else the I/O error.
fn not_found(e: std::io::Error, what: String, path: &Path, action: &'static str) -> Error {
    match e.kind() {
        std::io::ErrorKind::NotFound => Error::Missing {
            what,
            path: path.into(),
        },
        _ => Error::io(action, path, e),
    }
}

/// Whether `path` is a regular file (not a folder, FIFO, device or socket).
fn regular(what: &str, path: &Path) -> Result<std::fs::Metadata> {
    let meta = std::fs::metadata(path).map_err(|e| not_found(e, what.into(), path, "read"))?;
    if !meta.is_file() || pseudo(path) {
        return Err(Error::NotRegular {
            what: what.into(),
            path: path.into(),
        });
    }
    Ok(meta)
}

/// Whether `path` lies on a kernel's pseudo file system (`/proc`, `/sys`, `/dev`), whose
/// "regular" files are process state, not data.
fn pseudo(path: &Path) -> bool {
    let canonical = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    cfg!(target_os = "linux")
        && ["/proc", "/sys", "/dev"]
            .iter()
            .any(|root| canonical.starts_with(root))
}

/// The bytes of the regular file at `path`, refused before reading when it holds more than
/// `limit`. `what` names the file in errors ("model", "preset").
pub fn read_file(what: &str, path: &Path, limit: u64) -> Result<Vec<u8>> {
    regular(what, path)?;
    let file = open(path).map_err(|e| Error::io("read", path, e))?;
    // Checked again on the open file: the path may have been replaced meanwhile.
    let meta = file.metadata().map_err(|e| Error::io("read", path, e))?;
    if !meta.is_file() {
        return Err(Error::NotRegular {
            what: what.into(),
            path: path.into(),
        });
    }
    let too_large = |size| Error::TooLarge {
        what: what.into(),
        path: path.into(),
        size,
        limit,
    };
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // Files such as those under /proc report a size of 0 and hold more: read one past the
    // limit to tell.
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io("read", path, e))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Opens for reading without blocking: a FIFO put in a file's place cannot stall the tool.
fn open(path: &Path) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    options.open(path)
}

/// Largest image side decoded (16K: beyond what texture pipelines use).
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Decodes a PNG or JPEG (by MIME type, else by its first bytes), refusing before allocation
/// images wider or taller than [`MAX_IMAGE_SIDE`] or needing more than 1 GiB.
pub fn decode_image(bytes: &[u8], mime: Option<&str>) -> Result<image::DynamicImage, String> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes));
    match mime {
        Some("image/png") => reader.set_format(image::ImageFormat::Png),
        Some("image/jpeg") => reader.set_format(image::ImageFormat::Jpeg),
        _ => reader = reader.with_guessed_format().map_err(|e| e.to_string())?,
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(1 << 30);
    reader.limits(limits);
    reader.decode().map_err(|e| e.to_string())
}
