//! A renderer's triangles on a texture's surface: evaluating by (triangle, barycentrics)
//! instead of by position.
//!
//! A texture state holds the *welded* surface, which differs from the baked model's
//! triangles: welding drops degenerate and duplicate triangles, turns some round to agree
//! with their neighbours, and numbers vertices anew; a generated atlas splits the baked
//! file's vertices at chart seams. What survives all of that is the corners' positions, bit
//! for bit (the weld compares bits), so a model triangle is matched to the welded triangle on
//! the same three positions. A triangle with no match (degenerate, or a model whose positions
//! were rounded on the way) falls back to the closest surface point of the interpolated
//! position: the same answer, found more slowly and, on sheets thinner than the rounding,
//! perhaps on the wrong side.

use crate::SurfaceTexture;
use crate::mesh::NONE;
use glam::Vec3;
use std::collections::HashMap;

/// A model's triangles (world-space corners, in the renderer's numbering and corner order)
/// matched to the triangles of a [`SurfaceTexture`]'s surface.
///
/// ```
/// use sdf_surface::{ModelTriangles, SurfaceOptions, SurfaceTexture, test_shapes};
///
/// let raw = test_shapes::icosphere(1.0, 2);
/// let preset = sdf_core::Preset::builtin("leopard")?;
/// let options = SurfaceOptions { seed: 1, points: Some(200), spacing: None };
/// let texture = SurfaceTexture::build(&raw.weld()?, &preset.spec()?, &options)?;
/// let corners: Vec<_> = raw
///     .triangles
///     .iter()
///     .map(|t| t.map(|i| raw.positions[i as usize]))
///     .collect();
/// let triangles = ModelTriangles::new(&texture, corners);
/// assert_eq!(triangles.matched(), triangles.len());
/// let (t, bary) = triangles.surface_point(&texture, 7, [0.2, 0.3, 0.5]).unwrap();
/// assert!(texture.evaluate(t, bary).is_some());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct ModelTriangles {
    /// Per model triangle: the surface triangle on its corners (`NONE` if none) and the
    /// place of each of its corners there.
    on_surface: Vec<(u32, [u8; 3])>,
    /// The corners of the triangles without a match, by model triangle, in increasing order.
    unmatched: Vec<(u32, [Vec3; 3])>,
}

impl ModelTriangles {
    /// Matches `corners` (one entry per model triangle) to `texture`'s surface.
    pub fn new(texture: &SurfaceTexture, corners: Vec<[Vec3; 3]>) -> ModelTriangles {
        let mesh = texture.mesh();
        let key = sdf_core::weld::key;
        let vertex: HashMap<[u32; 3], u32> = mesh
            .positions()
            .iter()
            .enumerate()
            .map(|(i, &p)| (key(p), i as u32))
            .collect();
        let sorted = |t: [u32; 3]| {
            let mut s = t;
            s.sort_unstable();
            s
        };
        let triangle: HashMap<[u32; 3], u32> = mesh
            .triangles()
            .iter()
            .enumerate()
            .map(|(i, &t)| (sorted(t), i as u32))
            .collect();
        let mut on_surface = Vec::with_capacity(corners.len());
        let mut unmatched = Vec::new();
        for (i, c) in corners.into_iter().enumerate() {
            let found = (|| {
                let v = [
                    *vertex.get(&key(c[0]))?,
                    *vertex.get(&key(c[1]))?,
                    *vertex.get(&key(c[2]))?,
                ];
                let t = *triangle.get(&sorted(v))?;
                let on = mesh.triangles()[t as usize];
                let at = |w: u32| on.iter().position(|&x| x == w).map(|k| k as u8);
                Some((t, [at(v[0])?, at(v[1])?, at(v[2])?]))
            })();
            match found {
                Some(f) => on_surface.push(f),
                None => {
                    on_surface.push((NONE, [0; 3]));
                    unmatched.push((i as u32, c));
                }
            }
        }
        ModelTriangles {
            on_surface,
            unmatched,
        }
    }

    /// Number of model triangles.
    pub fn len(&self) -> usize {
        self.on_surface.len()
    }

    /// Whether there are no model triangles.
    pub fn is_empty(&self) -> bool {
        self.on_surface.is_empty()
    }

    /// Number of model triangles matched exactly to a surface triangle (the rest are
    /// evaluated at the closest surface point of the interpolated position).
    pub fn matched(&self) -> usize {
        self.on_surface.len() - self.unmatched.len()
    }

    /// The surface point (triangle of `texture`'s mesh, barycentrics) of the point `bary`
    /// on model triangle `triangle` (weights of its corners in the order given to
    /// [`ModelTriangles::new`]); `texture` must be the texture they were matched to. `None`
    /// for a triangle out of range or non-finite barycentrics.
    pub fn surface_point(
        &self,
        texture: &SurfaceTexture,
        triangle: u32,
        bary: [f32; 3],
    ) -> Option<(u32, [f32; 3])> {
        if !bary.iter().all(|b| b.is_finite()) {
            return None;
        }
        let &(t, place) = self.on_surface.get(triangle as usize)?;
        if t != NONE {
            let mut out = [0.0; 3];
            for (b, &k) in bary.iter().zip(&place) {
                out[k as usize] = *b;
            }
            return Some((t, out));
        }
        let k = self
            .unmatched
            .binary_search_by_key(&triangle, |u| u.0)
            .expect("every unmatched triangle is listed");
        let [a, b, c] = self.unmatched[k].1;
        texture.closest_surface_point(a * bary[0] + b * bary[1] + c * bary[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SurfaceOptions, test_shapes};

    /// A soup with a degenerate triangle, a duplicate, one wound the other way and seams
    /// split (as a baked atlas has them), against the texture built from it: every
    /// non-degenerate triangle matches, and a point on any of them evaluates as its position.
    #[test]
    fn messy_soups_match_and_agree_with_positions() {
        let ball = test_shapes::icosphere(1.0, 3);
        let mut positions = Vec::new();
        let mut tris: Vec<[u32; 3]> = Vec::new();
        // Every triangle on vertices of its own (split seams everywhere), in reverse order.
        for t in ball.triangles.iter().rev() {
            let base = positions.len() as u32;
            positions.extend(t.map(|i| ball.positions[i as usize]));
            tris.push([base, base + 1, base + 2]);
        }
        tris[5].swap(1, 2);
        let duplicate = tris[9];
        tris.push([duplicate[1], duplicate[0], duplicate[2]]);
        let p = positions[0];
        positions.push(p);
        tris.push([0, positions.len() as u32 - 1, 1]); // degenerate: two corners at one place
        let mesh = crate::TriMesh::new(&positions, &tris).unwrap();
        let preset = sdf_core::Preset::builtin("giraffe").unwrap();
        let options = SurfaceOptions {
            seed: 4,
            points: Some(400),
            spacing: None,
        };
        let texture = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
        let corners: Vec<[Vec3; 3]> = tris
            .iter()
            .map(|t| t.map(|i| positions[i as usize]))
            .collect();
        let model = ModelTriangles::new(&texture, corners.clone());
        assert_eq!(model.len(), tris.len());
        assert_eq!(
            model.matched(),
            tris.len() - 1,
            "all but the degenerate one"
        );
        let bary = [0.2, 0.5, 0.3];
        for (i, c) in corners.iter().enumerate() {
            let (t, b) = model.surface_point(&texture, i as u32, bary).unwrap();
            // The same point in space.
            let [x, y, z] = texture.mesh().corners(t);
            let want = c[0] * bary[0] + c[1] * bary[1] + c[2] * bary[2];
            assert!((x * b[0] + y * b[1] + z * b[2] - want).length() < 1e-6);
            let (got, by_position) = (texture.evaluate(t, b), texture.evaluate_point(want));
            let (got, by_position) = (got.unwrap(), by_position.unwrap());
            assert!((got.field - by_position.field).abs() < 1e-4);
            assert_eq!(got.label, by_position.label);
        }
        assert!(
            model
                .surface_point(&texture, tris.len() as u32, bary)
                .is_none()
        );
        assert!(
            model
                .surface_point(&texture, 0, [f32::NAN, 0.5, 0.5])
                .is_none()
        );
    }
}
