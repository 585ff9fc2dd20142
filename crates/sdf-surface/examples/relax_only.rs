//! Times the relaxation alone (`relax_points`, default parameters) on one OBJ and prints a
//! hash of the relaxed points, so that a change can be checked for the same output and timed
//! on a noisy machine: `cargo run --release -p sdf-surface --example relax_only --
//! MODEL.obj POINTS [RUNS] [--peer POINTS.txt]` prints the best and the median of RUNS
//! (default 5) and the spacing figures (`quality`) of the points. `--peer` adds the same
//! figures for another sampler's points (one `x y z` line each, taken to the closest surface
//! point), as `benches/open3d_peer.py` writes them.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::io::Write;

/// `println!` that ends quietly on a closed pipe (`relax_only … | head`).
macro_rules! out {
    ($($arg:tt)*) => {
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    };
}

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let peer = args.iter().position(|a| a == "--peer").map(|i| {
        let file = args.get(i + 1).cloned().unwrap_or_default();
        args.drain(i..(i + 2).min(args.len()));
        file
    });
    let (Some(path), Some(count)) = (
        args.first(),
        args.get(1).and_then(|c| c.parse::<usize>().ok()),
    ) else {
        eprintln!("usage: relax_only MODEL.obj POINTS [RUNS] [--peer POINTS.txt]");
        std::process::exit(2);
    };
    let runs: usize = args.get(2).and_then(|r| r.parse().ok()).unwrap_or(5).max(1);
    let Some((positions, triangles)) = common::load_obj(std::path::Path::new(path)) else {
        eprintln!("{path}: not found");
        std::process::exit(1);
    };
    let mesh = match sdf_surface::TriMesh::new(&positions, &triangles) {
        Ok(mesh) => mesh,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        }
    };
    let params = sdf_surface::RelaxParams::with_count(count);
    let mut times = Vec::with_capacity(runs);
    let mut hash = 0;
    let mut points = Vec::new();
    for _ in 0..runs {
        let start = std::time::Instant::now();
        let relaxed = match sdf_surface::relax_points(&mesh, &params) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(1);
            }
        };
        times.push(start.elapsed().as_secs_f64());
        let mut h = DefaultHasher::new();
        for p in &relaxed.points {
            (p.triangle, p.bary.map(f32::to_bits)).hash(&mut h);
        }
        hash = h.finish();
        points = relaxed.points;
    }
    times.sort_by(f64::total_cmp);
    out!(
        "{path}: {count} points, relaxation best {:.3} s, median {:.3} s of {runs}; points hash {hash:016x}",
        times[0],
        times[runs / 2]
    );
    report("relaxed", &mesh, &points);
    if let Some(file) = peer {
        let text = std::fs::read_to_string(&file).unwrap_or_else(|e| {
            eprintln!("{file}: {e}");
            std::process::exit(1);
        });
        let locator = sdf_surface::TriangleLocator::new(&mesh);
        let peer: Vec<sdf_surface::SurfacePoint> = text
            .lines()
            .filter_map(|line| {
                let v: Vec<f32> = line
                    .split_whitespace()
                    .filter_map(|x| x.parse().ok())
                    .collect();
                let p = glam::Vec3::new(*v.first()?, *v.get(1)?, *v.get(2)?);
                let (triangle, bary) = locator.closest(&mesh, p)?;
                Some(sdf_surface::SurfacePoint { triangle, bary })
            })
            .collect();
        report(&file, &mesh, &peer);
    }
}

/// Prints the spacing figures of `points`.
fn report(name: &str, mesh: &sdf_surface::TriMesh, points: &[sdf_surface::SurfacePoint]) {
    match sdf_surface::quality(mesh, points) {
        Ok(q) => out!("  {name}: {q}"),
        Err(e) => out!("  {name}: quality failed: {e}"),
    }
}
