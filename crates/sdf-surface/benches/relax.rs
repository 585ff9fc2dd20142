//! Timing of welding, relaxation, quality and surface graphs on the real models in `../shared/models`.
//!
//! Run with `cargo bench -p sdf-surface --bench relax`.

use std::time::Instant;

use sdf_surface::{RelaxParams, SurfaceGraph, TriMesh, quality, relax_points, test_shapes};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{load_obj, models_dir};

fn run(name: &str, mesh: &TriMesh, count: usize) -> f64 {
    let start = Instant::now();
    let relaxed = match relax_points(mesh, &RelaxParams::with_count(count)) {
        Ok(r) => r,
        Err(e) => {
            println!("  {name}: relaxation failed: {e}");
            return f64::NAN;
        }
    };
    let t_relax = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let q = quality(mesh, &relaxed.points);
    let t_quality = start.elapsed().as_secs_f64();
    println!(
        "  {name} {count:>6} points: relax {:>7.3} s ({} iterations, converged {}, last move {:.4}), quality {:.3} s",
        t_relax, relaxed.iterations, relaxed.converged, relaxed.last_movement, t_quality
    );
    match q {
        Ok(q) => println!(
            "      {q}  [{}]",
            if q.meets_targets() {
                "targets met"
            } else {
                "TARGETS MISSED"
            }
        ),
        Err(e) => println!("      quality failed: {e}"),
    }
    let start = Instant::now();
    match SurfaceGraph::new(mesh, &relaxed.points) {
        Ok(g) => {
            let t_graph = start.elapsed().as_secs_f64();
            println!(
                "      graph {:.3} s, relaxation + graph {:.3} s: {}",
                t_graph,
                t_relax + t_graph,
                g.stats()
            );
        }
        Err(e) => println!("      graph failed: {e}"),
    }
    t_relax
}

fn main() {
    println!("rayon threads: {}", rayon::current_num_threads());
    println!("synthetic shapes:");
    for (name, raw) in [
        ("icosphere", test_shapes::icosphere(1.0, 5)),
        ("torus", test_shapes::torus(1.0, 0.35, 160, 60)),
    ] {
        let mesh = raw.weld().expect("synthetic shape welds");
        run(name, &mesh, 5000);
    }

    let dir = models_dir();
    if !dir.is_dir() {
        eprintln!("models folder ../shared/models not found: skipping");
        return;
    }
    let mut meshes = Vec::new();
    for (name, count) in [("bunny", 20_000), ("spot", 5_000), ("giraffe", 5_000)] {
        let path = dir.join(format!("{name}.obj"));
        let Some((positions, triangles)) = load_obj(&path) else {
            eprintln!("{}: could not load, skipping", path.display());
            continue;
        };
        let start = Instant::now();
        let mesh = match TriMesh::new(&positions, &triangles) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{name}: {e}");
                continue;
            }
        };
        println!(
            "{name}: weld {:.4} s: {}",
            start.elapsed().as_secs_f64(),
            mesh.report()
        );
        run(name, &mesh, count);
        meshes.push((name, mesh));
    }
    if let Some((_, bunny)) = meshes.iter().find(|(n, _)| *n == "bunny") {
        println!("relaxation time against point count (bunny):");
        println!("  {:>7} | {:>9}", "points", "seconds");
        for count in [1_000, 5_000, 20_000] {
            let start = Instant::now();
            let r = relax_points(bunny, &RelaxParams::with_count(count)).expect("relaxes");
            println!(
                "  {count:>7} | {:>9.3}  ({} iterations)",
                start.elapsed().as_secs_f64(),
                r.iterations
            );
        }
    }
}
