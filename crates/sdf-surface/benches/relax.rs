//! Timing of welding, relaxation, quality and surface graphs on the real models in `../shared/models`.
//!
//! Run with `cargo bench -p sdf-surface --bench relax`.

use std::time::Instant;

use sdf_surface::{
    RelaxParams, Relaxation, SurfaceGraph, SurfacePoint, TriMesh, quality, relax_points,
    test_shapes,
};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{load_obj, models_dir};

/// Relaxation parameters for `count` points, with the seed from `SDF_BENCH_SEED` (default 1);
/// `SDF_BENCH_START=random` turns the coarse start off (the relaxation before 2026-12-25),
/// for a same-build comparison.
fn params(count: usize) -> RelaxParams<'static> {
    let mut params = RelaxParams::with_count(count);
    if std::env::var("SDF_BENCH_START").is_ok_and(|s| s == "random") {
        params.coarse = sdf_surface::CoarseParams::OFF;
    }
    if let Some(seed) = std::env::var("SDF_BENCH_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        params.seed = seed;
    }
    params
}

/// With `SDF_BENCH_CACHE=DIR`, relaxed points are read from (or written to) `DIR`, so that
/// graph experiments skip the relaxation.
fn relax_cached(name: &str, mesh: &TriMesh, count: usize) -> sdf_surface::Result<Relaxation> {
    let Ok(dir) = std::env::var("SDF_BENCH_CACHE") else {
        return relax_points(mesh, &params(count));
    };
    // Named by the model's file name only: a model given by a path (`../../big/bunny4`)
    // must not put its cache beside the model.
    let stem = std::path::Path::new(name)
        .file_name()
        .map_or_else(|| name.into(), |f| f.to_string_lossy());
    let path = std::path::Path::new(&dir).join(format!("{stem}-{count}.txt"));
    if let Ok(text) = std::fs::read_to_string(&path) {
        let points = text
            .lines()
            .map(|l| {
                let v: Vec<&str> = l.split(' ').collect();
                SurfacePoint {
                    triangle: v[0].parse().unwrap(),
                    bary: [1, 2, 3].map(|k| f32::from_bits(v[k].parse().unwrap())),
                }
            })
            .collect();
        return Ok(Relaxation {
            points,
            spacing: 0.0,
            iterations: 0,
            last_movement: 0.0,
            converged: true,
        });
    }
    let r = relax_points(mesh, &params(count))?;
    let text: String = r
        .points
        .iter()
        .map(|p| {
            format!(
                "{} {} {} {}\n",
                p.triangle,
                p.bary[0].to_bits(),
                p.bary[1].to_bits(),
                p.bary[2].to_bits()
            )
        })
        .collect();
    std::fs::write(&path, text).expect("cache written");
    Ok(r)
}

/// CPU seconds of this process so far (all threads; 0 where unknown).
fn cpu_seconds() -> f64 {
    sdf_core::report::process_cpu_time().map_or(0.0, |t| t.as_secs_f64())
}

fn run(name: &str, mesh: &TriMesh, count: usize) -> f64 {
    let cpu = cpu_seconds();
    let start = Instant::now();
    let relaxed = match relax_cached(name, mesh, count) {
        Ok(r) => r,
        Err(e) => {
            println!("  {name}: relaxation failed: {e}");
            return f64::NAN;
        }
    };
    let t_relax = start.elapsed().as_secs_f64();
    let cpu_relax = cpu_seconds() - cpu;
    let start = Instant::now();
    let q = quality(mesh, &relaxed.points);
    let t_quality = start.elapsed().as_secs_f64();
    println!(
        "  {name} {count:>6} points: relax {:>7.3} s (CPU {cpu_relax:.2} s; {} iterations, converged {}, last move {:.4}), quality {:.3} s",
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
    let cpu_graph = cpu_seconds();
    match SurfaceGraph::new(mesh, &relaxed.points) {
        Ok(g) => {
            let t_graph = start.elapsed().as_secs_f64();
            println!(
                "      graph {:.3} s (CPU {:.2} s), relaxation + graph {:.3} s: {}",
                t_graph,
                cpu_seconds() - cpu_graph,
                t_relax + t_graph,
                g.stats()
            );
        }
        Err(e) => println!("      graph failed: {e}"),
    }
    t_relax
}

/// `SDF_BENCH=giraffe_uv:20528,bunny:20528` runs only these models (from `../shared/models`)
/// with these point counts, `SDF_BENCH_REPEAT` times each (default 1); `SDF_BENCH_SEED`
/// picks the seed.
fn selected(list: &str) {
    let repeat: usize = std::env::var("SDF_BENCH_REPEAT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    for item in list.split(',') {
        let (name, count) = item.split_once(':').unwrap_or((item, "20528"));
        let count: usize = count.parse().expect("point count");
        let path = models_dir().join(format!("{name}.obj"));
        let Some((positions, triangles)) = load_obj(&path) else {
            eprintln!("{}: could not load, skipping", path.display());
            continue;
        };
        let mesh = TriMesh::new(&positions, &triangles).expect("model welds");
        println!("{name}: {}", mesh.report());
        for _ in 0..repeat {
            run(name, &mesh, count);
        }
    }
}

fn main() {
    println!("rayon threads: {}", rayon::current_num_threads());
    if let Ok(list) = std::env::var("SDF_BENCH") {
        selected(&list);
        return;
    }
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
