//! Whole-pipeline checks on meshes built here.

use super::*;
use glam::{DVec2, Vec3};

fn grid(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut pos = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            pos.push(Vec3::new(i as f32 / n as f32, j as f32 / n as f32, 0.0));
        }
    }
    let mut tris = Vec::new();
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (pos, tris)
}

/// A cube with separate vertices per face (as an OBJ with face normals would have), each
/// face an `n`x`n` grid, counter-clockwise seen from outside.
fn cube(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    let axes = [Vec3::X, Vec3::Y, Vec3::Z];
    for a in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let normal = axes[a] * sign;
            let u = axes[(a + 1) % 3];
            let v = normal.cross(u);
            let base = pos.len() as u32;
            for j in 0..=n {
                for i in 0..=n {
                    let s = 2.0 * i as f32 / n as f32 - 1.0;
                    let t = 2.0 * j as f32 / n as f32 - 1.0;
                    pos.push(normal + u * s + v * t);
                }
            }
            let id = |i: usize, j: usize| base + (j * (n + 1) + i) as u32;
            for j in 0..n {
                for i in 0..n {
                    tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                    tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
                }
            }
        }
    }
    (pos, tris)
}

/// Icosphere, `levels` subdivisions, shared vertices (sdf-surface's, welded).
fn sphere(levels: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mesh = sdf_surface::test_shapes::icosphere(1.0, levels)
        .weld()
        .expect("an icosphere welds");
    (mesh.positions().to_vec(), mesh.triangles().to_vec())
}

fn uv_up(atlas: &Atlas, v: u32) -> DVec2 {
    let p = atlas.uvs[v as usize].as_dvec2();
    DVec2::new(p.x, 1.0 - p.y)
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Does the closed triangle touch the closed texel square `[x, x+1] x [y, y+1]`?
fn touches(t: [DVec2; 3], x: f64, y: f64) -> bool {
    let lo = t[0].min(t[1]).min(t[2]);
    let hi = t[0].max(t[1]).max(t[2]);
    if hi.x < x || lo.x > x + 1.0 || hi.y < y || lo.y > y + 1.0 {
        return false;
    }
    let sign = cross(t[1] - t[0], t[2] - t[0]).signum();
    let corners = [
        DVec2::new(x, y),
        DVec2::new(x + 1.0, y),
        DVec2::new(x, y + 1.0),
        DVec2::new(x + 1.0, y + 1.0),
    ];
    (0..3).all(|e| {
        let (a, b) = (t[e], t[(e + 1) % 3]);
        corners.iter().any(|&c| sign * cross(b - a, c - a) >= 0.0)
    })
}

/// Everything an atlas must satisfy, whatever the mesh.
fn check(positions: &[Vec3], triangles: &[[u32; 3]], params: &AtlasParams, atlas: &Atlas) {
    assert_eq!(atlas.triangles.len(), triangles.len(), "triangle count");
    assert_eq!(atlas.uvs.len(), atlas.vertex_source.len());
    assert_eq!(atlas.triangle_chart.len(), triangles.len());
    for uv in &atlas.uvs {
        assert!(uv.is_finite() && uv.cmpge(Vec2::ZERO).all() && uv.cmple(Vec2::ONE).all());
    }
    for (t, (out, input)) in atlas.triangles.iter().zip(triangles).enumerate() {
        for j in 0..3 {
            assert_eq!(
                atlas.vertex_source[out[j] as usize], input[j],
                "triangle {t}"
            );
        }
    }
    for &s in &atlas.vertex_source {
        assert!((s as usize) < positions.len());
    }
    // No flips: counter-clockwise with v up, for every triangle in a chart.
    for (t, out) in atlas.triangles.iter().enumerate() {
        let [a, b, c] = out.map(|v| uv_up(atlas, v));
        let area = cross(b - a, c - a);
        if atlas.triangle_chart[t] == u32::MAX {
            assert_eq!(area, 0.0, "collapsed triangle {t} has area");
        } else {
            assert!(area > 0.0, "triangle {t} flipped or collapsed: {area}");
        }
    }
    assert!(atlas.utilisation > 0.0 && atlas.utilisation <= 1.0);
    assert!(atlas.stretch >= 1.0 && atlas.l2_stretch >= 0.99);

    // Overlaps: texel centres (1024^2) strictly inside two triangles.
    let n = 1024usize;
    let mut hits = vec![0u8; n * n];
    for out in &atlas.triangles {
        let t = out.map(|v| uv_up(atlas, v) * n as f64);
        let lo = t[0].min(t[1]).min(t[2]);
        let hi = t[0].max(t[1]).max(t[2]);
        for y in (lo.y.floor().max(0.0) as usize)..(hi.y.ceil() as usize).min(n) {
            for x in (lo.x.floor().max(0.0) as usize)..(hi.x.ceil() as usize).min(n) {
                let p = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let inside = (0..3).all(|e| cross(t[(e + 1) % 3] - t[e], p - t[e]) > 1e-9);
                if inside {
                    hits[y * n + x] += 1;
                }
            }
        }
    }
    let doubles = hits.iter().filter(|&&h| h > 1).count();
    assert_eq!(doubles, 0, "{doubles} texels covered twice");

    // Padding: conservative footprints at the atlas resolution, then no texel of another
    // chart within `padding` texels.
    let r = params.resolution as usize;
    let mut owner = vec![u32::MAX; r * r];
    for (t, out) in atlas.triangles.iter().enumerate() {
        let chart = atlas.triangle_chart[t];
        if chart == u32::MAX {
            continue;
        }
        let tri = out.map(|v| uv_up(atlas, v) * r as f64);
        let lo = tri[0].min(tri[1]).min(tri[2]);
        let hi = tri[0].max(tri[1]).max(tri[2]);
        for y in (lo.y.floor().max(0.0) as usize)..=(hi.y.floor() as usize).min(r - 1) {
            for x in (lo.x.floor().max(0.0) as usize)..=(hi.x.floor() as usize).min(r - 1) {
                if touches(tri, x as f64, y as f64) {
                    let o = &mut owner[y * r + x];
                    assert!(*o == u32::MAX || *o == chart, "charts share texel {x},{y}");
                    *o = chart;
                }
            }
        }
    }
    let p = params.padding as i64;
    for y in 0..r as i64 {
        for x in 0..r as i64 {
            let c = owner[(y * r as i64 + x) as usize];
            if c == u32::MAX {
                continue;
            }
            for yy in (y - p).max(0)..=(y + p).min(r as i64 - 1) {
                for xx in (x - p).max(0)..=(x + p).min(r as i64 - 1) {
                    let d = owner[(yy * r as i64 + xx) as usize];
                    assert!(
                        d == u32::MAX || d == c,
                        "charts {c} and {d} closer than {p} texels at {x},{y}"
                    );
                }
            }
        }
    }
}

fn small() -> AtlasParams {
    AtlasParams {
        resolution: 512,
        padding: 4,
        ..Default::default()
    }
}

#[test]
fn flat_grid_is_one_chart_without_stretch() {
    let (pos, tris) = grid(16);
    let params = small();
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert_eq!(atlas.charts, 1);
    assert!(atlas.stretch < 1.0001, "stretch {}", atlas.stretch);
    assert!(atlas.l2_stretch < 1.0001, "L2 {}", atlas.l2_stretch);
    // A square chart in a square atlas fills most of it.
    assert!(atlas.utilisation > 0.9, "utilisation {}", atlas.utilisation);
    // Nothing to split: one output vertex per input vertex.
    assert_eq!(atlas.uvs.len(), pos.len());
}

#[test]
fn a_chart_too_large_for_one_solve_is_cut() {
    // 2 × 130² = 33,800 coplanar triangles: one chart by normals, more than
    // MAX_CHART_TRIANGLES, so it is cut into pieces that each fit one solve.
    let (pos, tris) = grid(130);
    let params = AtlasParams {
        resolution: 1024,
        ..small()
    };
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert!(atlas.charts >= 2, "{} charts", atlas.charts);
    let mut sizes = vec![0usize; atlas.charts];
    for &c in &atlas.triangle_chart {
        sizes[c as usize] += 1;
    }
    assert!(sizes.iter().all(|&n| n <= MAX_CHART_TRIANGLES), "{sizes:?}");
    // Cut, not shattered: flat pieces, few of them.
    assert!(atlas.charts <= 4, "{} charts", atlas.charts);
    assert!(atlas.stretch < 1.0001, "stretch {}", atlas.stretch);
}

#[test]
fn folded_sheet_unfolds_without_stretch() {
    // Developable: a grid folded by 50 degrees is one chart that LSCM flattens exactly.
    let (mut pos, tris) = grid(16);
    let (s, c) = 50f32.to_radians().sin_cos();
    for p in &mut pos {
        if p.x > 0.5 {
            let d = p.x - 0.5;
            *p = Vec3::new(0.5 + d * c, p.y, d * s);
        }
    }
    let params = small();
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert_eq!(atlas.charts, 1);
    assert!(atlas.stretch < 1.001, "stretch {}", atlas.stretch);
}

#[test]
fn cube_with_split_vertices() {
    let (pos, tris) = cube(4);
    let params = small();
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    // Welding joins the faces, but each face is flat and bounded by 90-degree creases.
    assert_eq!(atlas.charts, 6);
    assert!(atlas.stretch < 1.001, "stretch {}", atlas.stretch);
}

#[test]
fn sphere_is_valid() {
    let (pos, tris) = sphere(3);
    let params = small();
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert!(atlas.charts > 1);
    assert!(atlas.stretch < 1.1, "stretch {}", atlas.stretch);
    assert!(atlas.utilisation > 0.5, "utilisation {}", atlas.utilisation);
}

#[test]
fn resolution_off_the_word_size_is_valid() {
    // 300 texels is not a multiple of the packer's 64-texel words.
    let (pos, tris) = sphere(2);
    let params = AtlasParams {
        resolution: 300,
        padding: 3,
        ..Default::default()
    };
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert!(atlas.utilisation > 0.4, "utilisation {}", atlas.utilisation);
}

#[test]
fn deterministic_across_runs_and_thread_counts() {
    let (pos, tris) = sphere(3);
    let params = small();
    let a = generate(&pos, &tris, &params).unwrap();
    let b = generate(&pos, &tris, &params).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let c = pool.install(|| generate(&pos, &tris, &params).unwrap());
    let bits = |x: &Atlas| {
        x.uvs
            .iter()
            .map(|v| v.to_array().map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    for other in [&b, &c] {
        assert_eq!(bits(&a), bits(other));
        assert_eq!(a.vertex_source, other.vertex_source);
        assert_eq!(a.triangles, other.triangles);
        assert_eq!(a.charts, other.charts);
        assert_eq!(a.utilisation.to_bits(), other.utilisation.to_bits());
        assert_eq!(a.stretch.to_bits(), other.stretch.to_bits());
    }
}

#[test]
fn degenerate_triangles_get_valid_uvs() {
    let (mut pos, mut tris) = grid(8);
    let n = pos.len() as u32;
    // Repeated index, a collinear sliver along the grid's edge, and a lone point-triangle.
    tris.push([0, 0, 1]);
    pos.push(Vec3::new(0.5, 0.0, 0.0));
    tris.push([0, 1, n]);
    pos.push(Vec3::new(5.0, 5.0, 5.0));
    tris.push([n + 1, n + 1, n + 1]);
    let params = small();
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    let k = tris.len();
    assert!(atlas.triangle_chart[k - 3..].iter().all(|&c| c == u32::MAX));
    assert_eq!(atlas.charts, 1);
}

#[test]
fn non_manifold_fin_is_cut() {
    // Three quads sharing the edge x = 0, z = 0 (a "book" with three pages).
    let mut pos = vec![Vec3::ZERO, Vec3::Y];
    let mut tris = Vec::new();
    for dir in [Vec3::X, Vec3::Z, -Vec3::X] {
        let b = pos.len() as u32;
        pos.push(dir);
        pos.push(dir + Vec3::Y);
        tris.push([0, b, b + 1]);
        tris.push([0, b + 1, 1]);
    }
    let params = small();
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert_eq!(atlas.charts, 3);
}

#[test]
fn many_small_charts_are_tiled_validly() {
    // 2,500 separate triangles of varied size: more charts than are placed one by one.
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for i in 0..2500u32 {
        let o = Vec3::new((i % 50) as f32 * 3.0, (i / 50) as f32 * 3.0, (i % 7) as f32);
        let s = 0.5 + (i % 5) as f32 * 0.4;
        let b = pos.len() as u32;
        pos.extend([o, o + Vec3::X * s, o + Vec3::new(0.3, 1.0, 0.2) * s]);
        tris.push([b, b + 1, b + 2]);
    }
    let params = AtlasParams {
        resolution: 512,
        padding: 2,
        ..Default::default()
    };
    let atlas = generate(&pos, &tris, &params).unwrap();
    check(&pos, &tris, &params, &atlas);
    assert_eq!(atlas.charts, 2500);
    assert!(atlas.stretch < 1.0001);
}

#[test]
fn bad_input_is_reported() {
    let p = AtlasParams::default();
    assert_eq!(generate(&[], &[], &p).unwrap_err(), Error::EmptyMesh);
    assert_eq!(
        generate(&[Vec3::ZERO; 3], &[], &p).unwrap_err(),
        Error::EmptyMesh
    );
    let nan = [Vec3::ZERO, Vec3::X, Vec3::new(f32::NAN, 0.0, 0.0)];
    assert_eq!(
        generate(&nan, &[[0, 1, 2]], &p).unwrap_err(),
        Error::NonFinitePosition { vertex: 2 }
    );
    let e = generate(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[[0, 1, 3]], &p).unwrap_err();
    assert_eq!(
        e,
        Error::IndexOutOfRange {
            triangle: 0,
            index: 3,
            vertices: 3
        }
    );
    assert!(e.to_string().starts_with("index out of range"));
    let tiny = AtlasParams {
        resolution: 8,
        padding: 4,
        ..Default::default()
    };
    let (pos, tris) = sphere(2);
    assert!(matches!(
        generate(&pos, &tris, &tiny),
        Err(Error::DoesNotFit { .. })
    ));
}

#[test]
fn duplicated_faces_share_their_twins_place() {
    let (pos, tris) = sphere(3);
    let params = small();
    let clean = generate(&pos, &tris, &params).unwrap();
    // Every fifth face again, alternately as it was and turned round (double-sided faces).
    let mut doubled = tris.clone();
    let twins: Vec<usize> = (0..tris.len()).step_by(5).collect();
    for (i, &t) in twins.iter().enumerate() {
        let [a, b, c] = tris[t];
        doubled.push(if i % 2 == 0 { [a, b, c] } else { [a, c, b] });
    }
    let atlas = generate(&pos, &doubled, &params).unwrap();
    // The duplicates change nothing else: the same charts, the same layout.
    assert_eq!(atlas.charts, clean.charts);
    assert_eq!(atlas.utilisation.to_bits(), clean.utilisation.to_bits());
    let uv = |a: &Atlas, t: usize| a.triangles[t].map(|v| a.uvs[v as usize]);
    for t in 0..tris.len() {
        assert_eq!(uv(&atlas, t), uv(&clean, t), "triangle {t}");
    }
    // Each duplicate's corners sit where its twin's same vertices do.
    for (i, &t) in twins.iter().enumerate() {
        let d = tris.len() + i;
        assert_eq!(atlas.triangle_chart[d], atlas.triangle_chart[t]);
        for (k, &v) in doubled[d].iter().enumerate() {
            let j = tris[t].iter().position(|&w| w == v).unwrap();
            assert_eq!(uv(&atlas, d)[k], uv(&atlas, t)[j]);
        }
    }
}

/// A bumpy closed surface: many charts of irregular outline, like a scanned model.
fn blob(levels: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (mut pos, tris) = sphere(levels);
    for p in &mut pos {
        let bump = (9.0 * p.x).sin() * (7.0 * p.y).sin() * (5.0 * p.z + 1.0).sin();
        *p *= 1.0 + 0.25 * bump;
    }
    (pos, tris)
}

#[test]
fn bumpy_blob_packs_without_overlap_above_a_utilisation_bound() {
    let (pos, tris) = blob(4);
    let params = AtlasParams {
        resolution: 1024,
        padding: 4,
        ..Default::default()
    };
    let atlas = generate(&pos, &tris, &params).unwrap();
    // In [0,1]², no flips, no texel shared, `padding` texels between charts.
    eprintln!(
        "blob: {} charts, utilisation {:.3}",
        atlas.charts, atlas.utilisation
    );
    check(&pos, &tris, &params, &atlas);
    assert!(atlas.charts >= 10, "{} charts", atlas.charts);
    // Utilisation is area-based: the UV area of the chart triangles over the square's.
    let area: f64 = (atlas.triangles.iter())
        .map(|t| {
            let [a, b, c] = t.map(|v| uv_up(&atlas, v));
            0.5 * cross(b - a, c - a).abs()
        })
        .sum();
    assert!(
        (area - atlas.utilisation as f64).abs() < 1e-4,
        "{area} vs {}",
        atlas.utilisation
    );
    // 0.578 when written (59 charts).
    assert!(
        atlas.utilisation > 0.55,
        "utilisation {}",
        atlas.utilisation
    );
}

#[test]
fn coarse_segmentation_covers_the_mesh_with_connected_charts() {
    // Clusters of 20 triangles (the path meshes above 131k triangles take), on a blob
    // small enough for a debug build.
    let (pos, tris) = blob(5);
    let mesh = Mesh::build(&pos, &tris).unwrap();
    let cos_max = 65f64.to_radians().cos();
    let coarse = charts::segment_at(&mesh, cos_max, 1024);
    let fine = charts::segment_at(&mesh, cos_max, usize::MAX);
    let mut seen = vec![0u32; tris.len()];
    for chart in &coarse {
        for &t in chart {
            seen[t as usize] += 1;
        }
        // Connected through chart edges.
        let patch = charts::Patch::new(&mesh, chart.clone());
        let mut reached = vec![false; chart.len()];
        let mut stack = vec![0u32];
        reached[0] = true;
        while let Some(t) = stack.pop() {
            for &u in &patch.adj[t as usize] {
                if u != NONE && !reached[u as usize] {
                    reached[u as usize] = true;
                    stack.push(u);
                }
            }
        }
        assert!(reached.iter().all(|&r| r), "a chart in pieces");
    }
    for (t, &n) in seen.iter().enumerate() {
        assert_eq!(n, u32::from(!mesh.degenerate[t]), "triangle {t}");
    }
    // About as many charts as segmenting the triangles themselves.
    let (c, f) = (coarse.len(), fine.len());
    assert!(
        2 * c >= f && c <= 2 * f,
        "{c} charts on clusters, {f} on triangles"
    );
}
