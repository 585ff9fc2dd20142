//! Surface graphs: topology on closed shapes, no shortcuts across thin parts, and the
//! continuous surface → graph map. Real models from `../shared/models` are used when present
//! (and the tests say so when they are not).

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use sdf_surface::{
    Error, RelaxParams, SurfaceGraph, SurfacePoint, TriMesh, relax_points, test_shapes,
};

mod common;
use common::models_dir;

/// Loads an OBJ as a welded mesh (all meshes of the file merged), or `None` if absent.
fn load_model(name: &str) -> Option<TriMesh> {
    let path = models_dir().join(format!("{name}.obj"));
    let Some((positions, triangles)) = common::load_obj(&path) else {
        eprintln!("NOTE: {} not found, skipping it", path.display());
        return None;
    };
    Some(TriMesh::new(&positions, &triangles).expect("model welds"))
}

fn build(mesh: &TriMesh, n: usize) -> (SurfaceGraph, f32) {
    let r = relax_points(mesh, &RelaxParams::with_count(n)).unwrap();
    let g = SurfaceGraph::new(mesh, &r.points).unwrap();
    (g, r.spacing)
}

/// Closed shapes: two faces per edge, matching Euler characteristics, valences 4–8.
fn check_closed(name: &str, mesh: &TriMesh, n: usize) {
    let (g, _) = build(mesh, n);
    let s = g.stats();
    eprintln!("{name}: {s}");
    assert_eq!(s.edges_not_two_faces(), 0, "{name}: {s}");
    assert_eq!(s.flipped_edges, 0, "{name}: {s}");
    assert_eq!(s.isolated_points, 0, "{name}: {s}");
    assert!(s.euler_matches(), "{name}: {s}");
    assert!(s.valence_4_to_8() >= 0.95, "{name}: {s}");
    assert_eq!(g.mesh().num_vertices(), n);
}

#[test]
fn closed_synthetic_shapes_give_closed_graphs() {
    check_closed(
        "icosphere",
        &test_shapes::icosphere(1.0, 4).weld().unwrap(),
        2000,
    );
    check_closed(
        "torus",
        &test_shapes::torus(1.0, 0.35, 128, 48).weld().unwrap(),
        2000,
    );
    // Two components (a sphere and a torus side by side).
    let mut raw = test_shapes::icosphere(1.0, 3);
    raw.append(&test_shapes::torus(1.0, 0.35, 96, 32).translated(Vec3::new(4.0, 0.0, 0.0)));
    check_closed("sphere + torus", &raw.weld().unwrap(), 1500);
    // Wound inconsistently (a third of the triangles turned, as in carelessly exported
    // models): the graph comes out as on the clean sphere.
    let mut raw = test_shapes::icosphere(1.0, 4);
    for tri in raw.triangles.iter_mut().step_by(3) {
        tri.swap(1, 2);
    }
    check_closed(
        "icosphere, wound inconsistently",
        &raw.weld().unwrap(),
        2000,
    );
}

#[test]
fn real_models_give_valid_graphs() {
    if let Some(mesh) = load_model("spot") {
        check_closed("spot", &mesh, 5000);
    }
    if let Some(mesh) = load_model("giraffe") {
        // Thin horns and tail: the tips hold a handful of points whose cells wrap around, so
        // this exercises the repair (bridged holes, re-inserted points).
        check_closed("giraffe", &mesh, 5000);
    }
    // The bunny has holes: only the valences and the absence of overloaded edges count.
    if let Some(mesh) = load_model("bunny") {
        let (g, _) = build(&mesh, 5000);
        let s = g.stats();
        eprintln!("bunny: {s}");
        assert_eq!(s.overloaded_edges, 0, "bunny: {s}");
        assert!(s.valence_4_to_8() >= 0.95, "bunny: {s}");
    }
}

#[test]
fn thin_slab_sides_are_not_joined() {
    let mesh = test_shapes::thin_slab(1.0, 40).weld().unwrap();
    let (g, spacing) = build(&mesh, 2000);
    let s = g.stats();
    eprintln!("thin slab: {s}");
    assert_eq!(s.edges_not_two_faces(), 0, "{s}");
    assert!(s.euler_matches(), "{s}");
    let normals = mesh.normals();
    let pts = g.points();
    let pos = g.mesh().positions();
    let mut worst = 0.0f32;
    let mut worst_geodesic = 0.0f32;
    for (a, b) in g.mesh().edges() {
        let len = pos[a as usize].distance(pos[b as usize]);
        worst = worst.max(len / spacing);
        let (na, nb) = (
            normals[pts[a as usize].triangle as usize],
            normals[pts[b as usize].triangle as usize],
        );
        assert!(
            len <= 3.0 * spacing,
            "edge {a}-{b}: length {len} vs spacing {spacing}"
        );
        // Points on opposite sides may only be joined near the rim: their geodesic distance,
        // unfolded over the nearest thin side, must be within reach.
        if na.dot(nb) < -0.5 {
            let (p, q) = (pos[a as usize], pos[b as usize]);
            let h = 0.5f32;
            let via =
                |da: f32, db: f32, along: f32| ((da + db + 0.01).powi(2) + along.powi(2)).sqrt();
            let geodesic = via(h - p.x, h - q.x, p.y - q.y)
                .min(via(h + p.x, h + q.x, p.y - q.y))
                .min(via(h - p.y, h - q.y, p.x - q.x))
                .min(via(h + p.y, h + q.y, p.x - q.x));
            worst_geodesic = worst_geodesic.max(geodesic / spacing);
            assert!(
                geodesic <= 3.0 * spacing,
                "edge {a}-{b} joins the two sides far from the rim: {p} {q}, geodesic {geodesic}"
            );
        }
    }
    eprintln!("longest cross-side geodesic / spacing = {worst_geodesic:.3}");
    eprintln!("longest edge / spacing = {worst:.3}");
}

/// Distance from a point to the graph surface position, barycentric sanity.
fn check_locations(name: &str, mesh: &TriMesh, n: usize) {
    let (g, spacing) = build(mesh, n);
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let nt = mesh.triangle_count() as u32;
    let mut worst = 0.0f32;
    for _ in 0..20_000 {
        let t = rng.random_range(0..nt);
        let (u, v): (f32, f32) = (rng.random(), rng.random());
        let (u, v) = if u + v > 1.0 {
            (1.0 - u, 1.0 - v)
        } else {
            (u, v)
        };
        let bary = [1.0 - u - v, u, v];
        let p = SurfacePoint { triangle: t, bary }.position(mesh).unwrap();
        let loc = g.locate(t, bary).expect("located");
        let sum: f32 = loc.bary.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "{name}: bary sum {sum}");
        assert!(
            loc.bary.iter().all(|&b| b >= -1e-3),
            "{name}: {:?}",
            loc.bary
        );
        let [a, b, c] = g.mesh().triangle(loc.face);
        let q = a * loc.bary[0] + b * loc.bary[1] + c * loc.bary[2];
        assert!(q.distance(loc.position) < 1e-5);
        worst = worst.max(p.distance(loc.position));
    }
    eprintln!(
        "{name}: largest distance surface -> graph = {:.4} spacing",
        worst / spacing
    );
    assert!(
        worst <= 0.1 * spacing,
        "{name}: {worst} vs spacing {spacing}"
    );

    // A polyline of small steps, walked by moving along the surface (here: across the
    // sphere / torus parameterisation, re-found on the mesh by nearest triangle search in a
    // neighbourhood); the located position must move continuously.
    let steps = walk(mesh, 4000, 0.02 * spacing);
    let mut prev: Option<Vec3> = None;
    let mut largest = 0.0f32;
    for (t, bary, step) in steps {
        let loc = g.locate(t, bary).unwrap();
        if let Some(q) = prev {
            let jump = q.distance(loc.position);
            largest = largest.max(jump / step);
        }
        prev = Some(loc.position);
    }
    eprintln!("{name}: largest jump / step = {largest:.3}");
    assert!(
        largest < 4.0,
        "{name}: located position jumps {largest} steps"
    );
}

/// A straight walk on the surface: starting in triangle 0, step `step` along a direction
/// kept in the tangent plane, crossing edges into neighbouring triangles.
fn walk(mesh: &TriMesh, n: usize, step: f32) -> Vec<(u32, [f32; 3], f32)> {
    let adj = mesh.adjacency();
    let mut t = 0u32;
    let [a, b, c] = mesh.corners(t);
    let mut p = (a + b + c) / 3.0;
    let mut dir = (b - a).normalize();
    let mut out = Vec::with_capacity(n);
    let mut visited = std::collections::HashSet::new();
    for _ in 0..n {
        let mut remaining = step;
        let start = p;
        for _ in 0..16 {
            let [a, b, c] = mesh.corners(t);
            let nrm = mesh.normals()[t as usize];
            dir = (dir - nrm * dir.dot(nrm)).normalize();
            let target = p + dir * remaining;
            let bary = bary_of(target, [a, b, c]);
            if bary.iter().all(|&x| x >= 0.0) {
                p = target;
                break;
            }
            // Leave through the edge opposite the most negative coordinate.
            let k = (0..3).min_by(|&i, &j| bary[i].total_cmp(&bary[j])).unwrap();
            let corners = [a, b, c];
            let (e0, e1) = (corners[(k + 1) % 3], corners[(k + 2) % 3]);
            // Intersection of the step with that edge (in the triangle's plane).
            let bp = bary_of(p, [a, b, c]);
            let s = bp[k] / (bp[k] - bary[k]);
            let hit = p + dir * remaining * s;
            let hit = e0
                + (e1 - e0)
                    * ((hit - e0).dot(e1 - e0) / (e1 - e0).length_squared()).clamp(0.0, 1.0);
            remaining -= p.distance(hit);
            p = hit;
            let next = adj[t as usize][k];
            if next == u32::MAX {
                dir = -dir;
                break;
            }
            t = next;
        }
        visited.insert(t);
        let bary = bary_of(p, mesh.corners(t)).map(|x| x.max(0.0));
        let s: f32 = bary.iter().sum();
        out.push((t, bary.map(|x| x / s), start.distance(p).max(1e-9)));
    }
    assert!(
        visited.len() > 100,
        "the walk crosses many triangles ({})",
        visited.len()
    );
    out
}

fn bary_of(p: Vec3, [a, b, c]: [Vec3; 3]) -> [f32; 3] {
    let (e1, e2, d) = (b - a, c - a, p - a);
    let n = e1.cross(e2);
    let nn = n.length_squared();
    let v = d.cross(e2).dot(n) / nn;
    let w = e1.cross(d).dot(n) / nn;
    [1.0 - v - w, v, w]
}

#[test]
fn locate_is_close_and_continuous() {
    check_locations(
        "icosphere",
        &test_shapes::icosphere(1.0, 4).weld().unwrap(),
        2000,
    );
    check_locations(
        "torus",
        &test_shapes::torus(1.0, 0.35, 128, 48).weld().unwrap(),
        2000,
    );
}

#[test]
fn graph_is_deterministic_and_sync() {
    fn is_sync<T: Sync + Send>() {}
    is_sync::<SurfaceGraph>();
    // The slab at 300 points needs repairs, so that path is covered too.
    for (mesh, n) in [
        (test_shapes::icosphere(1.0, 3).weld().unwrap(), 600),
        (test_shapes::thin_slab(1.0, 40).weld().unwrap(), 300),
    ] {
        let r = relax_points(&mesh, &RelaxParams::with_count(n)).unwrap();
        let a = SurfaceGraph::new(&mesh, &r.points).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = pool.install(|| SurfaceGraph::new(&mesh, &r.points).unwrap());
        assert_eq!(a.mesh().faces(), b.mesh().faces());
        assert_eq!(a.owners(), b.owners());
        assert_eq!(a.stats(), b.stats());
        eprintln!("determinism: {}", a.stats());
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let mesh = test_shapes::icosphere(1.0, 1).weld().unwrap();
    assert!(matches!(
        SurfaceGraph::new(&mesh, &[]),
        Err(Error::TooFewPoints(0))
    ));
    let nt = mesh.triangle_count();
    let bad = [SurfacePoint {
        triangle: nt as u32,
        bary: [1.0, 0.0, 0.0],
    }];
    assert!(matches!(
        SurfaceGraph::new(&mesh, &bad),
        Err(Error::PointOutOfRange { point: 0, .. })
    ));
    let nan = [SurfacePoint {
        triangle: 0,
        bary: [f32::NAN, 0.0, 0.0],
    }];
    assert!(SurfaceGraph::new(&mesh, &nan).is_err());
    // A handful of points still gives a graph, and locate rejects foreign triangles.
    let r = relax_points(&mesh, &RelaxParams::with_count(12)).unwrap();
    let g = SurfaceGraph::new(&mesh, &r.points).unwrap();
    assert!(g.locate(nt as u32, [1.0, 0.0, 0.0]).is_none());
    assert!(g.locate(u32::MAX, [1.0, 0.0, 0.0]).is_none());
    assert!(g.locate(0, [0.2, 0.3, 0.5]).is_some());
}

/// Wider sweep over shapes and point counts (slow; run with `--ignored`).
#[test]
#[ignore]
fn sweep_point_counts() {
    let mut shapes: Vec<(&str, TriMesh)> = vec![
        ("icosphere", test_shapes::icosphere(1.0, 4).weld().unwrap()),
        (
            "torus",
            test_shapes::torus(1.0, 0.35, 128, 48).weld().unwrap(),
        ),
        ("slab", test_shapes::thin_slab(1.0, 40).weld().unwrap()),
    ];
    // The cow is left out: its input has a pinched (non-manifold) vertex, chi = 1, which a
    // graph over the surface cannot reproduce.
    for name in ["spot", "giraffe", "bunny"] {
        if let Some(m) = load_model(name) {
            shapes.push((name, m));
        }
    }
    let mut failures = Vec::new();
    for (name, mesh) in &shapes {
        // At 300 points the giraffe's legs and neck are thinner than the spacing.
        for n in [300, 1000, 3000, 10_000, 20_000] {
            if *name == "giraffe" && n < 1000 {
                continue;
            }
            let (g, _) = build(mesh, n);
            let s = g.stats();
            let closed = mesh.report().boundary_edges == 0;
            // The bunny's holes are smaller than a cell at low counts and get covered, so its
            // Euler characteristic is not checked.
            let ok = s.overloaded_edges == 0
                && s.flipped_edges == 0
                && (!closed || (s.open_edges == 0 && s.euler_matches()))
                && s.valence_4_to_8() >= 0.95;
            eprintln!("{} {name} {n}: {s}", if ok { "ok  " } else { "FAIL" });
            if !ok {
                failures.push(format!("{name} {n}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Timing of the graph alone (min of several runs; run with `--ignored --nocapture`).
#[test]
#[ignore]
fn time_graph() {
    for (name, n) in [("spot", 5000), ("bunny", 20_000)] {
        let Some(mesh) = load_model(name) else {
            continue;
        };
        let r = relax_points(&mesh, &RelaxParams::with_count(n)).unwrap();
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = std::time::Instant::now();
            let g = SurfaceGraph::new(&mesh, &r.points).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            std::hint::black_box(g);
        }
        eprintln!("TIME {name} {n}: graph {best:.3} s (min of 5)");
        // Locate throughput, as in a bake: 2048² queries in parallel.
        use rayon::prelude::*;
        let g = SurfaceGraph::new(&mesh, &r.points).unwrap();
        let nt = mesh.triangle_count() as u32;
        let t = std::time::Instant::now();
        let found = (0..2048u32 * 2048)
            .into_par_iter()
            .filter(|&i| {
                let h = i.wrapping_mul(2_654_435_761);
                let (u, v) = ((h & 0xffff) as f32 / 65536.0, (h >> 16) as f32 / 65536.0);
                let (u, v) = if u + v > 1.0 {
                    (1.0 - u, 1.0 - v)
                } else {
                    (u, v)
                };
                g.locate(i % nt, [1.0 - u - v, u, v]).is_some()
            })
            .count();
        eprintln!(
            "TIME {name} {n}: {found} locates in {:.3} s",
            t.elapsed().as_secs_f64()
        );
    }
}

/// Regression: cow.obj has two sheets pinched at one vertex, an Euler characteristic no
/// graph over points can have. The repair used to widen round after round trying to reach
/// it, leaving 7032 of 11 547 points isolated; it must keep its best attempt instead.
#[test]
fn a_pinched_vertex_does_not_wreck_the_graph() {
    let Some(mesh) = load_model("cow") else {
        return;
    };
    assert_eq!(
        mesh.report().euler_characteristic,
        1,
        "cow's pinched vertex"
    );
    let (g, _) = build(&mesh, 11547);
    let s = g.stats();
    assert_eq!(s.isolated_points, 0, "{s}");
    assert_eq!(s.edges_not_two_faces(), 0, "{s}");
    assert!(s.valence_4_to_8() >= 0.95, "{s}");
}
