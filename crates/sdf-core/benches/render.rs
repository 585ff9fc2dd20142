//! Rendering benchmark: prints figures for docs/PERF.md.
//!
//! `cargo bench -p sdf-core --bench render` runs every case; `-- table61`, `-- giraffe`,
//! `-- scaling` pick one. The naive reference evaluator runs in the same process for ratios.

use sdf_core::{BuildOptions, Evaluator, FlatTexture, Preset, Stages};
use std::time::{Duration, Instant};

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn preset(name: &str, sets: &[(&str, &str)]) -> Preset {
    let mut p = Preset::builtin(name).expect("built-in preset");
    for (k, v) in sets {
        p.set(k, v).expect("valid override");
    }
    p
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

/// Medians over `runs` runs of build + fast render, each taken separately (so the total's
/// median need not be the sum of the others), with the last run's stages and texture.
struct Timed {
    total: Duration,
    build: Duration,
    render: Duration,
    stages: Stages,
    last_render: Duration,
    tex: FlatTexture,
}

fn time_total(p: &Preset, opts: &BuildOptions, size: usize, runs: usize) -> Timed {
    let (mut totals, mut builds, mut renders) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..runs {
        let t0 = Instant::now();
        let mut stages = Stages::default();
        let tex = p.build_flat_timed(opts, &mut stages).unwrap();
        let t1 = Instant::now();
        let px = tex.render(size, size, Evaluator::Fast, None, |s| s.colour[0]);
        std::hint::black_box(&px);
        let render = t1.elapsed();
        totals.push(t0.elapsed());
        builds.push(t1 - t0);
        renders.push(render);
        last = Some((stages, render, tex));
    }
    let (stages, last_render, tex) = last.unwrap();
    Timed {
        total: median(totals),
        build: median(builds),
        render: median(renders),
        stages,
        last_render,
        tex,
    }
}

fn print_stages(stages: &Stages, render: Duration, tex: &FlatTexture) {
    let t = tex.texture();
    let (contours, index) = t.regions().build_time();
    let (entries, refs) = t.regions().index_size();
    let parts: Vec<String> = stages
        .0
        .iter()
        .map(|(n, d)| format!("{n} {:.2}", ms(*d)))
        .collect();
    println!(
        "  last run's stages (ms): {}, render {:.2}   [contours {:.2}, face index {:.2}]",
        parts.join(", "),
        ms(render),
        ms(contours),
        ms(index)
    );
    println!(
        "  points {}, faces {}, regions {}, primitives {}, face entries {} ({:.2}/face), prims/face {:.1}",
        t.mesh().num_vertices(),
        t.mesh().num_faces(),
        t.regions().regions().len(),
        t.regions().primitives().len(),
        entries,
        entries as f64 / t.mesh().num_faces() as f64,
        refs as f64 / t.mesh().num_faces() as f64
    );
}

fn table61() {
    println!("## Table 6.1 case: 400x400, d = 0.025, random binary, r = d/4");
    for d in ["0.025", "0.05", "0.1"] {
        let r = format!("{}", d.parse::<f32>().unwrap() / 4.0);
        let p = preset(
            "random-binary",
            &[("points.spacing", d), ("field.blend", &r)],
        );
        let opts = BuildOptions {
            seed: 1,
            tileable: false,
        };
        let t = time_total(&p, &opts, 400, 15);
        let naive = median(
            (0..3)
                .map(|_| {
                    let t0 = Instant::now();
                    let px = t
                        .tex
                        .render(400, 400, Evaluator::Naive, None, |s| s.colour[0]);
                    std::hint::black_box(&px);
                    t0.elapsed()
                })
                .collect(),
        );
        let ratio = |a: Duration, b: Duration| a.as_secs_f64() / b.as_secs_f64();
        println!("d = {d}:");
        println!(
            "  fast whole texture (points + mesh + labels + regions + render) {:.2} ms, of which build {:.2} ms and render {:.2} ms (medians of 15)",
            ms(t.total),
            ms(t.build),
            ms(t.render)
        );
        println!("  naive render alone {:.1} ms (median of 3)", ms(naive));
        println!(
            "  evaluator ratio = naive render / fast render = {:.1}x",
            ratio(naive, t.render)
        );
        println!(
            "  whole-texture ratio = (build + naive render) / fast whole texture = {:.1}x",
            ratio(t.build + naive, t.total)
        );
        print_stages(&t.stages, t.last_render, &t.tex);
    }
}

fn giraffe() {
    println!("## 4096x4096 tileable giraffe");
    let p = preset("giraffe", &[]);
    let opts = BuildOptions {
        seed: 1,
        tileable: true,
    };
    let t = time_total(&p, &opts, 4096, 3);
    println!("total {:.1} ms (median of 3)", ms(t.total));
    print_stages(&t.stages, t.last_render, &t.tex);
}

fn scaling() {
    println!("## Scaling: random binary, r = d/4");
    println!("| d | points | pixels | build ms | render ms | ns/pixel |");
    println!("|---|---|---|---|---|---|");
    for d in [0.05f32, 0.025, 0.0125, 0.00625] {
        for size in [256usize, 512, 1024, 2048] {
            let p = preset(
                "random-binary",
                &[
                    ("points.spacing", &d.to_string()),
                    ("field.blend", &(d / 4.0).to_string()),
                ],
            );
            let opts = BuildOptions {
                seed: 1,
                tileable: false,
            };
            let t0 = Instant::now();
            let tex = p.build_flat(&opts).unwrap();
            let build = t0.elapsed();
            let t1 = Instant::now();
            let px = tex.render(size, size, Evaluator::Fast, None, |s| s.colour[0]);
            std::hint::black_box(&px);
            let render = t1.elapsed();
            println!(
                "| {d} | {} | {}² | {:.1} | {:.1} | {:.0} |",
                tex.texture().mesh().num_vertices(),
                size,
                ms(build),
                ms(render),
                render.as_nanos() as f64 / (size * size) as f64
            );
        }
    }
}

fn main() {
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let want = |name: &str| which.is_empty() || which.iter().any(|w| w == name);
    println!(
        "threads: {} (set RAYON_NUM_THREADS to change)",
        rayon::current_num_threads()
    );
    if want("table61") {
        table61();
    }
    if want("giraffe") {
        giraffe();
    }
    if want("scaling") {
        scaling();
    }
    if which.iter().any(|w| w == "explore") {
        explore();
    }
}

/// Agreement of fast and naive evaluators: same-label fraction and, near the zero set,
/// the dN difference as a fraction of the spacing d.
#[allow(dead_code)]
pub fn agreement(p: &Preset, d: f32, size: usize) -> (f64, f64, f64) {
    let tex = p
        .build_flat(&BuildOptions {
            seed: 1,
            tileable: false,
        })
        .unwrap();
    let fast = tex.render(size, size, Evaluator::Fast, None, |s| *s);
    let naive = tex.render(size, size, Evaluator::Naive, None, |s| *s);
    let same = fast
        .iter()
        .zip(&naive)
        .filter(|(a, b)| a.label == b.label)
        .count() as f64
        / fast.len() as f64;
    let mut worst = 0.0f64;
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for (a, b) in fast.iter().zip(&naive) {
        if a.region == b.region && a.field.abs() < 0.25 * d {
            let e = ((a.field - b.field).abs() / d) as f64;
            worst = worst.max(e);
            sum += e;
            n += 1;
        }
    }
    (same, worst, sum / n.max(1) as f64)
}

fn explore() {
    println!(
        "| m | window | render ms | refs/entry | same label | worst dN err/d | mean dN err/d |"
    );
    for m in ["4", "8"] {
        for w in ["1.0", "1.1", "1.25", "1.5"] {
            let p = preset("random-binary", &[("field.m", m), ("field.window", w)]);
            let opts = BuildOptions {
                seed: 1,
                tileable: false,
            };
            let t = time_total(&p, &opts, 400, 3);
            let (entries, refs) = t.tex.texture().regions().index_size();
            let (same, worst, mean) = agreement(&p, 0.025, 200);
            println!(
                "| {m} | {w} | {:.1} | {:.1} | {:.5} | {:.4} | {:.5} |",
                ms(t.render),
                refs as f64 / entries as f64,
                same,
                worst,
                mean
            );
        }
    }
}
