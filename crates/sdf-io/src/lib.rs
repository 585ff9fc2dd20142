//! # sdf-io
//!
//! Files in and out, for every tool of the workspace.
//!
//! - **Reading** ([`Folder`], [`read_file`]): a model, preset or scene file comes from a
//!   stranger, and the files it names (glTF buffers and images, OBJ material libraries and
//!   maps, preset image maps, a scene's model) resolve only to regular files inside its own
//!   folder, after symbolic links are followed, unless the user allows more
//!   ([`Access::Anywhere`]). Every read is bounded: the size is checked before any byte is
//!   read, and special files (FIFOs, devices) are refused, so a hostile file can neither pull
//!   `/etc/passwd` into an output nor make a tool block or allocate without bound.
//! - **Writing** ([`OutputSet`]): a run's outputs are written under temporary names beside
//!   their targets and renamed into place together when all are complete; if anything fails
//!   (or the run is interrupted) the previous files stay as they were and no temporary is
//!   left. New files get the usual permissions (`0666` less the umask).

#![warn(missing_docs)]

mod error;
mod obj;
mod read;
mod write;

pub use error::{Error, Result};
pub use obj::check_obj_indices;
pub use read::{Access, Folder, MAX_IMAGE_SIDE, decode_image, limits, read_file};
pub use write::{OutputSet, Planned, clean_up_on_interrupt, same_file};
