//! Ray throughput on the Stanford bunny: BVH build time, primary (coherent) and diffuse
//! (incoherent, cosine-sampled bounce) closest-hit rays per second on 1 and 2 threads.
//!
//! `cargo bench -p sdf-view --bench throughput`

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use rayon::prelude::*;
use sdf_core::report::process_cpu_time;
use sdf_view::Ray;
use sdf_view::{Camera, LoadOptions, Model, Sampler, Scene};
use sdf_view::{Frame, sample_cosine_hemisphere};

fn trace_all(scene: &Scene, rays: &[Ray]) -> usize {
    rays.par_chunks(1024)
        .map(|c| c.iter().filter(|r| scene.intersect(r).is_some()).count())
        .sum()
}

/// (wall-clock rays/s, rays per CPU-second), each over 4 passes of `rays`, best of 3.
fn rays_per_second(scene: &Scene, rays: &[Ray], threads: usize) -> (f64, Option<f64>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let passes = 4;
    let mut best = Duration::MAX;
    let mut best_cpu: Option<Duration> = None;
    for _ in 0..3 {
        let c = process_cpu_time();
        let t = Instant::now();
        for _ in 0..passes {
            black_box(pool.install(|| trace_all(scene, rays)));
        }
        best = best.min(t.elapsed());
        if let (Some(c0), Some(c1)) = (c, process_cpu_time()) {
            let d = c1.saturating_sub(c0).max(Duration::from_millis(10));
            best_cpu = Some(best_cpu.map_or(d, |b| b.min(d)));
        }
    }
    let n = (rays.len() * passes) as f64;
    (
        n / best.as_secs_f64(),
        best_cpu.map(|c| n / c.as_secs_f64()),
    )
}

fn main() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/models/bunny.obj");
    if !path.exists() {
        println!(
            "SKIPPED: {} not found (shared models absent)",
            path.display()
        );
        return;
    }
    let model = Model::load(&path, &LoadOptions::default()).expect("bunny");
    println!("bunny: {} triangles", model.triangles.len());

    for (name, params) in [
        ("fast", obvhs::BvhBuildParams::fast_build()),
        ("medium", obvhs::BvhBuildParams::medium_build()),
    ] {
        let mut times: Vec<f64> = (0..5)
            .map(|_| {
                Scene::with_params(model.clone(), params)
                    .build_time
                    .as_secs_f64()
                    * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!(
            "BVH build ({name} preset, 1 thread): median {:.1} ms",
            times[2]
        );
    }
    // Scene::new's preset (medium).
    let scene = Scene::new(model);
    let (w, h) = (512u32, 512u32);
    let cam = Camera::framed(&scene.bounds, 35.0, 20.0, 40.0, w, h).unwrap();
    let mut primary = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            primary.push(cam.generate_ray(x as f32 + 0.5, y as f32 + 0.5));
        }
    }
    // Bounce rays from every primary hit, cosine-distributed: incoherent by construction.
    let mut sampler = Sampler::new(1);
    let mut diffuse = Vec::new();
    for pass in 0..4u64 {
        for (i, r) in primary.iter().enumerate() {
            if let Some(hit) = scene.intersect(r) {
                let si = scene.interaction(r, &hit);
                sampler.start_pixel_sample(i as u64, pass);
                let d = Frame::new(si.n).to_world(sample_cosine_hemisphere(sampler.get_2d()));
                diffuse.push(Scene::spawn_ray(&si, d.normalize()));
            }
        }
    }
    let hits = trace_all(&scene, &diffuse);
    println!(
        "{} primary rays ({:.0}% hit), {} diffuse rays ({:.0}% hit again)",
        primary.len(),
        100.0 * trace_all(&scene, &primary) as f64 / primary.len() as f64,
        diffuse.len(),
        100.0 * hits as f64 / diffuse.len() as f64
    );
    for threads in [1, 2] {
        let (p, pc) = rays_per_second(&scene, &primary, threads);
        let (d, dc) = rays_per_second(&scene, &diffuse, threads);
        let cpu = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:.2}", v / 1e6));
        println!(
            "{threads} thread(s): primary {:.2} M rays/s, diffuse {:.2} M rays/s wall-clock; \
             per CPU-second: primary {} M, diffuse {} M",
            p / 1e6,
            d / 1e6,
            cpu(pc),
            cpu(dc)
        );
    }
    if let Ok(l) = std::fs::read_to_string("/proc/loadavg") {
        println!("load average during the run: {}", l.trim());
    }
}
