//! Welding, validation and topology of `TriMesh`.

use glam::Vec3;
use sdf_surface::{Error, RawMesh, TriMesh, test_shapes};

#[test]
fn split_cube_welds_to_closed_cube() {
    let raw = test_shapes::split_cube(2.0);
    assert_eq!(raw.positions.len(), 24);
    let mesh = raw.weld().unwrap();
    let r = mesh.report();
    assert_eq!((r.vertices, r.triangles, r.edges), (8, 12, 18));
    assert_eq!(
        (r.boundary_edges, r.non_manifold_edges, r.components),
        (0, 0, 1)
    );
    assert_eq!(r.euler_characteristic, 2);
    assert!((mesh.total_area() - 24.0).abs() < 1e-9);
    assert_eq!(mesh.original_to_welded().len(), 24);
    // Every triangle has three neighbours on a closed mesh.
    assert!(mesh.adjacency().iter().flatten().all(|&t| t != u32::MAX));
}

#[test]
fn uv_sphere_welds_seams_and_drops_pole_triangles() {
    let (seg, rings) = (32, 16);
    let mesh = test_shapes::uv_sphere(1.0, seg, rings).weld().unwrap();
    let r = mesh.report();
    assert_eq!(r.vertices as u32, seg * (rings - 1) + 2);
    assert_eq!(r.degenerate_triangles as u32, 2 * seg);
    assert_eq!(r.boundary_edges, 0);
    assert_eq!(r.euler_characteristic, 2);
    // Kept triangles remember where they came from.
    assert_eq!(mesh.triangle_to_original().len(), r.triangles);
    assert!(mesh.triangle_to_original().windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn icosphere_torus_slab_grid_topology() {
    let ico = test_shapes::icosphere(1.0, 3).weld().unwrap();
    assert_eq!(ico.report().vertices, 10 * 4usize.pow(3) + 2);
    assert_eq!(ico.report().euler_characteristic, 2);
    assert_eq!(ico.report().boundary_edges, 0);

    let torus = test_shapes::torus(1.0, 0.3, 48, 16).weld().unwrap();
    assert_eq!(torus.report().vertices, 48 * 16);
    assert_eq!(torus.report().euler_characteristic, 0);
    assert_eq!(torus.report().boundary_edges, 0);

    let slab = test_shapes::thin_slab(1.0, 10).weld().unwrap();
    assert_eq!(slab.report().boundary_edges, 0);
    assert_eq!(slab.report().non_manifold_edges, 0);
    assert_eq!(slab.report().euler_characteristic, 2);

    let grid = test_shapes::flat_grid(1.0, 8).weld().unwrap();
    assert_eq!(grid.report().boundary_edges, 4 * 8);
    assert_eq!(grid.report().euler_characteristic, 1);
    assert!((grid.total_area() - 1.0).abs() < 1e-6);
}

#[test]
fn components_and_vertex_triangles() {
    let mut raw = test_shapes::icosphere(1.0, 2);
    raw.append(&test_shapes::icosphere(2.0, 2).translated(Vec3::X * 10.0));
    let mesh = raw.weld().unwrap();
    assert_eq!(mesh.report().components, 2);
    let areas = mesh.component_areas();
    assert!((areas[1] / areas[0] - 4.0).abs() < 1e-3);
    for (v, _) in mesh.positions().iter().enumerate() {
        for &t in mesh.vertex_triangles(v as u32) {
            assert!(mesh.triangles()[t as usize].contains(&(v as u32)));
        }
    }
}

#[test]
fn degenerate_triangles_are_counted() {
    let positions = vec![
        Vec3::ZERO,
        Vec3::X,
        Vec3::Y,
        Vec3::new(2.0, 0.0, 0.0), // collinear with 0 and 1
        Vec3::ZERO,               // duplicate of 0, welds onto it
    ];
    let triangles = vec![[0, 1, 2], [0, 1, 3], [4, 0, 2], [1, 1, 2]];
    let mesh = TriMesh::new(&positions, &triangles).unwrap();
    assert_eq!(mesh.report().degenerate_triangles, 3);
    assert_eq!(mesh.report().triangles, 1);
    assert_eq!(mesh.triangle_to_original(), &[0]);
    assert_eq!(mesh.original_to_welded()[4], 0);
}

#[test]
fn bad_input_is_an_error() {
    let mut positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
    let triangles = vec![[0, 1, 2]];
    assert!(matches!(
        TriMesh::new(&positions, &[[0, 1, 3]]),
        Err(Error::IndexOutOfRange {
            triangle: 0,
            vertex: 3,
            vertex_count: 3
        })
    ));
    assert!(matches!(
        TriMesh::new(&positions, &[[0, 0, 1]]),
        Err(Error::EmptyMesh { degenerate: 1 })
    ));
    assert!(matches!(
        TriMesh::new(&[], &[]),
        Err(Error::EmptyMesh { degenerate: 0 })
    ));
    positions[1].y = f32::NAN;
    assert!(matches!(
        TriMesh::new(&positions, &triangles),
        Err(Error::NonFinitePosition { index: 1 })
    ));
    positions[1].y = f32::INFINITY;
    assert!(
        RawMesh {
            positions,
            triangles
        }
        .weld()
        .is_err()
    );
}

/// Every manifold edge is traversed once in each direction.
fn consistently_wound(mesh: &TriMesh) -> bool {
    let mut directed = std::collections::HashSet::new();
    mesh.triangles()
        .iter()
        .flat_map(|t| (0..3).map(move |i| (t[i], t[(i + 1) % 3])))
        .all(|e| directed.insert(e))
}

#[test]
fn inconsistent_winding_is_turned_round() {
    for raw in [
        test_shapes::icosphere(1.0, 3),
        test_shapes::torus(1.0, 0.35, 48, 16),
        test_shapes::flat_grid(1.0, 12),
    ] {
        let clean = raw.weld().unwrap();
        assert_eq!(clean.report().flipped_triangles, 0);
        // Turn a third of the triangles, scattered.
        let mut bad = raw.clone();
        let turned: Vec<bool> = (0..bad.triangles.len()).map(|t| t * 7 % 3 == 0).collect();
        for (tri, _) in bad.triangles.iter_mut().zip(&turned).filter(|(_, t)| **t) {
            tri.swap(0, 1);
        }
        let mesh = bad.weld().unwrap();
        assert!(consistently_wound(&mesh));
        assert_eq!(
            mesh.report().flipped_triangles,
            turned.iter().filter(|&&t| t).count()
        );
        // The majority kept its winding, so every normal is the clean mesh's again, and
        // barycentrics given on the input triangles name the same points.
        for t in 0..mesh.triangle_count() as u32 {
            let n = (mesh.normals()[t as usize], clean.normals()[t as usize]);
            assert!(n.0.dot(n.1) > 0.999, "triangle {t}: {n:?}");
            let o = mesh.triangle_to_original()[t as usize] as usize;
            let input = bad.triangles[o].map(|v| bad.positions[v as usize]);
            let bary = [0.2, 0.3, 0.5];
            let p_in = input[0] * bary[0] + input[1] * bary[1] + input[2] * bary[2];
            let (same, b) = mesh.from_input(o as u32, bary).unwrap();
            assert_eq!(same, t);
            let c = mesh.corners(t);
            let p = c[0] * b[0] + c[1] * b[1] + c[2] * b[2];
            assert!((p - p_in).length() < 1e-6);
        }
        // Smooth normals agree with the clean mesh's too (they would cancel otherwise).
        for (a, b) in mesh.vertex_normals().iter().zip(clean.vertex_normals()) {
            assert!(a.dot(*b) > 0.999);
        }
    }
}

#[test]
fn a_mobius_strip_is_oriented_as_far_as_it_can_be() {
    // A twisted band: no consistent winding exists; the mesh still builds, deterministically.
    let (n, mut raw) = (24u32, RawMesh::default());
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        let twist = a / 2.0;
        let centre = Vec3::new(a.cos(), a.sin(), 0.0) * 2.0;
        let across = Vec3::new(a.cos() * twist.cos(), a.sin() * twist.cos(), twist.sin()) * 0.4;
        raw.positions.extend([centre - across, centre + across]);
    }
    for i in 0..n {
        let (a, b) = (2 * i, 2 * i + 1);
        // The band closes with its sides exchanged.
        let (c, d) = if i + 1 == n {
            (1, 0)
        } else {
            (2 * i + 2, 2 * i + 3)
        };
        raw.triangles.extend([[a, c, b], [b, c, d]]);
    }
    let first = raw.weld().unwrap();
    let second = raw.weld().unwrap();
    assert_eq!(first.triangles(), second.triangles());
    assert_eq!(first.report().boundary_edges, 2 * n as usize);
}

#[test]
fn duplicate_triangles_are_dropped_and_mapped_to_their_twins() {
    let mut raw = test_shapes::icosphere(1.0, 2);
    let clean = raw.weld().unwrap();
    let n = raw.triangles.len();
    // Every fourth face again: as it was, turned round, or with its corners rotated.
    for t in (0..n).step_by(4) {
        let [a, b, c] = raw.triangles[t];
        raw.triangles.push(match t % 3 {
            0 => [a, b, c],
            1 => [a, c, b],
            _ => [b, c, a],
        });
    }
    let mesh = raw.weld().unwrap();
    let r = mesh.report();
    assert_eq!(r.duplicate_triangles, n.div_ceil(4));
    assert_eq!((r.non_manifold_edges, r.flipped_triangles), (0, 0));
    assert_eq!(mesh.triangles(), clean.triangles());
    let bary = [0.6, 0.3, 0.1];
    for d in n..raw.triangles.len() {
        let input = raw.triangles[d].map(|v| raw.positions[v as usize]);
        let p_in = input[0] * bary[0] + input[1] * bary[1] + input[2] * bary[2];
        let (t, b) = mesh.from_input(d as u32, bary).unwrap();
        assert_eq!(t as usize, (d - n) * 4, "the twin stands for the duplicate");
        let c = mesh.corners(t);
        assert!((c[0] * b[0] + c[1] * b[1] + c[2] * b[2] - p_in).length() < 1e-6);
    }
    assert_eq!(mesh.from_input(raw.triangles.len() as u32, bary), None);
}

#[test]
fn a_fin_is_a_sheet_of_its_own_and_the_surface_stays_one() {
    // A triangle standing on an edge of the icosphere: three faces on that edge.
    let mut raw = test_shapes::icosphere(1.0, 2);
    let [a, b, _] = raw.triangles[0];
    let (pa, pb) = (raw.positions[a as usize], raw.positions[b as usize]);
    raw.positions.push((pa + pb) * 0.75);
    let apex = raw.positions.len() as u32 - 1;
    raw.triangles.push([a, b, apex]);
    let mesh = raw.weld().unwrap();
    assert_eq!(mesh.report().non_manifold_edges, 1);
    assert_eq!(mesh.report().components, 1);
    let sheets = mesh.sheets();
    let fin = sheets[mesh.triangle_count() - 1];
    assert!(
        sheets[..mesh.triangle_count() - 1]
            .iter()
            .all(|&s| s != fin)
    );
    assert!(
        sheets[..mesh.triangle_count() - 1]
            .iter()
            .all(|&s| s == sheets[0])
    );
}
