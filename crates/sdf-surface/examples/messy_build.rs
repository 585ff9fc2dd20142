//! Stage times of whole texture builds on one messy input beside two clean references of the
//! same area and point count: the corpus bench's icosphere, and a torus with about as many
//! triangles as the input (a fine input costs more to refine and label even when clean).
//! For profiling one case; `benches/messy.rs` gives the whole corpus.
//!
//! `cargo run --release -p sdf-surface --example messy_build -- CASE [POINTS] [RUNS] [alone]`, with
//! CASE `torus` or `icosphere` (the corpus' "everything" inputs), such a soup with only some
//! defects (`torus:fins,cracks`, in the names of `sdf_corpus::Defect`, spaces as dashes), or
//! a shared model's name (`ogre`, `beast`, … from `../shared/models`); `alone` leaves out the
//! clean references.

use sdf_corpus::{Defect, Soup};
use sdf_surface::{SurfaceOptions, SurfaceTexture, TriMesh};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let case = args.get(1).map_or("torus", |s| s.as_str());
    let points: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3000);
    let runs: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    let (base, defects) = case.split_once(':').unwrap_or((case, ""));
    let soup = match base {
        "icosphere" | "torus" => {
            let clean = if base == "icosphere" {
                sdf_corpus::soup::icosphere(1.0, 4)
            } else {
                sdf_corpus::soup::torus(1.0, 0.4, 96, 36)
            };
            let spacing = (2.0 * clean.area() / (3f64.sqrt() * points as f64)).sqrt() as f32;
            if defects.is_empty() {
                sdf_corpus::defects::everything(&clean, 11, spacing)
            } else {
                defects.split(',').fold(clean, |s, name| {
                    let Some(&d) = Defect::ALL
                        .iter()
                        .find(|d| d.name().replace(' ', "-") == name)
                    else {
                        eprintln!("no defect {name}");
                        std::process::exit(2);
                    };
                    sdf_corpus::defects::messy(&s, d, 11, spacing)
                })
            }
        }
        name => match sdf_corpus::models::load(name) {
            Some(s) => s,
            None => {
                eprintln!("no model {name} in ../shared/models");
                std::process::exit(2);
            }
        },
    };
    let mesh = mesh_of(&soup);
    let area = mesh.total_area();
    let sphere = {
        let r = (area / (4.0 * std::f64::consts::PI)).sqrt() as f32;
        mesh_of(&sdf_corpus::soup::icosphere(r, 5))
    };
    // R/r = 2.5 as the corpus torus; 2·segments·sides triangles.
    let nt = soup.triangles.len() as f64;
    let sides = ((nt / 5.0).sqrt().round() as u32).max(3);
    let segments = ((nt / (2.0 * sides as f64)).round() as u32).max(3);
    let unit = sdf_corpus::soup::torus(1.0, 0.4, segments, sides);
    let k = (area / unit.area()).sqrt() as f32;
    let torus = mesh_of(&sdf_corpus::soup::torus(k, 0.4 * k, segments, sides));
    let cases = [
        (case, &mesh),
        ("clean icosphere", &sphere),
        ("clean torus, as many triangles", &torus),
    ];
    // `alone` after RUNS: the case without the clean ones (to profile it).
    let alone = args.get(4).is_some_and(|a| a == "alone");
    for &(name, m) in &cases[..if alone { 1 } else { 3 }] {
        for _ in 0..runs {
            time(name, m, points);
        }
    }
}

fn mesh_of(s: &Soup) -> TriMesh {
    TriMesh::new(&s.positions, &s.triangles).expect("welds")
}

fn time(name: &str, mesh: &TriMesh, points: usize) {
    let preset = sdf_core::Preset::builtin("random-binary")
        .and_then(|p| p.spec())
        .expect("built-in preset");
    let options = SurfaceOptions {
        seed: 1,
        points: Some(points),
        spacing: None,
    };
    let start = Instant::now();
    match SurfaceTexture::build(mesh, &preset, &options) {
        Ok(t) => {
            let stages: Vec<String> = t
                .stage_times()
                .iter()
                .map(|(s, d)| format!("{s} {:.0} ms", d.as_secs_f64() * 1e3))
                .collect();
            println!(
                "{name} ({} triangles): {:.0} ms: {}; {} relaxation iterations; {} points; {} refined triangles",
                mesh.triangle_count(),
                start.elapsed().as_secs_f64() * 1e3,
                stages.join(", "),
                t.relaxation().iterations,
                t.graph().points().len(),
                t.graph().stats().refined_triangles,
            );
        }
        Err(e) => println!("{name}: the build fails: {e}"),
    }
}
