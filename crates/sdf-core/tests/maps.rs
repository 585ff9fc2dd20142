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

#[test]
fn the_gradient_is_zero_wherever_a_sample_says_no_relief() {
    // `Sample::relief == false` lets a normal map skip the gradient: it must be exactly
    // zero there, for both evaluators, and the flag must leave most plateau texels out.
    for name in ORGANIC {
        let tex = build(name, &[]);
        let t = tex.texture();
        let mut rng = 3u64;
        let (mut flat, mut sloped, mut total) = (0, 0, 0);
        for _ in 0..4000 {
            let p = Vec2::new(0.05 + 0.9 * lcg(&mut rng), 0.05 + 0.9 * lcg(&mut rng));
            let Some(face) = tex.locate(p) else { continue };
            let (_, g) = t.height_gradient(p, face);
            let fast = t.sample(p, face, Evaluator::Fast);
            let naive = t.sample(p, face, Evaluator::Naive);
            for s in [fast, naive] {
                if !s.relief {
                    assert_eq!(g, [0.0; 3], "{name}: no relief at {p} but gradient {g:?}");
                }
            }
            total += 1;
            flat += usize::from(!fast.relief);
            sloped += usize::from(g != [0.0; 3]);
        }
        // The flag is conservative, but not everywhere true: plateaus are skipped.
        assert!(
            flat > total / 5,
            "{name}: only {flat} of {total} without relief"
        );
        assert!(
            sloped > total / 20,
            "{name}: only {sloped} of {total} sloped"
        );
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

/// Which relief [`relief_crease`] measures: the thesis's smooth region field `dN` (eqs.
/// 4.3–4.5) or its non-smooth strawman `dM = (dI − dE)/2` (eq. 4.2, "discontinuous at the
/// intersection point of any two line segments", Choy §4.1.5).
#[derive(Clone, Copy, PartialEq)]
enum Relief {
    Dn,
    Dm,
}

/// The largest angle (degrees) between the normals of adjacent texels of the relief
/// `z = field / 2` of region `r`, over a window of `extent` around `centre` at `n` texels
/// across. Normals come from central differences a tenth of a texel wide, the same for both
/// reliefs; texels where the region has no field are left out.
fn relief_crease(
    tex: &FlatTexture,
    relief: Relief,
    r: u32,
    centre: Vec2,
    extent: f32,
    n: usize,
    spacing: f32,
) -> f32 {
    let t = tex.texture();
    // Near the region's edge: farther in or out a contour's field fades with its
    // segments' windows, and the region's field means nothing there.
    let field = |p: Vec2| {
        let [di, de, dn] = t.region_fields(p, tex.locate(p)?, r)?;
        if di.abs().max(de.abs()) > spacing {
            return None;
        }
        Some(
            0.5 * if relief == Relief::Dn {
                dn
            } else {
                0.5 * (di - de)
            },
        )
    };
    let texel = extent / n as f32;
    let e = texel / 10.0;
    let normal = |p: Vec2| {
        let dx = (field(p + Vec2::X * e)? - field(p - Vec2::X * e)?) / (2.0 * e);
        let dy = (field(p + Vec2::Y * e)? - field(p - Vec2::Y * e)?) / (2.0 * e);
        Some(glam::Vec3::new(-dx, -dy, 1.0).normalize())
    };
    let corner = centre - Vec2::splat(extent / 2.0);
    let grid: Vec<Option<glam::Vec3>> = (0..n * n)
        .map(|i| normal(corner + Vec2::new((i % n) as f32, (i / n) as f32) * texel))
        .collect();
    let mut worst = 0.0f32;
    for y in 0..n {
        for x in 0..n {
            let Some(a) = grid[y * n + x] else { continue };
            for b in [
                (x + 1 < n).then(|| grid[y * n + x + 1]),
                (y + 1 < n).then(|| grid[(y + 1) * n + x]),
            ]
            .into_iter()
            .flatten()
            .flatten()
            {
                let ang = a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
                worst = worst.max(ang);
            }
        }
    }
    worst
}

#[test]
fn the_region_field_has_no_creases_and_the_strawman_does() {
    // Halving the texel halves the angle between neighbouring normals where the relief is
    // C1 (the angle is curvature × texel); at a crease it stays the crease's angle.
    for name in ORGANIC {
        let tex = build(name, &[]);
        let spacing = Preset::builtin(name).unwrap().spec().unwrap().spacing();
        let mut rng = 11u64;
        let (mut dn, mut dm) = ([0.0f32; 2], [0.0f32; 2]);
        for _ in 0..6 {
            let centre = Vec2::new(0.2 + 0.6 * lcg(&mut rng), 0.2 + 0.6 * lcg(&mut rng));
            let r = tex.evaluate(centre, Evaluator::Fast).region;
            for (k, n) in [48, 96].into_iter().enumerate() {
                let crease =
                    |relief| relief_crease(&tex, relief, r, centre, 3.0 * spacing, n, spacing);
                dn[k] = dn[k].max(crease(Relief::Dn));
                dm[k] = dm[k].max(crease(Relief::Dm));
            }
        }
        eprintln!(
            "{name}: largest neighbour angle at 48 and 96 texels across 3 spacings: \
             dN {dn:?}°, dM {dm:?}°"
        );
        assert!(dn[1] < 0.65 * dn[0], "{name}: dN is not C1: {dn:?}");
        assert!(dm[1] > 0.8 * dm[0], "{name}: dM lost its creases: {dm:?}");
        assert!(dm[1] > 3.0 * dn[1], "{name}: dM {dm:?} against dN {dn:?}");
    }
}

/// No built-in preset has a band deeper than the field is a distance (docs/smoothness.md).
#[test]
fn built_in_bands_stay_where_the_field_is_a_distance() {
    for (name, _) in sdf_core::BUILTIN {
        let deep = Preset::builtin(name).unwrap().spec().unwrap().deep_bands();
        assert!(deep.is_empty(), "{name}: {deep:?}");
    }
}
