//! Bit-identity check for evaluator changes: hashes every `Sample` field (colour, field,
//! region, label, weight bits) of ten built-in presets, flat and tileable: fast renders at
//! 200² and 37×23, a naive 64² render, 997 random-access `evaluate` points (200 naive), and
//! the texture lifted onto a tilted plane in 3D through `sample_many` (1 to 300 points per
//! call, fast; some naive). Run before and after a change and compare the output:
//! `cargo run --release -p sdf-core --example bitcheck [PRESET…]`.
use glam::{Vec2, Vec3};
use sdf_core::{BuildOptions, Evaluator, Mesh, Preset, Sample, Texture};
use std::hash::Hasher;

fn put(h: &mut impl Hasher, s: &Sample) {
    for c in s.colour {
        h.write_u32(c.to_bits());
    }
    h.write_u32(s.field.to_bits());
    h.write_u32(s.region);
    h.write_u32(s.label);
    h.write_u32(s.weight.to_bits());
}

fn main() {
    let names = [
        "random-binary",
        "giraffe",
        "spots",
        "maze",
        "smooth-voronoi",
        "density-spots",
        "ring-boundary",
        "smooth-stripes",
        "outlined-spots",
        "offset-grow",
    ];
    let only: Vec<String> = std::env::args().skip(1).collect();
    let mut all = std::collections::hash_map::DefaultHasher::new();
    for name in names {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        let p = Preset::builtin(name).unwrap();
        for tileable in [false, true] {
            let tex = p.build_flat(&BuildOptions { seed: 3, tileable }).unwrap();
            let mut h = std::collections::hash_map::DefaultHasher::new();
            for (w, hh) in [(200, 200), (37, 23)] {
                for s in tex.render(w, hh, Evaluator::Fast, None, |s| *s) {
                    put(&mut h, &s);
                }
            }
            for s in tex.render(64, 64, Evaluator::Naive, None, |s| *s) {
                put(&mut h, &s);
            }
            let mut state = 0x1234_5678_9abc_def0u64 ^ tileable as u64;
            let mut next = || {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (state >> 40) as f32 / (1u64 << 24) as f32
            };
            let pts: Vec<Vec2> = (0..997)
                .map(|_| Vec2::new(next() * 1.2 - 0.1, next() * 1.2 - 0.1))
                .collect();
            for &q in &pts {
                put(&mut h, &tex.evaluate(q, Evaluator::Fast));
            }
            for &q in pts.iter().take(200) {
                put(&mut h, &tex.evaluate(q, Evaluator::Naive));
            }
            // Lift onto a tilted plane in 3D.
            let t2 = tex.texture();
            let lift = |v: Vec2| Vec3::new(v.x, v.y * 0.8, 0.6 * v.y + 0.1 * v.x);
            let mesh3 = Mesh::from_faces(
                t2.mesh().positions().iter().map(|&v| lift(v)).collect(),
                t2.mesh().faces().to_vec(),
            )
            .unwrap();
            let spec = p.spec().unwrap();
            let (styles, bg) = spec.styles().unwrap();
            let t3 = Texture::new(mesh3, t2.labels().clone(), styles, bg, *t2.params(), 7).unwrap();
            let nf = t3.mesh().num_faces() as u32;
            let mut count = 1usize;
            for f in (0..nf).step_by(7) {
                let tri = t3.mesh().triangle(f);
                let n = count;
                count = count % 300 + 37;
                let q: Vec<Vec3> = (0..n)
                    .map(|_| {
                        let (a, b) = (next(), next());
                        let (a, b) = if a + b > 1.0 {
                            (1.0 - a, 1.0 - b)
                        } else {
                            (a, b)
                        };
                        tri[0] + (tri[1] - tri[0]) * a + (tri[2] - tri[0]) * b
                    })
                    .collect();
                for ev in [Evaluator::Fast, Evaluator::Naive] {
                    if ev == Evaluator::Naive && f % 70 != 0 {
                        continue;
                    }
                    let mut out = vec![Sample::default(); q.len()];
                    t3.sample_many(&q, f, ev, &mut out);
                    for s in &out {
                        put(&mut h, s);
                    }
                }
            }
            let v = h.finish();
            all.write_u64(v);
            println!("{name:16} tileable={tileable:5} {v:016x}");
        }
    }
    println!("ALL {:016x}", all.finish());
}
