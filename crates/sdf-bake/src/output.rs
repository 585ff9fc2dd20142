//! The formats a bake writes (PNG, EXR, PLY), each into the run's [`OutputSet`]: nothing
//! appears until the whole set is committed.

use anyhow::Result;
use sdf_io::OutputSet;
use std::io::Write;
use std::path::Path;

/// Writes an 8-bit sRGB PNG.
pub fn write_png(
    set: &mut OutputSet,
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[[u8; 3]],
) -> Result<()> {
    let bytes: &[u8] = rgb.as_flattened();
    set.write(path, |file| {
        let encoder = image::codecs::png::PngEncoder::new(file);
        image::ImageEncoder::write_image(
            encoder,
            bytes,
            width as u32,
            height as u32,
            image::ExtendedColorType::Rgb8,
        )
    })?;
    Ok(())
}

/// Writes a single-part EXR with the given named float channels (`R`, `G`, `B`, …).
pub fn write_exr(
    set: &mut OutputSet,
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
    set.write(path, |file| image.write().to_buffered(file))?;
    Ok(())
}

/// Writes a baked atlas as EXR: linear `R`, `G`, `B`, the signed `field` (bounded, see
/// [`sdf_core::Sample::field`]), `region` and `label` ids (`-1`: none), linear `height`
/// (`[0, 1]`), the tangent-space normal `normal.X`, `normal.Y`, `normal.Z` (`[−1, 1]`,
/// `(0, 0, 1)` where no normal map was baked), `roughness`, `metallic`, and the `coverage` mask (1 where a triangle covers the texel, 0 in
/// the dilated gutter). Channels are read straight from the texels, so no copy of the image
/// is made (a 4096² bake stays well under 1 GiB).
pub fn write_exr_texels(
    set: &mut OutputSet,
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
        .with_channel("height")
        .with_channel("normal.X")
        .with_channel("normal.Y")
        .with_channel("normal.Z")
        .with_channel("roughness")
        .with_channel("metallic")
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
                t.height,
                t.normal[0],
                t.normal[1],
                t.normal[2],
                t.roughness,
                t.metallic,
            )
        });
    let layer = Layer::new(
        (size, size),
        LayerAttributes::named("sdf-bake"),
        Encoding::SMALL_LOSSLESS,
        channels,
    );
    let image = Image::from_layer(layer);
    set.write(path, |file| image.write().to_buffered(file))?;
    Ok(())
}

/// Encodes 8-bit sRGB as PNG bytes (fast compression: baked atlases are large and mostly
/// smooth, and the bake's time budget is tight).
pub fn encode_png(width: usize, height: usize, rgb: &[[u8; 3]]) -> Result<Vec<u8>> {
    encode_png_as(
        width,
        height,
        rgb.as_flattened(),
        image::ExtendedColorType::Rgb8,
    )
}

/// PNG bytes of raw samples in `colour` (fast compression, adaptive filter): the one PNG
/// encoder of the bake's in-memory images (base colour, maps).
pub fn encode_png_as(
    width: usize,
    height: usize,
    bytes: &[u8],
    colour: image::ExtendedColorType,
) -> Result<Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let mut out = Vec::new();
    let encoder =
        PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive);
    image::ImageEncoder::write_image(encoder, bytes, width as u32, height as u32, colour)?;
    Ok(out)
}

/// Writes a triangle mesh with a label and a region per vertex as ASCII PLY (opens in any mesh
/// viewer; colour by the `label` or `region` property).
pub fn write_graph_ply(
    set: &mut OutputSet,
    path: &Path,
    positions: &[glam::Vec3],
    labels: &[u32],
    regions: &[u32],
    faces: &[[u32; 3]],
) -> Result<()> {
    set.write(path, |w| -> std::io::Result<()> {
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
        Ok(())
    })?;
    Ok(())
}
