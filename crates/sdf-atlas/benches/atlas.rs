//! `cargo bench -p sdf-atlas`: atlas figures and timings on the shared real models.

use sdf_atlas::{AtlasParams, generate};
use std::path::Path;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{MODELS, load_obj as load};

fn main() {
    let dir = Path::new(MODELS);
    if !dir.is_dir() {
        println!(
            "sdf-atlas bench: {} is missing, nothing to measure",
            dir.display()
        );
        return;
    }
    let params = AtlasParams::default();
    println!(
        "resolution {} padding {}\n{:<8} {:>9} {:>7} {:>12} {:>8} {:>8} {:>9}",
        params.resolution,
        params.padding,
        "model",
        "triangles",
        "charts",
        "utilisation",
        "stretch",
        "L2",
        "time ms"
    );
    for name in ["bunny", "giraffe", "cow"] {
        let (pos, tris) = load(&dir.join(format!("{name}.obj")));
        // One warm-up run (thread pool start, page faults), then the best of three.
        let mut best = f64::INFINITY;
        let mut atlas = generate(&pos, &tris, &params).expect("atlas");
        for _ in 0..3 {
            let t = Instant::now();
            atlas = generate(&pos, &tris, &params).expect("atlas");
            best = best.min(t.elapsed().as_secs_f64() * 1e3);
        }
        println!(
            "{:<8} {:>9} {:>7} {:>12.3} {:>8.3} {:>8.3} {:>9.1}",
            name,
            tris.len(),
            atlas.charts,
            atlas.utilisation,
            atlas.stretch,
            atlas.l2_stretch,
            best
        );
    }
}
