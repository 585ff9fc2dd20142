//! Writing images atomically: every file is written under a temporary name beside its target
//! and renamed into place only when complete, so a failure never leaves a partial file.

use anyhow::{Context, Result, bail};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// One file a run will write: the option that names it, its path and the extensions its
/// format allows (lower case, without the dot).
pub struct Planned<'a> {
    pub option: &'a str,
    pub path: PathBuf,
    pub extensions: &'a [&'a str],
}

/// Checks every file a run will write before any work is done, so that a mistake in one path
/// neither wastes the run nor leaves the other outputs written: each must go into an existing,
/// writable folder, must not be a folder itself, must carry its format's extension, and no two
/// may be the same file.
pub fn check_outputs(planned: &[Planned]) -> Result<()> {
    let mut seen: Vec<(PathBuf, &str)> = Vec::new();
    for p in planned {
        let path = &p.path;
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !ext.as_deref().is_some_and(|e| p.extensions.contains(&e)) {
            let list: Vec<String> = p.extensions.iter().map(|e| format!(".{e}")).collect();
            bail!(
                "{} {}: the file name must end in {}",
                p.option,
                path.display(),
                list.join(" or ")
            );
        }
        if path.is_dir() {
            bail!("{} {}: is a folder, not a file", p.option, path.display());
        }
        let dir = folder_of(path);
        if !dir.is_dir() {
            bail!(
                "{} {}: folder {} does not exist",
                p.option,
                path.display(),
                dir.display()
            );
        }
        // Creating (and dropping) a temporary file is the one sure test of writability.
        tempfile::Builder::new()
            .prefix(".sdf-bake-")
            .suffix(".tmp")
            .tempfile_in(dir)
            .with_context(|| format!("{} {}: cannot write there", p.option, path.display()))?;
        let full = std::path::absolute(path).unwrap_or_else(|_| path.clone());
        if let Some((_, other)) = seen.iter().find(|(q, _)| *q == full) {
            bail!(
                "{} and {} would both write {}",
                other,
                p.option,
                path.display()
            );
        }
        seen.push((full, p.option));
    }
    Ok(())
}

/// The folder a file goes into (`.` for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Temporary files being written. An interrupted process runs no destructors, so without
/// this list Ctrl-C during a write would leave `.sdf-bake-*.tmp` files behind.
static IN_FLIGHT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// A temporary file's place in [`IN_FLIGHT`], given up when the write ends either way.
struct InFlight(PathBuf);

impl InFlight {
    fn register(path: &Path) -> InFlight {
        let mut list = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
        list.push(path.to_path_buf());
        InFlight(path.to_path_buf())
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        let mut list = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
        list.retain(|p| *p != self.0);
    }
}

/// On Ctrl-C or SIGTERM: remove the temporary files being written and exit with status 130.
/// Finished outputs are whole (each was renamed into place complete); the target of an
/// interrupted write is left as it was.
pub fn clean_up_on_interrupt() {
    // Failing to install the handler only loses the clean-up, not the run.
    let _ = ctrlc::set_handler(|| {
        // Held until exit, so no write can start a new temporary file meanwhile.
        let list = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
        for p in list.iter() {
            let _ = std::fs::remove_file(p);
        }
        eprintln!("sdf-bake: interrupted");
        std::process::exit(130);
    });
}

/// Writes `write` to a temporary file in `path`'s folder, then renames it to `path`.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> Result<()>,
) -> Result<()> {
    let dir = folder_of(path);
    if !dir.is_dir() {
        bail!(
            "cannot write {}: folder {} does not exist",
            path.display(),
            dir.display()
        );
    }
    let mut tmp = tempfile::Builder::new()
        .prefix(".sdf-bake-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let _registered = InFlight::register(tmp.path());
    write(tmp.as_file_mut()).with_context(|| format!("cannot write {}", path.display()))?;
    tmp.as_file_mut().flush()?;
    // Temporary files are created private (0600); the output should read like any other file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Writes an 8-bit sRGB PNG.
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[[u8; 3]]) -> Result<()> {
    let bytes: &[u8] = rgb.as_flattened();
    write_atomically(path, |file| {
        let encoder = image::codecs::png::PngEncoder::new(BufWriter::new(file));
        image::ImageEncoder::write_image(
            encoder,
            bytes,
            width as u32,
            height as u32,
            image::ExtendedColorType::Rgb8,
        )?;
        Ok(())
    })
}

/// Writes a single-part EXR with the given named float channels (`R`, `G`, `B`, …).
pub fn write_exr(
    path: &Path,
    width: usize,
    height: usize,
    channels: Vec<(&str, Vec<f32>)>,
) -> Result<()> {
    use exr::prelude::*;
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .into_iter()
        .map(|(name, values)| AnyChannel::new(name, FlatSamples::F32(values)))
        .collect();
    let layer = Layer::new(
        (width, height),
        LayerAttributes::named("sdf"),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(smallvec::SmallVec::from_vec(list)),
    );
    let image = Image::from_layer(layer);
    write_atomically(path, |file| {
        image.write().to_buffered(BufWriter::new(file))?;
        Ok(())
    })
}

/// Writes a baked atlas as EXR: linear `R`, `G`, `B`, the signed `field`, `region` and
/// `label` ids (`-1`: none) and the `coverage` mask (1 where a triangle covers the texel, 0 in
/// the dilated gutter). Channels are read straight from the texels, so no copy of the image
/// is made (a 4096² bake stays well under 1 GiB).
pub fn write_exr_texels(
    path: &Path,
    size: usize,
    texels: &[crate::bake::Texel],
    coverage: &[bool],
) -> Result<()> {
    use exr::prelude::*;
    let channels = SpecificChannels::build()
        .with_channel("R")
        .with_channel("G")
        .with_channel("B")
        .with_channel("field")
        .with_channel("region")
        .with_channel("label")
        .with_channel("coverage")
        .with_pixel_fn(|p: Vec2<usize>| {
            let i = p.y() * size + p.x();
            let t = &texels[i];
            (
                t.colour[0],
                t.colour[1],
                t.colour[2],
                t.field,
                t.region,
                t.label,
                if coverage[i] { 1.0f32 } else { 0.0 },
            )
        });
    let layer = Layer::new(
        (size, size),
        LayerAttributes::named("sdf-bake"),
        Encoding::SMALL_LOSSLESS,
        channels,
    );
    let image = Image::from_layer(layer);
    write_atomically(path, |file| {
        image.write().to_buffered(BufWriter::new(file))?;
        Ok(())
    })
}

/// Encodes 8-bit sRGB as PNG bytes (fast compression: baked atlases are large and mostly
/// smooth, and the bake's time budget is tight).
pub fn encode_png(width: usize, height: usize, rgb: &[[u8; 3]]) -> Result<Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let mut out = Vec::new();
    let encoder =
        PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive);
    image::ImageEncoder::write_image(
        encoder,
        rgb.as_flattened(),
        width as u32,
        height as u32,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

/// Writes a triangle mesh with a label and a region per vertex as ASCII PLY (opens in any mesh
/// viewer; colour by the `label` or `region` property).
pub fn write_graph_ply(
    path: &Path,
    positions: &[glam::Vec3],
    labels: &[u32],
    regions: &[u32],
    faces: &[[u32; 3]],
) -> Result<()> {
    write_atomically(path, |file| {
        let mut w = BufWriter::new(file);
        writeln!(
            w,
            "ply\nformat ascii 1.0\ncomment surface graph written by sdf-bake"
        )?;
        writeln!(w, "element vertex {}", positions.len())?;
        writeln!(w, "property float x\nproperty float y\nproperty float z")?;
        writeln!(w, "property uint label\nproperty uint region")?;
        writeln!(
            w,
            "element face {}\nproperty list uchar uint vertex_indices\nend_header",
            faces.len()
        )?;
        for ((p, l), r) in positions.iter().zip(labels).zip(regions) {
            writeln!(w, "{} {} {} {l} {r}", p.x, p.y, p.z)?;
        }
        for f in faces {
            writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
        }
        w.flush()?;
        Ok(())
    })
}
