//! The figure of docs/smoothness.md: one patch's relief (its style's height profile) lit
//! by a grazing light, along the thesis's smooth region field `dN` (left) and along its
//! strawman `dM = (dI − dE)/2` (right, eq. 4.2), whose gradient breaks at every contour
//! vertex. The second row zooms in where the two differ most.
//!
//! `cargo run --release -p sdf-core --example smoothness -- docs/smoothness.png [PRESET]`
//!
//! `tests/maps.rs` (`the_region_field_has_no_creases_and_the_strawman_does`) measures the
//! same two reliefs.

use glam::{Vec2, Vec3};
use image::ImageEncoder;
use sdf_core::{BuildOptions, Evaluator, FlatTexture, Preset};
use std::path::PathBuf;

/// Pixels across each half of the figure.
const SIZE: usize = 400;
/// Pixels between the panels.
const GAP: usize = 8;
/// The window, in point spacings.
const SPACINGS: f32 = 24.0;
/// Light: azimuth 30°, elevation 20°.
const LIGHT: Vec3 = Vec3::new(0.8138, 0.4698, 0.3420);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().ok_or("usage: smoothness OUT.png [PRESET]")?);
    let name = args.next().unwrap_or_else(|| "giraffe".into());
    let preset = Preset::builtin(&name)?;
    let spacing = preset.spec()?.spacing();
    let tex = preset.build_flat(&BuildOptions {
        seed: 5,
        tileable: false,
    })?;
    let centre = Vec2::splat(0.5);
    let region = tex.evaluate(centre, Evaluator::Fast).region;
    let normal = |p: Vec2, strawman| {
        // Outside the patch, or deep inside it (the plateau), the relief is flat.
        relief_normal(&tex, region, p, spacing, strawman).unwrap_or(Vec3::Z)
    };
    let extent = SPACINGS * spacing;
    let at = |centre: Vec2, extent: f32, x: usize, y: usize| {
        centre + (Vec2::new(x as f32, (SIZE - 1 - y) as f32) / SIZE as f32 - 0.5) * extent
    };
    // The second row zooms 6× on the strawman's sharpest crease: where its normal turns
    // most between neighbouring pixels.
    let texel = extent / SIZE as f32;
    let mut zoom = (0.0f32, centre);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let p = at(centre, extent, x, y);
            let n = normal(p, true);
            let turn = [Vec2::X, Vec2::Y]
                .map(|d| n.angle_between(normal(p + d * texel, true)))
                .into_iter()
                .fold(0.0, f32::max);
            if turn > zoom.0 {
                zoom = (turn, p);
            }
        }
    }
    let width = 2 * SIZE + GAP;
    let mut rgb = vec![0u8; width * (2 * SIZE + GAP) * 3];
    for (row, (c, e)) in [(centre, extent), (zoom.1, extent / 6.0)]
        .into_iter()
        .enumerate()
    {
        for (half, strawman) in [false, true].into_iter().enumerate() {
            for y in 0..SIZE {
                for x in 0..SIZE {
                    let shade = 0.05 + 0.95 * normal(at(c, e, x, y), strawman).dot(LIGHT).max(0.0);
                    let v = (255.0 * shade.powf(1.0 / 2.2)).round() as u8;
                    let i = ((row * (SIZE + GAP) + y) * width + half * (SIZE + GAP) + x) * 3;
                    rgb[i..i + 3].fill(v);
                }
            }
        }
    }
    let mut set = sdf_io::OutputSet::new("smoothness");
    set.write(&out, |w| {
        image::codecs::png::PngEncoder::new(w).write_image(
            &rgb,
            width as u32,
            (2 * SIZE + GAP) as u32,
            image::ExtendedColorType::Rgb8,
        )
    })?;
    set.commit()?;
    println!("wrote {}", out.display());
    Ok(())
}

/// The normal of the patch's relief at `p`: the height profile of its style (as the height
/// map has it, `depth` = one spacing) along `dN`, or along `dM` for the strawman; central
/// differences. `None` where a contour is more than three spacings away (its field fades
/// with the segments' windows there).
fn relief_normal(
    tex: &FlatTexture,
    region: u32,
    p: Vec2,
    spacing: f32,
    strawman: bool,
) -> Option<Vec3> {
    let t = tex.texture();
    let r = &t.regions().regions()[region as usize];
    let style = &t.styles()[(r.style as usize).min(t.styles().len() - 1)];
    let offset = t.params().offset + style.offset;
    let base = style.material.base(r.label, 0);
    let height = |p: Vec2| {
        let [di, de, dn] = t.region_fields(p, tex.locate(p)?, region)?;
        if di.abs().max(de.abs()) > 3.0 * spacing {
            return None;
        }
        let field = if strawman { 0.5 * (di - de) } else { dn };
        Some(spacing * style.material.values(base, field - offset)[0])
    };
    let e = spacing * 1e-3;
    let dx = (height(p + Vec2::X * e)? - height(p - Vec2::X * e)?) / (2.0 * e);
    let dy = (height(p + Vec2::Y * e)? - height(p - Vec2::Y * e)?) / (2.0 * e);
    Some(Vec3::new(-dx, -dy, 1.0).normalize())
}
