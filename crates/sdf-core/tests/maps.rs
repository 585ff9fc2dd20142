//! Material maps from the field: heights, roughness and metallic stay within their bounds
//! everywhere, height is continuous (and C1) across region boundaries, the analytic height
//! gradient agrees with differences of the analytic height, and the field is finite.

use glam::Vec2;
use sdf_core::{BuildOptions, Evaluator, FlatTexture, Preset};

fn build(name: &str, sets: &[(&str, &str)]) -> FlatTexture {
    let mut p = Preset::builtin(name).unwrap();
    for (k, v) in sets {
        p.set(k, v).unwrap();
    }
    p.build_flat(&BuildOptions {
        seed: 5,
        tileable: false,
    })
    .unwrap()
}

fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 40) as f32 / (1u64 << 24) as f32
}

const ORGANIC: [&str; 3] = ["giraffe", "tortoise-shell", "coral-maze"];

#[test]
fn maps_are_finite_and_bounded_everywhere() {
    for name in ORGANIC.iter().chain(&["random-binary", "spots"]) {
        let tex = build(name, &[]);
        let limit = tex.texture().field_limit();
        let n = 160;
        let samples = tex.render(n, n, Evaluator::Fast, None, |s| *s);
        let mut raised = 0;
        for s in &samples {
            for (what, v) in [
                ("height", s.height),
                ("roughness", s.roughness),
                ("metallic", s.metallic),
            ] {
                assert!(
                    v.is_finite() && (0.0..=1.0).contains(&v),
                    "{name}: {what} {v}"
                );
            }
            assert!(
                s.field.is_finite() && s.field.abs() <= limit,
                "{name}: field {} beyond ±{limit}",
                s.field
            );
            if s.height > 0.99 {
                raised += 1;
            }
        }
        // Organic presets have plateaus: far inside a patch the height is the profile's
        // plateau (1), not a sentinel.
        if ORGANIC.contains(name) {
            assert!(raised > n * n / 20, "{name}: {raised} texels on a plateau");
        }
    }
}

#[test]
fn plateau_far_inside_a_large_region() {
    // Huge Voronoi sites: most points lie far beyond any exterior contour's window.
    let tex = build("tortoise-shell", &[("labels.site-spacing", "0.6")]);
    let mut far = 0;
    for i in 0..40 {
        for j in 0..40 {
            let p = Vec2::new((i as f32 + 0.5) / 40.0, (j as f32 + 0.5) / 40.0);
            let s = tex.evaluate(p, Evaluator::Fast);
            assert!(s.height.is_finite() && s.field.is_finite());
            let t = tex.texture();
            if s.field < -0.9 * t.field_limit() {
                far += 1;
                let style = t.regions().regions()[s.region as usize].style as usize;
                let plateau = t.styles()[style].material.height;
                assert!(
                    (s.height - plateau).abs() < 1e-6,
                    "height {} ≠ {plateau}",
                    s.height
                );
            }
        }
    }
    assert!(far > 0, "no point far inside a plate");
}

#[test]
fn analytic_gradient_matches_differences_of_the_analytic_height() {
    for name in ORGANIC {
        let tex = build(name, &[]);
        let t = tex.texture();
        let spacing = Preset::builtin(name).unwrap().spec().unwrap().spacing();
        let step = spacing * 1e-3;
        let height = |p: Vec2| -> Option<f32> {
            let f = tex.locate(p)?;
            Some(t.height_gradient(p, f).0)
        };
        let mut rng = 99u64;
        let (mut checked, mut sloped) = (0, 0);
        let mut worst = 0.0f32;
        for _ in 0..3000 {
            let p = Vec2::new(0.05 + 0.9 * lcg(&mut rng), 0.05 + 0.9 * lcg(&mut rng));
            let Some(face) = tex.locate(p) else { continue };
            let (h, g) = t.height_gradient(p, face);
            // The fast evaluator's height is the same function.
            let s = t.sample(p, face, Evaluator::Fast);
            assert!((s.height - h).abs() < 1e-4, "{name}: {} vs {h}", s.height);
            let (Some(xp), Some(xm), Some(yp), Some(ym)) = (
                height(p + Vec2::X * step),
                height(p - Vec2::X * step),
                height(p + Vec2::Y * step),
                height(p - Vec2::Y * step),
            ) else {
                continue;
            };
            let fd = [(xp - xm) / (2.0 * step), (yp - ym) / (2.0 * step)];
            // f32 heights differenced at a tiny step carry noise of about 0.05 per unit
            // slope; typical slopes here are hundreds.
            let scale = (g[0].hypot(g[1])).max(10.0);
            let err = (fd[0] - g[0]).hypot(fd[1] - g[1]) / scale;
            worst = worst.max(err);
            checked += 1;
            if scale > 10.0 {
                sloped += 1;
            }
        }
        assert!(checked > 2500 && sloped > 100, "{name}: {checked} {sloped}");
        assert!(worst < 0.02, "{name}: relative gradient error {worst}");
    }
}

/// Walks random lines and returns the number of label changes, the largest height change per
/// step, the largest slope, and the largest change of slope per step, at step `h`.
fn walk(tex: &FlatTexture, spacing: f32, h: f32) -> (usize, f32, f32, f32) {
    let t = tex.texture();
    let mut rng = 7u64;
    let mut crossings = 0;
    let (mut jump, mut slope_jump, mut max_slope) = (0.0f32, 0.0f32, 0.0f32);
    for _ in 0..60 {
        let start = Vec2::new(0.1 + 0.8 * lcg(&mut rng), 0.1 + 0.8 * lcg(&mut rng));
        let dir = Vec2::from_angle(lcg(&mut rng) * std::f32::consts::TAU);
        let eval = |s: f32| {
            let p = start + dir * s;
            let f = tex.locate(p)?;
            let (v, g) = t.height_gradient(p, f);
            let label = t.sample(p, f, Evaluator::Fast).label;
            Some((v, Vec2::new(g[0], g[1]).dot(dir), label))
        };
        let mut prev = eval(0.0);
        for i in 1..(6.0 * spacing / h) as usize {
            let cur = eval(i as f32 * h);
            if let (Some(a), Some(b)) = (prev, cur) {
                crossings += usize::from(a.2 != b.2);
                jump = jump.max((b.0 - a.0).abs());
                slope_jump = slope_jump.max((b.1 - a.1).abs());
                max_slope = max_slope.max(a.1.abs());
            }
            prev = cur;
        }
    }
    (crossings, jump, max_slope, slope_jump)
}

#[test]
fn height_is_continuous_and_c1_across_region_boundaries() {
    for name in ORGANIC {
        let tex = build(name, &[]);
        let spacing = Preset::builtin(name).unwrap().spec().unwrap().spacing();
        let h = spacing / 100.0;
        let (crossings, jump, max_slope, slope_jump) = walk(&tex, spacing, h);
        assert!(
            crossings > 20,
            "{name}: only {crossings} boundary crossings"
        );
        // Continuous: a step changes height by at most slope × step (with room).
        assert!(
            jump <= 1.5 * max_slope * h + 1e-5,
            "{name}: jump {jump} at max slope {max_slope}"
        );
        // C1: the slope's change per step shrinks with the step (a kink's would not).
        let (_, _, _, fine) = walk(&tex, spacing, h / 4.0);
        assert!(
            fine < 0.4 * slope_jump,
            "{name}: slope change {slope_jump} at step h, {fine} at h/4"
        );
    }
}

#[test]
fn evaluators_agree_on_the_maps() {
    let tex = build("giraffe", &[]);
    let mut rng = 3u64;
    let mut worst = 0.0f32;
    for _ in 0..400 {
        let p = Vec2::new(0.1 + 0.8 * lcg(&mut rng), 0.1 + 0.8 * lcg(&mut rng));
        let a = tex.evaluate(p, Evaluator::Fast);
        let b = tex.evaluate(p, Evaluator::Naive);
        worst = worst.max((a.height - b.height).abs());
        worst = worst.max((a.roughness - b.roughness).abs());
    }
    assert!(worst < 0.05, "fast and naive maps differ by {worst}");
}

#[test]
fn bad_material_values_are_refused_by_key() {
    let mut p = Preset::builtin("giraffe").unwrap();
    for (key, value, words) in [
        ("style.1.material.height", "1.5", "style.1.material.height"),
        ("style.1.material.bands.0.soft", "0", "soft"),
        ("material.depth", "-1", "material.depth"),
    ] {
        let before = p.clone();
        let err = p.set(key, value).err().map(|e| e.to_string());
        let err = err.unwrap_or_else(|| p.spec().err().unwrap().to_string());
        assert!(err.contains(words), "{key}: {err}");
        p = before;
    }
    let text = Preset::builtin("giraffe")
        .unwrap()
        .to_toml()
        .replace("[material]", "[material]\nshine = 1");
    let err = Preset::parse("x", &text, None).unwrap_err().to_string();
    assert!(err.contains("shine"), "{err}");
}
