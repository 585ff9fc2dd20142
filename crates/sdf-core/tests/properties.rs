//! Properties of the method that must hold for every texture: smoothness of the region field,
//! partition of unity, agreement of the evaluators, seamless tiling and determinism.

use glam::Vec2;
use sdf_core::{BuildOptions, Evaluator, FlatTexture, Preset};

fn build(name: &str, sets: &[(&str, &str)], tileable: bool) -> FlatTexture {
    let mut p = Preset::builtin(name).unwrap();
    for (k, v) in sets {
        p.set(k, v).unwrap();
    }
    p.build_flat(&BuildOptions { seed: 3, tileable }).unwrap()
}

/// Deterministic pseudo-random numbers in [0, 1) for picking test lines.
fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 40) as f32 / (1u64 << 24) as f32
}

/// Walks random lines through the texture and returns the largest scaled second difference
/// `|f(x+h) − 2f(x) + f(x−h)| / h²` of `field` seen where |dN| < band. A jump in value or in
/// slope makes this blow up like 1/h² or 1/h; a C1 field keeps it bounded by its curvature.
fn worst_second_difference(tex: &FlatTexture, spacing: f32, field: usize, lines: usize) -> f32 {
    let t = tex.texture();
    let h = spacing / 256.0;
    let mut rng = 12345u64;
    let mut worst = 0.0f32;
    for _ in 0..lines {
        let start = Vec2::new(0.1 + 0.8 * lcg(&mut rng), 0.1 + 0.8 * lcg(&mut rng));
        let dir = Vec2::from_angle(lcg(&mut rng) * std::f32::consts::TAU);
        // Follow the region dominant at the start; steps cross many faces and windows.
        let Some(face0) = tex.locate(start) else {
            continue;
        };
        let r = t.sample(start, face0, Evaluator::Fast).region;
        if r == u32::MAX {
            continue;
        }
        let value = |s: f32| -> Option<[f32; 3]> {
            let p = start + dir * s;
            t.region_fields(p, tex.locate(p)?, r)
        };
        let steps = (3.0 * spacing / h) as usize;
        let mut prev: Vec<Option<[f32; 3]>> = (0..2).map(|i| value(i as f32 * h)).collect();
        for i in 2..steps {
            let cur = value(i as f32 * h);
            if let (Some(a), Some(b), Some(c)) = (prev[0], prev[1], cur)
                && b[2].abs() < 0.35 * spacing
            {
                let d2 = (a[field] - 2.0 * b[field] + c[field]).abs() / (h * h);
                worst = worst.max(d2);
            }
            prev = vec![prev[1], cur];
        }
    }
    worst
}

#[test]
fn region_field_is_c1_along_random_lines() {
    let d = 0.05;
    let tex = build("random-binary", &[("points.spacing", "0.05")], false);
    // dN: bounded curvature (≈ a few / d) everywhere in the band that shapes the texture.
    let dn = worst_second_difference(&tex, d, 2, 150);
    eprintln!("worst dN second difference {dn} = {} / d", dn * d);
    assert!(
        dn.is_finite() && dn < 40.0 / d,
        "dN second difference {dn} (bound {})",
        40.0 / d
    );
    // Negative control: the strawman dM = (dI − dE)/2 has slope jumps at contour vertices,
    // and the same detector must see them (so the test can fail).
    let tex_dm = &tex;
    let t = tex_dm.texture();
    let h = d / 256.0;
    let mut rng = 99u64;
    let mut worst_dm = 0.0f32;
    for _ in 0..400 {
        let start = Vec2::new(0.1 + 0.8 * lcg(&mut rng), 0.1 + 0.8 * lcg(&mut rng));
        let dir = Vec2::from_angle(lcg(&mut rng) * std::f32::consts::TAU);
        let Some(f0) = tex.locate(start) else {
            continue;
        };
        let r = t.sample(start, f0, Evaluator::Fast).region;
        let dm = |s: f32| {
            let p = start + dir * s;
            let f = tex.locate(p)?;
            t.region_fields(p, f, r).map(|[di, de, _]| 0.5 * (di - de))
        };
        for i in 1..(2.0 * d / h) as usize {
            if let (Some(a), Some(b), Some(c)) = (
                dm((i - 1) as f32 * h),
                dm(i as f32 * h),
                dm((i + 1) as f32 * h),
            ) {
                worst_dm = worst_dm.max((a - 2.0 * b + c).abs() / (h * h));
            }
        }
    }
    eprintln!(
        "worst dM second difference {worst_dm} = {} / d",
        worst_dm * d
    );
    assert!(
        worst_dm > 120.0 / d,
        "the kinked strawman should be detected: {worst_dm}"
    );
}

#[test]
fn thesis_trim_is_also_continuous() {
    let tex = build(
        "random-binary",
        &[("points.spacing", "0.05"), ("field.trim", "\"thesis\"")],
        false,
    );
    let dn = worst_second_difference(&tex, 0.05, 2, 60);
    assert!(dn.is_finite() && dn < 60.0 / 0.05, "{dn}");
}

fn weights(tex: &FlatTexture, size: usize) -> Vec<f32> {
    tex.render(size, size, Evaluator::Fast, None, |s| s.weight)
}

#[test]
fn two_label_textures_leave_no_pixel_unclaimed_without_blending() {
    for name in ["random-binary", "maze", "ring-boundary", "grayscale"] {
        let tex = build(name, &[("field.blend", "0.0")], false);
        let w = weights(&tex, 256);
        let unclaimed = w.iter().filter(|&&x| x < 1.0).count();
        assert_eq!(unclaimed, 0, "{name}: {unclaimed} unclaimed pixels");
    }
}

#[test]
fn blend_weights_sum_to_one() {
    for (name, r) in [
        ("random-binary", "0.00625"),
        ("random-binary", "0.02"),
        ("maze", "0.002"),
        ("grayscale", "0.003"),
    ] {
        let tex = build(name, &[("field.blend", r)], false);
        let w = weights(&tex, 256);
        let (lo, hi) = w
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(lo > 0.97 && hi < 1.03, "{name} r={r}: Σw in [{lo}, {hi}]");
    }
}

#[test]
fn fast_and_naive_evaluators_agree() {
    for (name, d) in [("random-binary", 0.025f32), ("spots", 0.025)] {
        let tex = build(name, &[], false);
        let size = 160;
        let fast = tex.render(size, size, Evaluator::Fast, None, |s| *s);
        let naive = tex.render(size, size, Evaluator::Naive, None, |s| *s);
        let same = fast
            .iter()
            .zip(&naive)
            .filter(|(a, b)| a.label == b.label)
            .count();
        let frac = same as f64 / fast.len() as f64;
        assert!(frac >= 0.999, "{name}: same label on {frac}");
        let mut near = 0;
        for (a, b) in fast.iter().zip(&naive) {
            if a.region == b.region && a.field.abs() < 0.25 * d {
                near += 1;
                let err = (a.field - b.field).abs();
                assert!(err < 0.01 * d, "{name}: dN differs by {err} (d = {d})");
            }
        }
        assert!(
            near > 1000,
            "{name}: too few pixels near the zero set ({near})"
        );
    }
}

#[test]
fn tileable_textures_wrap_seamlessly() {
    for name in [
        "giraffe",
        "random-binary",
        "smooth-voronoi",
        "smooth-stripes",
        "maze",
    ] {
        let tex = build(name, &[], true);
        let mut rng = 7u64;
        let (mut same, mut n, mut worst) = (0, 0, 0.0f32);
        for k in 0..2000 {
            // A point near one edge of the tile and its copy one period away, just beyond the
            // opposite edge: the copy is evaluated on ghost geometry, not by wrapping.
            let (u, v) = (0.025 * lcg(&mut rng), lcg(&mut rng));
            let (p, q) = match k % 4 {
                0 => (Vec2::new(u, v), Vec2::new(u + 1.0, v)),
                1 => (Vec2::new(1.0 - u, v), Vec2::new(-u, v)),
                2 => (Vec2::new(v, u), Vec2::new(v, u + 1.0)),
                _ => (Vec2::new(v, 1.0 - u), Vec2::new(v, -u)),
            };
            let (a, b) = (
                tex.evaluate_unwrapped(p, Evaluator::Fast),
                tex.evaluate_unwrapped(q, Evaluator::Fast),
            );
            n += 1;
            same += (a.label == b.label) as usize;
            for i in 0..3 {
                worst = worst.max((a.colour[i] - b.colour[i]).abs());
            }
        }
        assert!(n > 100);
        assert!(
            same as f64 / n as f64 >= 0.999,
            "{name}: labels differ across the period"
        );
        assert!(
            worst < 0.02,
            "{name}: colour differs across the period by {worst}"
        );
        // And the rendered tile's opposite edges continue each other as neighbours do.
        let size = 128;
        let img = tex.render(size, size, Evaluator::Fast, None, |s| s.colour);
        let diff =
            |a: [f32; 3], b: [f32; 3]| (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f32::max);
        let step = |x0: usize, x1: usize| {
            (0..size)
                .map(|y| diff(img[y * size + x0], img[y * size + x1]))
                .sum::<f32>()
                / size as f32
        };
        let inner = (0..size - 1).map(|x| step(x, x + 1)).fold(0.0, f32::max);
        let seam = step(size - 1, 0);
        assert!(
            seam < 1.5 * inner + 0.005,
            "{name}: seam step {seam} vs largest interior step {inner}"
        );
    }
}

#[test]
fn same_seed_gives_identical_output_on_any_thread_count() {
    let render = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let tex = build("giraffe", &[], true);
            tex.render(192, 192, Evaluator::Fast, None, |s| {
                (s.colour, s.field.to_bits(), s.region)
            })
        })
    };
    let (one, two) = (render(1), render(2));
    assert!(one == two, "output depends on the thread count");
    let other = Preset::builtin("giraffe")
        .unwrap()
        .build_flat(&BuildOptions {
            seed: 4,
            tileable: true,
        })
        .unwrap();
    let three = other.render(192, 192, Evaluator::Fast, None, |s| {
        (s.colour, s.field.to_bits(), s.region)
    });
    assert!(
        one != three,
        "a different seed should give a different texture"
    );
}

#[test]
fn random_access_matches_the_renderer() {
    let tex = build("outlined-spots", &[], false);
    let size = 64;
    let img = tex.render(size, size, Evaluator::Fast, None, |s| *s);
    for (i, s) in img.iter().enumerate().step_by(7) {
        let p = (Vec2::new((i % size) as f32, (i / size) as f32) + 0.5) / size as f32;
        let r = tex.evaluate(p, Evaluator::Fast);
        assert_eq!(r.region, s.region);
        for k in 0..3 {
            assert!((r.colour[k] - s.colour[k]).abs() < 1e-6);
        }
    }
}

#[test]
fn every_builtin_preset_builds_and_covers() {
    for (name, _) in sdf_core::BUILTIN {
        let tex = build(name, &[], false);
        let img = tex.render(48, 48, Evaluator::Fast, None, |s| s.colour);
        assert!(
            img.iter()
                .all(|c| c.iter().all(|x| x.is_finite() && *x >= 0.0)),
            "{name}"
        );
        // Not a flat image: every preset shows a pattern.
        let first = img[0];
        assert!(
            img.iter()
                .any(|c| (c[0] - first[0]).abs() > 0.05 || (c[2] - first[2]).abs() > 0.05),
            "{name} is flat"
        );
    }
}

#[test]
fn one_label_texture_is_constant() {
    let tex = build("random-binary", &[("labels.p", "1.0")], false);
    let img = tex.render(32, 32, Evaluator::Fast, None, |s| s.colour);
    assert!(img.iter().all(|c| *c == img[0]));
}

/// An empty image is an empty buffer, not a panic.
#[test]
fn zero_sized_renders_are_empty() {
    let tex = build("random-binary", &[], false);
    for (w, h) in [(0, 0), (0, 16), (16, 0)] {
        let px = tex.render(w, h, Evaluator::Fast, None, |s| s.label);
        assert!(px.is_empty(), "{w}x{h}");
    }
}
