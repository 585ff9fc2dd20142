//! `cargo bench -p sdf-atlas`: atlas figures and timings on the shared real models.

use glam::Vec3;
use sdf_atlas::{AtlasParams, generate};
use std::path::Path;
use std::time::Instant;

const MODELS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/models");

fn load(path: &Path) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (models, _) = tobj::load_obj(
        path,
        &tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ..Default::default()
        },
    )
    .expect("load obj");
    let (mut pos, mut tris) = (Vec::new(), Vec::new());
    for m in models {
        let base = pos.len() as u32;
        pos.extend(
            m.mesh
                .positions
                .chunks(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        tris.extend(
            m.mesh
                .indices
                .chunks(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    (pos, tris)
}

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
