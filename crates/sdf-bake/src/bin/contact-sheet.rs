//! `contact-sheet OUT.png COLUMNS IMAGE...`: lays images out in a grid (for the gallery and
//! the scene reports), each scaled to the first image's size.

use anyhow::{Context, Result};
use clap::Parser;
use image::{RgbImage, imageops};
use std::path::PathBuf;

/// Lays images out in a grid, each scaled to the first image's size.
#[derive(Parser)]
#[command(name = "contact-sheet", version)]
struct Args {
    /// The sheet to write (.png).
    out: PathBuf,
    /// Images per row.
    #[arg(value_parser = clap::value_parser!(u32).range(1..))]
    columns: u32,
    /// The images, row by row.
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("contact-sheet: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let cols = args.columns;
    let images: Vec<RgbImage> = args
        .images
        .iter()
        .map(|p| {
            let bytes = sdf_io::read_file("image", p, sdf_io::limits::IMAGE)?;
            Ok(sdf_io::decode_image(&bytes, None)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("cannot read {}", p.display()))?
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
    let mut set = sdf_io::OutputSet::new("contact-sheet");
    set.write(&args.out, |w| sheet.write_to(w, image::ImageFormat::Png))?;
    set.commit()?;
    Ok(())
}
