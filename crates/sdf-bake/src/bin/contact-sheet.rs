//! `contact-sheet OUT.png COLUMNS IMAGE...`: lays images out in a grid (for the gallery and
//! the scene reports), each scaled to the first image's size.

use anyhow::{Context, Result, bail};
use image::{RgbImage, imageops};

fn main() {
    if let Err(e) = run() {
        eprintln!("contact-sheet: error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        bail!("usage: contact-sheet OUT.png COLUMNS IMAGE...");
    }
    let cols: u32 = args[1].parse().context("COLUMNS must be a number")?;
    let images: Vec<RgbImage> = args[2..]
        .iter()
        .map(|p| {
            Ok(image::open(p)
                .with_context(|| format!("cannot read {p}"))?
                .to_rgb8())
        })
        .collect::<Result<_>>()?;
    let (w, h) = images[0].dimensions();
    let gap = 8;
    let rows = (images.len() as u32).div_ceil(cols);
    let mut sheet = RgbImage::from_pixel(
        cols * (w + gap) + gap,
        rows * (h + gap) + gap,
        image::Rgb([255, 255, 255]),
    );
    for (i, img) in images.iter().enumerate() {
        let img = if img.dimensions() == (w, h) {
            img.clone()
        } else {
            imageops::resize(img, w, h, imageops::FilterType::Triangle)
        };
        let (c, r) = (i as u32 % cols, i as u32 / cols);
        imageops::replace(
            &mut sheet,
            &img,
            (gap + c * (w + gap)) as i64,
            (gap + r * (h + gap)) as i64,
        );
    }
    sheet
        .save(&args[0])
        .with_context(|| format!("cannot write {}", args[0]))?;
    Ok(())
}
