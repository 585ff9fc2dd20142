//! A quick look at a pattern on a model: an orthographic z-buffer render that evaluates the
//! surface texture directly at every visible point, with simple diffuse shading. Not the
//! viewer (that is a path tracer); a check that needs no UVs and shows seams if there are any.

use glam::{Vec2, Vec3};
use rayon::prelude::*;
use sdf_surface::{SurfaceTexture, TriMesh};

/// Renders `size × size` pixels of `mesh` seen from `azimuth`/`elevation` (degrees).
pub fn render(
    mesh: &TriMesh,
    surface: &SurfaceTexture,
    size: usize,
    azimuth: f32,
    elevation: f32,
) -> Vec<[u8; 3]> {
    let (az, el) = (azimuth.to_radians(), elevation.to_radians());
    let view = Vec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos()); // towards the camera
    let right = Vec3::Y.cross(view).normalize_or(Vec3::X);
    let up = view.cross(right);
    let (lo, hi) = mesh.bounding_box();
    let centre = (lo + hi) * 0.5;
    let radius = (hi - lo).length() * 0.5;
    let to_screen = |p: Vec3| {
        let d = p - centre;
        let s = Vec2::new(d.dot(right), -d.dot(up)) / (2.0 * radius) + 0.5;
        (s * size as f32, d.dot(view))
    };
    let screen: Vec<(Vec2, f32)> = mesh.positions().iter().map(|&p| to_screen(p)).collect();
    // Z-buffer of (depth, triangle, barycentric), row by row in parallel.
    let mut rows: Vec<Vec<(f32, u32, [f32; 3])>> =
        vec![vec![(f32::MIN, u32::MAX, [0.0; 3]); size]; size];
    rows.par_iter_mut().enumerate().for_each(|(y, row)| {
        let py = y as f32 + 0.5;
        for (t, tri) in mesh.triangles().iter().enumerate() {
            let [(a, za), (b, zb), (c, zc)] = tri.map(|v| screen[v as usize]);
            if py < a.y.min(b.y).min(c.y) || py > a.y.max(b.y).max(c.y) {
                continue;
            }
            let x0 = (a.x.min(b.x).min(c.x) - 0.5).ceil().max(0.0) as usize;
            let x1 = ((a.x.max(b.x).max(c.x) - 0.5).floor()).min(size as f32 - 1.0);
            if x1 < x0 as f32 {
                continue;
            }
            for (x, px) in row.iter_mut().enumerate().take(x1 as usize + 1).skip(x0) {
                let bary = sdf_core::barycentric(a, b, c, Vec2::new(x as f32 + 0.5, py));
                if bary.iter().all(|&w| w >= 0.0) {
                    let z = bary[0] * za + bary[1] * zb + bary[2] * zc;
                    if z > px.0 {
                        *px = (z, t as u32, bary);
                    }
                }
            }
        }
    });
    let light = (view + up * 0.6 + right * 0.3).normalize();
    rows.par_iter()
        .flat_map_iter(|row| {
            row.iter().map(|&(_, t, bary)| {
                if t == u32::MAX {
                    return [245, 245, 245];
                }
                let n = mesh
                    .smooth_normal(t, bary)
                    .unwrap_or(mesh.normals()[t as usize]);
                let shade = 0.35 + 0.65 * n.dot(light).abs();
                let c = surface
                    .evaluate(t, bary)
                    .map_or([1.0, 0.0, 1.0], |s| s.colour);
                c.map(|x| sdf_core::encode_srgb8(x * shade))
            })
        })
        .collect()
}
