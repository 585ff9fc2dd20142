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
