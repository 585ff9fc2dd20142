//! A run's outputs: checked before any work, written under temporary names, renamed into
//! place together.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// One file a run will write: the option that names it, its path and the extensions its
/// format allows (lower case, without the dot).
pub struct Planned<'a> {
    /// The option naming the file, for messages (`-o`, `--exr`).
    pub option: &'a str,
    /// The file.
    pub path: PathBuf,
    /// Extensions the format allows.
    pub extensions: &'a [&'a str],
}

/// Temporary files and backups being handled. An interrupted process runs no destructors, so
/// without this list Ctrl-C would leave them behind. [`OutputSet::commit`] holds the lock
/// while it renames, so an interrupt waits until the set is whole (new or old).
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn in_flight() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// On Ctrl-C or SIGTERM: remove the temporary files of every unfinished [`OutputSet`] and exit
/// with status 130. `tool` names the program in the message.
pub fn clean_up_on_interrupt(tool: &'static str) {
    // Failing to install the handler only loses the clean-up, not the run.
    let _ = ctrlc::set_handler(move || {
        // Held until exit, so no write can start a new temporary file meanwhile.
        let list = in_flight();
        for p in list.iter() {
            let _ = std::fs::remove_file(p);
        }
        eprintln!("{tool}: interrupted");
        std::process::exit(130);
    });
}

/// The files one run writes. Each is written under a temporary name beside its target;
/// [`OutputSet::commit`] renames them all into place. Dropping an uncommitted set removes its
/// temporaries and leaves the targets as they were.
pub struct OutputSet {
    tool: &'static str,
    staged: Vec<(PathBuf, tempfile::TempPath)>,
    swept: Vec<PathBuf>,
}

impl OutputSet {
    /// An empty set for the program `tool` (its temporaries are `.TOOL-PID-XXXXXX.tmp`).
    pub fn new(tool: &'static str) -> OutputSet {
        OutputSet {
            tool,
            staged: Vec::new(),
            swept: Vec::new(),
        }
    }

    /// Checks every file a run will write before any work is done, so that a mistake in one
    /// path neither wastes the run nor loses a file: each must go into an existing, writable
    /// folder, must not be a folder, must carry its format's extension, must not be one of
    /// `inputs`, and no two may be the same file (compared after resolving links and `..`).
    pub fn check(planned: &[Planned], inputs: &[&Path]) -> Result<()> {
        let mut seen: Vec<(&Path, &str)> = Vec::new();
        for p in planned {
            let path = &p.path;
            let ext = path
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            let fail = |why: String| {
                Err(Error::Output(format!(
                    "{} {}: {why}",
                    p.option,
                    path.display()
                )))
            };
            if !ext.as_deref().is_some_and(|e| p.extensions.contains(&e)) {
                let list: Vec<String> = p.extensions.iter().map(|e| format!(".{e}")).collect();
                return fail(format!("the file name must end in {}", list.join(" or ")));
            }
            if path.is_dir() {
                return fail("is a folder, not a file".into());
            }
            let dir = folder_of(path);
            if !dir.is_dir() {
                return fail(format!("folder {} does not exist", dir.display()));
            }
            // Creating (and dropping) a temporary file is the one sure test of writability.
            if let Err(e) = tempfile::Builder::new()
                .prefix(".sdf-check-")
                .suffix(".tmp")
                .tempfile_in(dir)
            {
                return fail(format!("cannot write there ({e})"));
            }
            if let Some((_, other)) = seen.iter().find(|(q, _)| same_file(path, q)) {
                return Err(Error::Output(format!(
                    "{other} and {} would both write {}",
                    p.option,
                    path.display()
                )));
            }
            seen.push((path, p.option));
        }
        OutputSet::refuse_inputs(planned, inputs)
    }

    /// Refuses a planned output that is one of `inputs` (part of [`OutputSet::check`], and on
    /// its own for the inputs a load turns out to read: a `.gltf`'s buffers and images).
    pub fn refuse_inputs(planned: &[Planned], inputs: &[&Path]) -> Result<()> {
        for p in planned {
            if let Some(input) = inputs.iter().find(|i| same_file(&p.path, i)) {
                return Err(Error::Output(format!(
                    "{} {}: is the input {}; write the result to another file",
                    p.option,
                    p.path.display(),
                    input.display()
                )));
            }
        }
        Ok(())
    }

    /// Writes `path`'s contents under a temporary name beside it. The target itself is
    /// untouched until [`OutputSet::commit`].
    pub fn write<E>(
        &mut self,
        path: &Path,
        write: impl FnOnce(&mut BufWriter<File>) -> std::result::Result<(), E>,
    ) -> Result<()>
    where
        E: Into<Box<dyn std::error::Error + Send + Sync>>,
    {
        if self.staged.iter().any(|(t, _)| same_file(t, path)) {
            return Err(Error::Output(format!(
                "{} is written twice",
                path.display()
            )));
        }
        let dir = folder_of(path);
        if !dir.is_dir() {
            return Err(Error::Output(format!(
                "cannot write {}: folder {} does not exist",
                path.display(),
                dir.display()
            )));
        }
        self.sweep(dir);
        let tmp = self
            .temporary(dir, "tmp")
            .map_err(|e| Error::io("write", path, e))?;
        let mut registered = Registered::new(tmp.path());
        let (file, tmp) = tmp.into_parts();
        let mut out = BufWriter::new(file);
        write(&mut out).map_err(|e| Error::Encode {
            path: path.into(),
            source: e.into(),
        })?;
        out.flush().map_err(|e| Error::io("write", path, e))?;
        drop(out);
        self.staged.push((path.to_path_buf(), tmp));
        registered.keep();
        Ok(())
    }

    /// How many files are staged.
    pub fn len(&self) -> usize {
        self.staged.len()
    }

    /// Whether nothing is staged.
    pub fn is_empty(&self) -> bool {
        self.staged.is_empty()
    }

    /// Renames every staged file into place. Existing targets are first moved aside and put
    /// back if any rename fails, so either every target is new or every target is as before.
    pub fn commit(mut self) -> Result<()> {
        let mut list = in_flight();
        let staged = std::mem::take(&mut self.staged);
        let mut backups = Vec::new();
        let result = self.place(&staged, &mut backups, &mut list);
        for (_, backup) in &backups {
            let _ = std::fs::remove_file(backup);
        }
        list.retain(|p| {
            !staged
                .iter()
                .any(|(_, t)| p.as_path() == t.as_ref() as &Path)
                && !backups.iter().any(|(_, b)| b == p)
        });
        if result.is_ok() {
            for (_, tmp) in staged {
                // Renamed away: nothing for the guard to remove.
                let _ = tmp.keep();
            }
        }
        result
    }

    /// [`OutputSet::commit`]'s renames; on failure every target is back as it was, and
    /// `backups` lists the moved-aside files either way (for their removal).
    fn place(
        &self,
        staged: &[(PathBuf, tempfile::TempPath)],
        backups: &mut Vec<(PathBuf, PathBuf)>,
        list: &mut Vec<PathBuf>,
    ) -> Result<()> {
        let restore = |backups: &mut Vec<(PathBuf, PathBuf)>| {
            for (target, backup) in backups.drain(..).rev() {
                let _ = std::fs::rename(&backup, &target);
            }
        };
        for (target, _) in staged {
            if std::fs::symlink_metadata(target).is_err() {
                continue;
            }
            // A kept placeholder name, which the rename replaces (and which goes if it fails).
            let moved = self
                .temporary(folder_of(target), "old")
                .and_then(|t| t.into_temp_path().keep().map_err(|e| e.error))
                .and_then(|b| match std::fs::rename(target, &b) {
                    Ok(()) => Ok(b),
                    Err(e) => {
                        let _ = std::fs::remove_file(&b);
                        Err(e)
                    }
                });
            match moved {
                Ok(b) => {
                    list.push(b.clone());
                    backups.push((target.clone(), b));
                }
                Err(e) => {
                    restore(backups);
                    return Err(Error::io("write", target, e));
                }
            }
        }
        let mut placed: Vec<&Path> = Vec::new();
        for (target, tmp) in staged {
            if let Err(e) = std::fs::rename(tmp, target) {
                for p in &placed {
                    let _ = std::fs::remove_file(p);
                }
                restore(backups);
                return Err(Error::io("write", target, e));
            }
            placed.push(target);
        }
        Ok(())
    }

    fn temporary(&self, dir: &Path, suffix: &str) -> std::io::Result<tempfile::NamedTempFile> {
        let prefix = format!(".{}-{}-", self.tool, std::process::id());
        let suffix = format!(".{suffix}");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(&suffix);
        // Outputs read like any other new file: 0666 less the umask (temporaries default to 0600).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        builder.tempfile_in(dir)
    }

    /// Removes the temporaries that killed runs (SIGKILL, the OOM killer) left in `dir`: those
    /// of processes that no longer run.
    fn sweep(&mut self, dir: &Path) {
        if self.swept.iter().any(|d| d == dir) {
            return;
        }
        self.swept.push(dir.to_path_buf());
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(pid) = name.to_str().and_then(stale_owner) else {
                continue;
            };
            if !running(pid) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        let mut list = in_flight();
        let gone: Vec<&Path> = self.staged.iter().map(|(_, t)| t.as_ref()).collect();
        list.retain(|p| !gone.contains(&p.as_path()));
        // The `TempPath`s remove the files as they drop.
    }
}

/// A temporary's place in [`IN_FLIGHT`], given up on drop unless kept.
struct Registered(Option<PathBuf>);

impl Registered {
    fn new(path: &Path) -> Registered {
        in_flight().push(path.to_path_buf());
        Registered(Some(path.to_path_buf()))
    }
    fn keep(&mut self) {
        self.0 = None;
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            in_flight().retain(|q| *q != p);
        }
    }
}

/// The process id in a temporary's name `.sdf-TOOL-PID-XXXXXX.tmp` (none for other files).
fn stale_owner(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(".sdf-")?.strip_suffix(".tmp")?;
    let mut parts = rest.rsplitn(3, '-');
    let _random = parts.next()?;
    let pid = parts.next()?.parse().ok()?;
    parts.next()?;
    Some(pid)
}

/// Whether process `pid` is running (when unknown: yes, so nothing is removed).
fn running(pid: u32) -> bool {
    #[cfg(unix)]
    {
        if pid == std::process::id() {
            return true;
        }
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return true;
        };
        // SAFETY: kill with signal 0 only checks whether the process exists; it sends nothing.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// The folder a file goes into (`.` for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Whether `a` and `b` name the same file: the same inode where both exist, otherwise the
/// same canonical folder and name.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
        use std::os::unix::fs::MetadataExt;
        return (ma.dev(), ma.ino()) == (mb.dev(), mb.ino());
    }
    identity(a) == identity(b)
}

/// A path's canonical form, for a file that may not exist yet.
fn identity(path: &Path) -> PathBuf {
    if let Ok(c) = path.canonicalize() {
        return c;
    }
    let dir = folder_of(path);
    let dir = dir
        .canonicalize()
        .or_else(|_| std::path::absolute(dir))
        .unwrap_or_else(|_| dir.to_path_buf());
    match path.file_name() {
        Some(name) => dir.join(name),
        None => dir,
    }
}
