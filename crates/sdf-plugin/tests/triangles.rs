//! Evaluating by triangle and barycentrics through the C ABI (`sdf_mesh_*`), against
//! evaluating at the interpolated position, and the batch calls against the single ones.
//! The baked-file case (triangles as `sdf-bake` writes them, read back with
//! `sdf_model::read`) is `tests/end_to_end.rs`'s, where the bake runs.

use glam::Vec3;
use sdf_plugin::*;
use sdf_surface::{RawMesh, SurfaceOptions, SurfaceTexture, test_shapes};
use std::ffi::{CStr, CString};
use std::path::Path;
use std::ptr::{null, null_mut};

fn last_error() -> String {
    // SAFETY: non-NULL after a failed call: a NUL-terminated string.
    unsafe { CStr::from_ptr(sdf_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn c_path(p: &Path) -> CString {
    CString::new(p.to_str().unwrap()).unwrap()
}

/// A texture baked on `raw` (welded), written as a state file in `dir` and loaded through
/// the ABI, with the Rust texture to compare against.
fn texture_on(dir: &Path, raw: &RawMesh, preset: &str) -> (*mut SdfTexture, SurfaceTexture) {
    let preset = sdf_core::Preset::builtin(preset).unwrap();
    let options = SurfaceOptions {
        seed: 7,
        points: Some(700),
        spacing: None,
    };
    let texture =
        SurfaceTexture::build(&raw.weld().unwrap(), &preset.spec().unwrap(), &options).unwrap();
    let state = dir.join("model.sdfstate");
    std::fs::write(&state, texture.state(&preset).to_bytes()).unwrap();
    // SAFETY: a NUL-terminated path.
    let loaded = unsafe { sdf_texture_load(c_path(&state).as_ptr()) };
    assert!(!loaded.is_null(), "{}", last_error());
    (loaded, texture)
}

/// (triangle, b1, b2) queries spread over the triangles: inside them, and on their edges
/// and corners (`true`), where the triangle given decides (the pattern's map onto the
/// surface graph may step a little there, as it does for the baked texture).
fn queries(triangles: usize) -> Vec<(u32, f32, f32, bool)> {
    (0..triangles as u32)
        .flat_map(|t| {
            let s = (t % 7) as f32 / 7.0;
            [
                (t, 0.2 + 0.1 * s, 0.3, false),
                (t, 0.6, 0.1 + 0.2 * s, false),
                (t, 0.0, 0.0, true),
                (t, s, 1.0 - s, true),
            ]
        })
        .collect()
}

/// The sample at `p` by position through the ABI.
fn at_point(texture: *const SdfTexture, p: Vec3) -> Option<SdfSample> {
    let mut s = SdfSample::default();
    // SAFETY: 3 floats, one sample.
    let hit = unsafe { sdf_texture_evaluate(texture, p.to_array().as_ptr(), &mut s) };
    (hit == 1).then_some(s)
}

/// Whether two samples of (nearly) the same point agree: the position path finds its
/// barycentrics by a closest-point search, so a rounding apart.
fn close(a: &SdfSample, b: &SdfSample) -> bool {
    let near = |x: f32, y: f32| (x - y).abs() < 1e-4;
    (0..3).all(|k| near(a.colour[k], b.colour[k]))
        && near(a.field, b.field)
        && near(a.height, b.height)
        && near(a.roughness, b.roughness)
        && near(a.metallic, b.metallic)
}

/// A renderer's own arrays: every triangle on vertices of its own (split seams
/// everywhere), in another order, some wound the other way. Every triangle maps straight,
/// and (t, b1, b2) gives what the interpolated point gives; the batch call gives the single
/// calls' answers bit for bit; the texture may be freed before the mesh.
#[test]
fn a_renderers_triangles_evaluate_as_their_points() {
    let dir = tempfile::tempdir().unwrap();
    let raw = test_shapes::torus(2.0, 0.7, 40, 20);
    let (texture, rust) = texture_on(dir.path(), &raw, "giraffe");
    let mut positions: Vec<f32> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let mut corners: Vec<[Vec3; 3]> = Vec::new();
    for (i, t) in raw.triangles.iter().enumerate().rev() {
        let mut c = t.map(|v| raw.positions[v as usize]);
        if i % 3 == 0 {
            c.swap(0, 2);
        }
        let base = (positions.len() / 3) as u32;
        positions.extend(c.iter().flat_map(|p| p.to_array()));
        indices.extend([base, base + 1, base + 2]);
        corners.push(c);
    }
    // SAFETY: arrays of the sizes passed; the mesh is freed at the end.
    let mesh = unsafe {
        sdf_mesh_new(
            texture,
            positions.as_ptr(),
            positions.len() / 3,
            indices.as_ptr(),
            corners.len(),
        )
    };
    assert!(!mesh.is_null(), "{}", last_error());
    // SAFETY: a live mesh and texture.
    unsafe {
        assert_eq!(sdf_mesh_triangle_count(mesh), corners.len());
        assert_eq!(sdf_mesh_exact_count(mesh), corners.len());
        assert_eq!(sdf_mesh_primitive_count(mesh), 0);
    }
    let qs = queries(corners.len());
    let mut singles = Vec::new();
    let mut disagree = 0;
    let mut edges = 0;
    for &(t, b1, b2, on_edge) in &qs {
        let mut s = SdfSample::default();
        // SAFETY: a live mesh, one sample.
        let hit = unsafe { sdf_mesh_evaluate(mesh, t, b1, b2, &mut s) };
        assert_eq!(hit, 1);
        singles.push(s);
        let [a, b, c] = corners[t as usize];
        let p = a * (1.0 - b1 - b2) + b * b1 + c * b2;
        let by_point = at_point(texture, p).unwrap();
        if on_edge {
            edges += usize::from(!close(&s, &by_point));
            continue;
        }
        // Inside a triangle the closest-point search finds the same place, a rounding away:
        // a region's edge may pass between the two.
        disagree += usize::from(!close(&s, &by_point) || s.label != by_point.label);
        // Through the ABI, the Rust evaluation, material included.
        let want: SdfSample = rust.evaluate_point(p).unwrap().into();
        assert_eq!(by_point, want);
        for v in [s.height, s.roughness, s.metallic] {
            assert!((0.0..=1.0).contains(&v), "{s:?}");
        }
    }
    let inside = qs.len() / 2;
    eprintln!(
        "inside triangles {disagree} of {inside} differ from the point's; on edges and corners {edges} of {}",
        qs.len() - inside
    );
    assert!(disagree * 1000 <= inside, "{disagree} of {inside}");
    // SAFETY: the texture is not used again; the mesh holds its own reference.
    unsafe { sdf_texture_free(texture) };
    let tris: Vec<u32> = qs.iter().map(|q| q.0).collect();
    let bary: Vec<f32> = qs.iter().flat_map(|q| [q.1, q.2]).collect();
    let mut many = vec![SdfSample::default(); qs.len()];
    let mut hits = vec![7u8; qs.len()];
    // SAFETY: arrays of `qs.len()` entries (two floats each for `bary`).
    let n = unsafe {
        sdf_mesh_evaluate_many(
            mesh,
            qs.len(),
            tris.as_ptr(),
            bary.as_ptr(),
            many.as_mut_ptr(),
            hits.as_mut_ptr(),
        )
    };
    assert_eq!(n, qs.len() as i64);
    assert!(hits.iter().all(|&h| h == 1));
    for (a, b) in many.iter().zip(&singles) {
        assert_eq!(a.colour.map(f32::to_bits), b.colour.map(f32::to_bits));
        assert_eq!(a.field.to_bits(), b.field.to_bits());
        assert_eq!((a.region, a.label), (b.region, b.label));
        assert_eq!(a.height.to_bits(), b.height.to_bits());
    }
    // SAFETY: freed once.
    unsafe { sdf_mesh_free(mesh) };
}

/// `sdf_texture_evaluate_many` gives `sdf_texture_evaluate`'s answers bit for bit,
/// non-finite points included (misses).
#[test]
fn the_point_batch_is_the_single_calls() {
    let dir = tempfile::tempdir().unwrap();
    let (texture, _) = texture_on(dir.path(), &test_shapes::icosphere(1.5, 3), "giraffe");
    let mut points: Vec<Vec3> = (0..300)
        .map(|i| {
            let a = i as f32 * 0.61;
            Vec3::new(a.cos() * a.sin(), (0.9 * a).cos(), a.sin()) * 1.6
        })
        .collect();
    points[17] = Vec3::new(f32::NAN, 0.0, 0.0);
    let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    let mut many = vec![SdfSample::default(); points.len()];
    let mut hits = vec![9u8; points.len()];
    // SAFETY: arrays of `points.len()` entries (three floats each for `flat`).
    let n = unsafe {
        sdf_texture_evaluate_many(
            texture,
            points.len(),
            flat.as_ptr(),
            many.as_mut_ptr(),
            hits.as_mut_ptr(),
        )
    };
    assert_eq!(n, points.len() as i64 - 1);
    assert_eq!(hits[17], 0);
    for (i, p) in points.iter().enumerate() {
        match at_point(texture, *p) {
            Some(s) => {
                assert_eq!(hits[i], 1);
                assert_eq!(s.colour.map(f32::to_bits), many[i].colour.map(f32::to_bits));
                assert_eq!(s.field.to_bits(), many[i].field.to_bits());
                assert_eq!(s.roughness.to_bits(), many[i].roughness.to_bits());
            }
            None => assert!(i == 17),
        }
    }
    // SAFETY: freed once.
    unsafe { sdf_texture_free(texture) };
}

/// A model file with two objects: the mesh numbers its triangles object by object and
/// tells where each primitive starts; a moved model, bad indices and NULLs are refused
/// with a message.
#[test]
fn model_files_and_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let ball = test_shapes::icosphere(1.0, 2);
    let mut both = ball.clone();
    both.append(&ball.clone().translated(Vec3::new(3.0, 0.0, 0.0)));
    let (texture, _) = texture_on(dir.path(), &both, "leopard");
    let obj = |offset: f32| {
        let mut s = String::new();
        for p in &both.positions {
            s += &format!("v {:?} {:?} {:?}\n", p.x + offset, p.y, p.z);
        }
        let half = ball.triangles.len();
        for (i, t) in both.triangles.iter().enumerate() {
            if i == 0 || i == half {
                s += &format!("o part{}\n", i / half);
            }
            s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        s
    };
    std::fs::write(dir.path().join("two.obj"), obj(0.0)).unwrap();
    std::fs::write(dir.path().join("moved.obj"), obj(0.5)).unwrap();
    let two = c_path(&dir.path().join("two.obj"));
    let moved = c_path(&dir.path().join("moved.obj"));
    // SAFETY: live texture, NUL-terminated paths, one output of each kind; freed at the end.
    unsafe {
        let mesh = sdf_mesh_load(texture, two.as_ptr());
        assert!(!mesh.is_null(), "{}", last_error());
        assert_eq!(sdf_mesh_triangle_count(mesh), both.triangles.len());
        assert_eq!(sdf_mesh_primitive_count(mesh), 2);
        let mut p = SdfPrimitive::default();
        assert_eq!(sdf_mesh_primitive(mesh, 1, &mut p), 1);
        assert_eq!(p.first_triangle as usize, ball.triangles.len());
        assert_eq!(p.triangle_count as usize, ball.triangles.len());
        assert_eq!(p.mesh, 1);
        assert_eq!(sdf_mesh_primitive(mesh, 2, &mut p), -1);
        assert!(last_error().contains("no primitive 2"), "{}", last_error());
        // A point on the second ball, by triangle and by position.
        let t = p.first_triangle + 5;
        let mut s = SdfSample::default();
        assert_eq!(sdf_mesh_evaluate(mesh, t, 0.3, 0.3, &mut s), 1);
        let [a, b, c] = both.triangles[t as usize].map(|v| both.positions[v as usize]);
        assert!(close(
            &s,
            &at_point(texture, a * 0.4 + b * 0.3 + c * 0.3).unwrap()
        ));
        // Out of range, non-finite, NULL.
        let n = both.triangles.len() as u32;
        assert_eq!(sdf_mesh_evaluate(mesh, n, 0.3, 0.3, &mut s), -1);
        assert!(last_error().contains(&format!("no triangle {n}")));
        assert_eq!(sdf_mesh_evaluate(mesh, 0, f32::NAN, 0.3, &mut s), -1);
        assert_eq!(sdf_mesh_evaluate(mesh, 0, 0.3, 0.3, null_mut()), -1);
        assert_eq!(sdf_mesh_evaluate(null(), 0, 0.3, 0.3, &mut s), -1);
        let mut hits = [5u8; 2];
        let mut out = [SdfSample::default(); 2];
        let got = sdf_mesh_evaluate_many(
            mesh,
            2,
            [0, n].as_ptr(),
            [0.2f32, 0.2, 0.2, 0.2].as_ptr(),
            out.as_mut_ptr(),
            hits.as_mut_ptr(),
        );
        assert_eq!((got, hits), (1, [1, 0]));
        assert_eq!(
            sdf_mesh_evaluate_many(mesh, 0, null(), null(), null_mut(), null_mut()),
            0
        );
        assert_eq!(
            sdf_mesh_evaluate_many(mesh, 1, null(), null(), out.as_mut_ptr(), null_mut()),
            -1
        );
        sdf_mesh_free(mesh);
        sdf_mesh_free(null_mut());

        // Another model is refused, as sdf_texture_check_model refuses it.
        assert!(sdf_mesh_load(texture, moved.as_ptr()).is_null());
        assert!(last_error().contains("not the model"), "{}", last_error());
        assert!(sdf_mesh_load(texture, null()).is_null());
        assert!(sdf_mesh_load(null(), two.as_ptr()).is_null());
        let missing = c_path(&dir.path().join("none.obj"));
        assert!(sdf_mesh_load(texture, missing.as_ptr()).is_null());
        assert!(last_error().contains("none.obj"), "{}", last_error());
        // Arrays: an index past the vertices, a NaN position.
        let positions = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let mesh = sdf_mesh_new(texture, positions.as_ptr(), 3, [0, 1, 3].as_ptr(), 1);
        assert!(mesh.is_null());
        assert!(last_error().contains("vertex 3"), "{}", last_error());
        let nan = [f32::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        assert!(sdf_mesh_new(texture, nan.as_ptr(), 3, [0, 1, 2].as_ptr(), 1).is_null());
        assert!(last_error().contains("non-finite"), "{}", last_error());
        assert!(sdf_mesh_new(texture, null(), 3, [0, 1, 2].as_ptr(), 1).is_null());
        assert!(sdf_texture_relief_depth(texture) > 0.0);
        assert_eq!(sdf_texture_relief_depth(null()), -1.0);
        sdf_texture_free(texture);
    }
}
