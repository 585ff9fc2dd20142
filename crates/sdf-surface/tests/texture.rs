//! The pattern on a surface: continuous along long walks over many triangles, independent on
//! the two sides of a thin slab, and the same on a model of any size.

use glam::Vec3;
use sdf_core::Preset;
use sdf_surface::{SurfaceOptions, SurfaceTexture, TriMesh, test_shapes};

fn spec(name: &str, sets: &[(&str, &str)]) -> sdf_core::PresetSpec {
    let mut p = Preset::builtin(name).unwrap();
    for (k, v) in sets {
        p.set(k, v).unwrap();
    }
    p.spec().unwrap()
}

/// The triangle and barycentric coordinates where the ray from the origin through `dir` meets
/// the mesh (brute force; test meshes are small).
fn cast(mesh: &TriMesh, dir: Vec3) -> Option<(u32, [f32; 3])> {
    let mut best: Option<(f32, u32, [f32; 3])> = None;
    for t in 0..mesh.triangle_count() as u32 {
        let [a, b, c] = mesh.corners(t);
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = -a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = dir.dot(q) / det;
        let dist = e2.dot(q) / det;
        if u >= -1e-5
            && v >= -1e-5
            && u + v <= 1.0 + 1e-5
            && dist > 0.0
            && best.is_none_or(|b| dist < b.0)
        {
            let (u, v) = (u.max(0.0), v.max(0.0));
            let k = (u + v).max(1.0);
            best = Some((dist, t, [1.0 - (u + v) / k, u / k, v / k]));
        }
    }
    best.map(|(_, t, b)| (t, b))
}

#[test]
fn region_field_is_continuous_along_great_circles() {
    let mesh = test_shapes::icosphere(1.0, 5).weld().unwrap();
    let tex = SurfaceTexture::build(
        &mesh,
        &spec("random-binary", &[("points.spacing", "0.05")]),
        &SurfaceOptions {
            seed: 2,
            points: None,
            spacing: None,
        },
    )
    .unwrap();
    let spacing = 0.05; // in units of sqrt(area)
    let mut walked_triangles = std::collections::HashSet::new();
    let mut worst_ratio = 0.0f32;
    for (u, v) in [
        (Vec3::X, Vec3::Y),
        (Vec3::Y, Vec3::Z),
        (Vec3::new(0.6, 0.0, 0.8), Vec3::new(0.0, 1.0, 0.0)),
    ] {
        let steps = 3000;
        let step_len = std::f32::consts::TAU / steps as f32 / tex.unit(); // in sqrt(area) units
        let point = |i: usize| {
            let th = i as f32 / steps as f32 * std::f32::consts::TAU;
            u * th.cos() + v * th.sin()
        };
        let (t0, b0) = cast(&mesh, point(0)).unwrap();
        let region = tex.evaluate(t0, b0).unwrap().region;
        let mut prev: Option<f32> = None;
        for i in 0..=steps {
            let (t, b) = cast(&mesh, point(i)).unwrap();
            walked_triangles.insert(t);
            let cur = tex.region_fields(t, b, region).map(|f| f[2]);
            if let (Some(a), Some(c)) = (prev, cur)
                && a.abs() < 0.5 * spacing
            {
                // |ΔdN| / Δs: bounded by the field's slope; a jump would be ≫ 1.
                worst_ratio = worst_ratio.max((c - a).abs() / step_len);
            }
            prev = cur;
        }
    }
    eprintln!(
        "walked {} triangles, worst |ΔdN|/Δs = {worst_ratio}",
        walked_triangles.len()
    );
    assert!(
        walked_triangles.len() > 500,
        "the walks cross many triangles"
    );
    assert!(
        worst_ratio < 4.0,
        "dN jumps along the walk: |ΔdN|/Δs = {worst_ratio}"
    );
}

#[test]
fn no_region_leaks_across_a_thin_slab() {
    let mesh = test_shapes::thin_slab(1.0, 60).weld().unwrap();
    let tex = SurfaceTexture::build(
        &mesh,
        &spec("random-binary", &[("points.spacing", "0.03")]),
        &SurfaceOptions {
            seed: 5,
            points: None,
            spacing: None,
        },
    )
    .unwrap();
    // Pair each top-face point with the bottom-face point right below it.
    let (lo, hi) = mesh.bounding_box();
    let (mut same, mut pairs) = (0, 0);
    let mut rng = 17u64;
    let mut next = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (rng >> 40) as f32 / (1u64 << 24) as f32
    };
    let thin_axis = (hi - lo).min_element();
    let axis = if (hi - lo).x == thin_axis {
        0
    } else if (hi - lo).y == thin_axis {
        1
    } else {
        2
    };
    let centre = (lo + hi) * 0.5;
    for _ in 0..600 {
        let mut p =
            lo + (hi - lo) * Vec3::new(0.1 + 0.8 * next(), 0.1 + 0.8 * next(), 0.1 + 0.8 * next());
        p[axis] = centre[axis];
        let mut up = Vec3::ZERO;
        up[axis] = 1.0;
        let (Some(top), Some(bottom)) = (cast_from(&mesh, p, up), cast_from(&mesh, p, -up)) else {
            continue;
        };
        let (a, b) = (
            tex.evaluate(top.0, top.1).unwrap(),
            tex.evaluate(bottom.0, bottom.1).unwrap(),
        );
        pairs += 1;
        same += (a.label == b.label) as usize;
    }
    assert!(pairs > 400);
    let frac = same as f64 / pairs as f64;
    // Independent sides agree about half the time; a pattern leaking through would agree always.
    assert!(
        frac < 0.75,
        "top and bottom agree on {frac} of pairs: the pattern leaks across the slab"
    );
}

/// Ray cast from an arbitrary origin.
fn cast_from(mesh: &TriMesh, origin: Vec3, dir: Vec3) -> Option<(u32, [f32; 3])> {
    let shifted: Vec<Vec3> = mesh.positions().iter().map(|&p| p - origin).collect();
    let m = TriMesh::new(&shifted, mesh.triangles()).ok()?;
    cast(&m, dir)
}

#[test]
fn presets_scale_with_the_model() {
    // The same preset on a sphere of radius 1 and of radius 1000 gives the same pattern.
    let small = test_shapes::icosphere(1.0, 4).weld().unwrap();
    let big_raw = test_shapes::icosphere(1000.0, 4);
    let big = big_raw.weld().unwrap();
    let s = spec("spots", &[("points.spacing", "0.06")]);
    let a = SurfaceTexture::build(
        &small,
        &s,
        &SurfaceOptions {
            seed: 1,
            points: None,
            spacing: None,
        },
    )
    .unwrap();
    let b = SurfaceTexture::build(
        &big,
        &s,
        &SurfaceOptions {
            seed: 1,
            points: None,
            spacing: None,
        },
    )
    .unwrap();
    assert_eq!(a.graph().points().len(), b.graph().points().len());
    let mut agree = 0;
    for t in (0..small.triangle_count() as u32).step_by(7) {
        let (x, y) = (
            a.evaluate(t, [0.3, 0.3, 0.4]).unwrap(),
            b.evaluate(t, [0.3, 0.3, 0.4]).unwrap(),
        );
        agree += (x.label == y.label) as usize;
    }
    let n = small.triangle_count().div_ceil(7);
    assert!(agree as f64 / n as f64 > 0.95, "{agree} of {n}");
}

#[test]
fn flat_only_presets_are_refused_on_surfaces() {
    let mesh = test_shapes::icosphere(1.0, 3).weld().unwrap();
    let err = SurfaceTexture::build(
        &mesh,
        &spec("smooth-voronoi", &[]),
        &SurfaceOptions::default(),
    );
    assert!(err.is_err());
}
