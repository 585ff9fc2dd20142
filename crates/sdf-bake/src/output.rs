//! Writing images atomically: every file is written under a temporary name beside its target
//! and renamed into place only when complete, so a failure never leaves a partial file.

use anyhow::{Context, Result, bail};
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes `write` to a temporary file in `path`'s folder, then renames it to `path`.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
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
    write(tmp.as_file_mut()).with_context(|| format!("cannot write {}", path.display()))?;
    tmp.as_file_mut().flush()?;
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
