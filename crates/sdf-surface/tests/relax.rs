//! Relaxation and quality on synthetic shapes and on the real models (when present).

use glam::Vec3;
use sdf_surface::quality::quality;
use sdf_surface::{
    CoarseParams, Error, RawMesh, RelaxParams, SurfacePoint, TriMesh, hexagonal_spacing,
    relax_points, test_shapes,
};

fn positions(mesh: &TriMesh, points: &[SurfacePoint]) -> Vec<Vec3> {
    points.iter().map(|p| p.position(mesh).unwrap()).collect()
}

/// Distance from `p` to triangle `[a, b, c]` (Ericson, Real-Time Collision Detection 5.1.5).
fn point_triangle_distance(p: Vec3, [a, b, c]: [Vec3; 3]) -> f32 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return p.distance(a);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return p.distance(b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return p.distance(a + ab * (d1 / (d1 - d3)));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return p.distance(c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return p.distance(a + ac * (d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return p.distance(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))));
    }
    let denom = 1.0 / (va + vb + vc);
    p.distance(a + ab * (vb * denom) + ac * (vc * denom))
}

/// Relaxes `n` points on `raw` and checks every quality target.
fn assert_quality_targets(name: &str, raw: RawMesh, n: usize) {
    let mesh = raw.weld().unwrap();
    let r = relax_points(&mesh, &RelaxParams::with_count(n)).unwrap();
    assert_eq!(r.points.len(), n);
    let q = quality(&mesh, &r.points).unwrap();
    eprintln!("{name}: {} iterations: {q}", r.iterations);
    assert!(q.meets_targets(), "{name}: {q}");
}

#[test]
fn quality_targets_on_sphere_and_torus() {
    for (name, raw, n) in [
        ("icosphere", test_shapes::icosphere(1.0, 4), 3000),
        ("uv sphere", test_shapes::uv_sphere(1.0, 96, 48), 3000),
        ("torus", test_shapes::torus(1.0, 0.35, 128, 48), 3000),
    ] {
        assert_quality_targets(name, raw, n);
    }
}

/// From 16 000 points the relaxation starts from a relaxed coarse set: it must meet the
/// same targets as a random start, in fewer iterations, with the exact count, and give the
/// same points on one thread as on several.
#[test]
fn coarse_start_meets_the_targets_sooner() {
    let mesh = test_shapes::torus(1.0, 0.35, 160, 64).weld().unwrap();
    let n = 20_000;
    let coarse = RelaxParams::with_count(n);
    let mut random = coarse;
    random.coarse = CoarseParams::OFF;
    let relax = |params: &RelaxParams, threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| relax_points(&mesh, params).unwrap())
    };
    let (a, b) = (relax(&coarse, 2), relax(&random, 2));
    assert_eq!(a.points.len(), n);
    let (qa, qb) = (
        quality(&mesh, &a.points).unwrap(),
        quality(&mesh, &b.points).unwrap(),
    );
    eprintln!("coarse start: {} iterations, {qa}", a.iterations);
    eprintln!("random start: {} iterations, {qb}", b.iterations);
    assert!(qa.meets_targets() && qb.meets_targets());
    assert!(
        a.iterations * 3 <= b.iterations * 2,
        "{} vs {} iterations",
        a.iterations,
        b.iterations
    );
    assert_eq!(
        relax(&coarse, 1).points,
        a.points,
        "thread count changed the points"
    );
}

/// The coarse start forced on at any count (its floor at 1 point) still gives exactly the
/// points asked for, on one part and on many.
#[test]
fn coarse_start_gives_every_count() {
    let one = test_shapes::torus(1.0, 0.35, 48, 16).weld().unwrap();
    let mut raw = test_shapes::icosphere(1.0, 2);
    raw.append(&test_shapes::icosphere(0.05, 1));
    let two = raw.weld().unwrap();
    for mesh in [&one, &two] {
        for n in [1, 2, 5, 50, 400] {
            let mut params = RelaxParams::with_count(n);
            params.coarse.min_points = 1;
            let r = relax_points(mesh, &params).unwrap();
            assert_eq!(r.points.len(), n);
        }
    }
}

#[test]
fn points_stay_on_the_surface() {
    let mesh = test_shapes::torus(1.0, 0.3, 40, 16).weld().unwrap();
    let r = relax_points(&mesh, &RelaxParams::with_count(1500)).unwrap();
    for p in positions(&mesh, &r.points) {
        let d = (0..mesh.triangle_count() as u32)
            .map(|t| point_triangle_distance(p, mesh.corners(t)))
            .fold(f32::INFINITY, f32::min);
        assert!(d < 1e-4, "point {p} is {d} off the surface");
    }
    for p in &r.points {
        assert!(p.bary.iter().all(|&b| (0.0..=1.0).contains(&b)));
        assert!((p.bary.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }
}

#[test]
fn flat_grid_gives_near_hexagonal_spacing() {
    let mesh = test_shapes::flat_grid(1.0, 20).weld().unwrap();
    let n = 2000;
    let r = relax_points(&mesh, &RelaxParams::with_count(n)).unwrap();
    let pos = positions(&mesh, &r.points);
    let d_hex = hexagonal_spacing(1.0, n);
    // Interior points only: the boundary stops walks, so the rim is denser.
    let nn: Vec<f32> = pos
        .iter()
        .enumerate()
        .filter(|(_, p)| p.x.abs().max(p.y.abs()) < 0.5 - 2.0 * d_hex)
        .map(|(i, p)| {
            pos.iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| p.distance(*q))
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    let mean = nn.iter().sum::<f32>() / nn.len() as f32;
    let sd = (nn.iter().map(|d| (d - mean).powi(2)).sum::<f32>() / nn.len() as f32).sqrt();
    eprintln!(
        "grid: NN mean {:.3} d_hex, CV {:.3}",
        mean / d_hex,
        sd / mean
    );
    assert!(
        mean / d_hex > 0.85 && mean / d_hex < 1.1,
        "{}",
        mean / d_hex
    );
    assert!(sd / mean < 0.08, "{}", sd / mean);
}

#[test]
fn components_get_points_in_proportion_to_area() {
    let mut raw = test_shapes::icosphere(1.0, 3);
    raw.append(&test_shapes::icosphere(2.0, 3).translated(Vec3::X * 10.0));
    let mesh = raw.weld().unwrap();
    let r = relax_points(&mesh, &RelaxParams::with_count(1000)).unwrap();
    let small = r
        .points
        .iter()
        .filter(|p| mesh.components()[p.triangle as usize] == 0)
        .count();
    assert!((199..=201).contains(&small), "{small}");
    assert_eq!(r.points.len(), 1000);
    // Points never leave their component.
    assert!(positions(&mesh, &r.points).iter().all(|p| {
        let c = if p.x > 5.0 { 1.0 } else { 0.0 };
        (p.distance(Vec3::X * 10.0 * c) - (1.0 + c)).abs() < 0.01
    }));
}

#[test]
fn fewer_points_than_components() {
    let mut raw = test_shapes::icosphere(1.0, 1);
    for k in 1..4 {
        raw.append(
            &test_shapes::icosphere(1.0 + k as f32, 1).translated(Vec3::X * 20.0 * k as f32),
        );
    }
    let mesh = raw.weld().unwrap();
    assert_eq!(mesh.report().components, 4);
    let r = relax_points(&mesh, &RelaxParams::with_count(2)).unwrap();
    assert_eq!(r.points.len(), 2);
    // The two largest spheres get them.
    let mut comps: Vec<u32> = r
        .points
        .iter()
        .map(|p| mesh.components()[p.triangle as usize])
        .collect();
    comps.sort_unstable();
    assert_eq!(comps, [2, 3]);
    let r = relax_points(&mesh, &RelaxParams::with_count(1)).unwrap();
    assert_eq!(r.points.len(), 1);
    assert!(matches!(
        relax_points(&mesh, &RelaxParams::with_count(0)),
        Err(Error::InvalidParameter(_))
    ));
}

#[test]
fn thin_slab_faces_do_not_interact() {
    let mesh = test_shapes::thin_slab(1.0, 12).weld().unwrap();
    let n = 2000;
    let r = relax_points(&mesh, &RelaxParams::with_count(n)).unwrap();
    let pos = positions(&mesh, &r.points);
    let d_hex = hexagonal_spacing(mesh.total_area(), n);
    let top: Vec<Vec3> = pos.iter().copied().filter(|p| p.z > 0.004).collect();
    let bottom: Vec<Vec3> = pos.iter().copied().filter(|p| p.z < -0.004).collect();
    // Each face holds about its share (49 %) of the points; a few more than the 2 % area
    // share of the thin sides gather on the rim.
    for face in [&top, &bottom] {
        let share = face.len() as f32 / n as f32;
        eprintln!("slab: face share {share:.3}");
        assert!((share - 0.49).abs() < 0.06, "share {share}");
    }
    // Within one face, spacing is that of the full density. Were the faces repelling each
    // other, points of one face would sit between those of the other and each face alone
    // would be spaced about √2 times wider.
    let interior = |p: &Vec3| p.x.abs().max(p.y.abs()) < 0.5 - 2.0 * d_hex;
    let nn: Vec<f32> = top
        .iter()
        .filter(|p| interior(p))
        .map(|p| {
            top.iter()
                .filter(|q| *q != p)
                .map(|q| p.distance(*q))
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    let mean = nn.iter().sum::<f32>() / nn.len() as f32 / d_hex;
    eprintln!("slab: top-face NN mean {mean:.3} d_hex");
    assert!(mean > 0.8 && mean < 1.1, "{mean}");
    // Nor are they nearest neighbours in the quality figures (else the mean would be about
    // the 0.01 thickness). The minimum distance is not checked: the rim strips are thinner
    // than the spacing, so points there are legitimately close to both faces.
    let q = quality(&mesh, &r.points).unwrap();
    eprintln!("slab: {q}");
    assert!(q.nn_mean > 0.8, "{q}");
}

#[test]
fn deterministic_across_thread_counts() {
    let mesh = test_shapes::torus(1.0, 0.35, 64, 24).weld().unwrap();
    let density = |p: Vec3| 1.0 + p.x.max(0.0);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut params = RelaxParams::with_count(2000);
                params.density = Some(&density);
                let r = relax_points(&mesh, &params).unwrap();
                let q = quality(&mesh, &r.points).unwrap();
                (r, q)
            })
    };
    let (a, qa) = run(1);
    let (b, qb) = run(2);
    assert_eq!(a, b);
    assert_eq!(qa, qb);
    let bits = |r: &sdf_surface::Relaxation| {
        r.points
            .iter()
            .flat_map(|p| p.bary.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn density_shifts_points() {
    let mesh = test_shapes::icosphere(1.0, 4).weld().unwrap();
    let density = |p: Vec3| if p.x > 0.0 { 4.0 } else { 1.0 };
    let mut params = RelaxParams::with_count(2000);
    params.density = Some(&density);
    let r = relax_points(&mesh, &params).unwrap();
    let right = positions(&mesh, &r.points)
        .iter()
        .filter(|p| p.x > 0.0)
        .count();
    let share = right as f32 / 2000.0;
    // Scattering puts 80 % on the denser half; relaxation smears the sharp density step out
    // somewhat (known limitation: radii differ across the step), leaving about two thirds.
    eprintln!("density: {share:.3} of the points on the 4x denser half");
    assert!(share > 0.6, "share {share}");
    let zero = |_: Vec3| 0.0;
    params.density = Some(&zero);
    assert!(matches!(
        relax_points(&mesh, &params),
        Err(Error::ZeroDensity)
    ));
}

mod common;

/// Relaxes `count` points on a model and checks the quality targets.
fn real_model(name: &str, count: usize) {
    let dir = common::models_dir();
    if !dir.is_dir() {
        eprintln!("models folder ../shared/models not found: skipping");
        return;
    }
    let (positions, triangles) =
        common::load_obj(&dir.join(format!("{name}.obj"))).expect("model present");
    let mesh = TriMesh::new(&positions, &triangles).unwrap();
    eprintln!("{name}: {}", mesh.report());
    let r = relax_points(&mesh, &RelaxParams::with_count(count)).unwrap();
    let q = quality(&mesh, &r.points).unwrap();
    eprintln!("{name}: {} iterations: {q}", r.iterations);
    assert!(q.meets_targets(), "{name}: {q}");
}

#[test]
fn real_model_spot() {
    real_model("spot", 5000);
}

/// Holes with scanned rims (rim rows), scan detail.
#[test]
fn real_model_bunny() {
    real_model("bunny", 20_000);
}

/// Ossicones, hooves and a tail thinner than the spacing.
#[test]
fn real_model_giraffe() {
    real_model("giraffe", 5000);
}

/// Open surfaces: the rim gets a row of points and the figures hold up to the rim.
#[test]
fn quality_targets_on_open_surfaces() {
    let mut disc_with_hole = test_shapes::flat_grid(2.0, 40);
    // Drop the cells of a central square: a hole with its own rim.
    let keep: Vec<[u32; 3]> = disc_with_hole
        .triangles
        .iter()
        .copied()
        .filter(|t| {
            let c = t.iter().fold(Vec3::ZERO, |acc, &v| {
                acc + disc_with_hole.positions[v as usize]
            }) / 3.0;
            c.x.abs().max(c.y.abs()) > 0.4
        })
        .collect();
    disc_with_hole.triangles = keep;
    for (name, raw, n) in [
        ("flat grid", test_shapes::flat_grid(1.0, 32), 2000),
        ("grid with a hole", disc_with_hole, 3000),
    ] {
        assert_quality_targets(name, raw, n);
    }
}

/// Fins standing on a surface (three faces on an edge) must not keep the points beside them
/// rocking: their rims push only their own points, so the relaxation settles as on the clean
/// surface instead of running to its iteration cap.
#[test]
fn points_beside_fins_settle() {
    let clean = sdf_corpus::soup::torus(1.0, 0.4, 96, 36);
    let n = 1500;
    let spacing = (2.0 * clean.area() / (3f64.sqrt() * n as f64)).sqrt() as f32;
    for (name, soup) in [
        ("clean", clean.clone()),
        (
            "fins",
            sdf_corpus::messy(&clean, sdf_corpus::Defect::Fins, 11, spacing),
        ),
    ] {
        let mesh = TriMesh::new(&soup.positions, &soup.triangles).unwrap();
        let r = relax_points(&mesh, &RelaxParams::with_count(n)).unwrap();
        println!("{name}: {} iterations", r.iterations);
        assert!(
            r.converged,
            "{name}: {} iterations, not settled",
            r.iterations
        );
    }
}
