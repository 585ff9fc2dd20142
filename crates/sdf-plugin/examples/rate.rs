//! Evaluation rate of the C ABI, one thread: by position and by triangle, one call per
//! point and in bulk, on a texture baked for the measurement (icosphere of 20 480
//! triangles, giraffe, 10 000 points). Figures for docs/PERF.md:
//! `cargo run --release -p sdf-plugin --example rate`.

use sdf_plugin::*;
use sdf_surface::{SurfaceOptions, SurfaceTexture, test_shapes};
use std::ffi::CString;
use std::time::Instant;

fn main() {
    let raw = test_shapes::icosphere(1.0, 5);
    let preset = sdf_core::Preset::builtin("giraffe").unwrap();
    let options = SurfaceOptions {
        seed: 1,
        points: Some(10_000),
        spacing: None,
    };
    let texture =
        SurfaceTexture::build(&raw.weld().unwrap(), &preset.spec().unwrap(), &options).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("ball.sdfstate");
    std::fs::write(&state, texture.state(&preset).to_bytes()).unwrap();
    let path = CString::new(state.to_str().unwrap()).unwrap();
    let positions: Vec<f32> = raw.positions.iter().flat_map(|p| p.to_array()).collect();
    let indices: Vec<u32> = raw.triangles.iter().flatten().copied().collect();

    // Queries as a renderer's hits come: random triangles, random barycentrics.
    let n = 200_000;
    let mut state_rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state_rng ^= state_rng << 13;
        state_rng ^= state_rng >> 7;
        state_rng ^= state_rng << 17;
        (state_rng >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut tris = Vec::with_capacity(n);
    let mut bary = Vec::with_capacity(2 * n);
    let mut points = Vec::with_capacity(3 * n);
    for _ in 0..n {
        let t = ((next() * raw.triangles.len() as f32) as usize).min(raw.triangles.len() - 1);
        let (r1, r2) = (next().sqrt(), next());
        let (b1, b2) = (r1 * (1.0 - r2), r1 * r2);
        let [a, b, c] = raw.triangles[t].map(|i| raw.positions[i as usize]);
        points.extend((a * (1.0 - b1 - b2) + b * b1 + c * b2).to_array());
        tris.push(t as u32);
        bary.extend([b1, b2]);
    }
    let mut out = vec![SdfSample::default(); n];
    // SAFETY: arrays of the sizes passed; freed at the end.
    unsafe {
        let texture = sdf_texture_load(path.as_ptr());
        assert!(!texture.is_null());
        let mesh = sdf_mesh_new(
            texture,
            positions.as_ptr(),
            raw.positions.len(),
            indices.as_ptr(),
            raw.triangles.len(),
        );
        assert!(!mesh.is_null());
        let rate = |name: &str, f: &mut dyn FnMut()| {
            let mut best = f64::INFINITY;
            for _ in 0..5 {
                let t = Instant::now();
                f();
                best = best.min(t.elapsed().as_secs_f64());
            }
            println!("{name:<40} {:>6.2} M points/s", n as f64 / best / 1e6);
        };
        rate("sdf_texture_evaluate, one call a point", &mut || {
            for (p, o) in points.chunks_exact(3).zip(out.iter_mut()) {
                sdf_texture_evaluate(texture, p.as_ptr(), o);
            }
        });
        rate("sdf_texture_evaluate_many", &mut || {
            sdf_texture_evaluate_many(
                texture,
                n,
                points.as_ptr(),
                out.as_mut_ptr(),
                std::ptr::null_mut(),
            );
        });
        rate("sdf_mesh_evaluate, one call a point", &mut || {
            for ((&t, b), o) in tris.iter().zip(bary.chunks_exact(2)).zip(out.iter_mut()) {
                sdf_mesh_evaluate(mesh, t, b[0], b[1], o);
            }
        });
        rate("sdf_mesh_evaluate_many", &mut || {
            sdf_mesh_evaluate_many(
                mesh,
                n,
                tris.as_ptr(),
                bary.as_ptr(),
                out.as_mut_ptr(),
                std::ptr::null_mut(),
            );
        });
        sdf_mesh_free(mesh);
        sdf_texture_free(texture);
    }
}
