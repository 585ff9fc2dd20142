//! What the material maps cost a model bake: the bake stage, the write and the whole run
//! with `--maps basecolor` against the default map set (base colour, normal, roughness,
//! metallic), alternated in one process so that both see the same machine; the fastest of
//! `RUNS` each (the least disturbed on a shared machine), and their ratio.
//!
//! `cargo run --release -p sdf-bake --example maps_cost -- [RUNS] [SIZE] MODEL...`
//! (MODEL a file or `builtin:NAME`; defaults: 3 runs, 2048², `builtin:pebble`).

use sdf_bake::maps::MapSet;
use sdf_bake::pipeline::{self, ModelBake, Silent};
use std::time::Duration;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let number =
        |i: usize, default: usize| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(default);
    let runs = number(0, 3);
    let size = number(1, 2048);
    let mut models: Vec<&str> = args
        .iter()
        .filter(|a| a.parse::<usize>().is_err())
        .map(String::as_str)
        .collect();
    if models.is_empty() {
        models.push("builtin:pebble");
    }
    let dir = tempfile::tempdir()?;
    println!(
        "machine: {} threads, load {}",
        rayon::current_num_threads(),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    println!("{runs} runs each, fastest; giraffe preset, {size}²");
    for model in models {
        let mut best = [[Duration::MAX; 3]; 2];
        for _ in 0..runs {
            for (k, maps) in ["basecolor", MapSet::DEFAULT].into_iter().enumerate() {
                let mut job = ModelBake::new(model, "giraffe");
                job.size = Some(size);
                job.maps = MapSet::parse(maps)?;
                job.output = Some(dir.path().join("out.glb"));
                let report = pipeline::bake_model(&job, &Silent)?;
                let stage = |name: &str| {
                    report
                        .stages
                        .iter()
                        .find(|(n, _)| n == name)
                        .map_or(Duration::ZERO, |s| s.1)
                };
                let times = [
                    // The normal map's tangents are made alongside the surface graph, in
                    // their own stage; counted with the bake, as before.
                    stage("bake") + stage("tangents (alongside)"),
                    stage("write"),
                    Duration::from_secs_f64(report.seconds),
                ];
                for (b, t) in best[k].iter_mut().zip(times) {
                    *b = (*b).min(t);
                }
            }
        }
        let s = |d: Duration| d.as_secs_f64();
        let [base, all] = best;
        println!(
            "{model}: bake {:.2} → {:.2} s ({:.2}×), write {:.2} → {:.2} s, bake + write {:.2}×, total {:.2} → {:.2} s ({:.2}×)",
            s(base[0]),
            s(all[0]),
            s(all[0]) / s(base[0]),
            s(base[1]),
            s(all[1]),
            (s(all[0]) + s(all[1])) / (s(base[0]) + s(base[1])),
            s(base[2]),
            s(all[2]),
            s(all[2]) / s(base[2]),
        );
    }
    Ok(())
}
