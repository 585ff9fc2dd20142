//! Points on a mesh surface: where they are, which ones face each other, and moving them
//! along the surface across triangle edges. Shared by the relaxation, the rims and the
//! quality figures, so that none of them imports another for these.

use glam::Vec3;
use rayon::prelude::*;

use crate::mesh::{NONE, TriMesh};

/// A point on a mesh surface: a triangle and barycentric coordinates within it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Index of the triangle in [`TriMesh::triangles`].
    pub triangle: u32,
    /// Barycentric weights of the triangle's three corners (non-negative, summing to 1).
    pub bary: [f32; 3],
}

impl SurfacePoint {
    /// Position in space, or `None` if the triangle is not in `mesh`.
    pub fn position(&self, mesh: &TriMesh) -> Option<Vec3> {
        if (self.triangle as usize) < mesh.triangle_count() {
            Some(position(mesh, self.triangle, self.bary))
        } else {
            None
        }
    }
}

/// Position from barycentric coordinates (the triangle index must be valid).
#[inline]
pub(crate) fn position(mesh: &TriMesh, t: u32, bary: [f32; 3]) -> Vec3 {
    let [a, b, c] = mesh.corners(t);
    a * bary[0] + b * bary[1] + c * bary[2]
}

/// Smooth normal at a point (the triangle index must be valid).
#[inline]
pub(crate) fn smooth_normal(mesh: &TriMesh, t: u32, bary: [f32; 3]) -> Vec3 {
    mesh.smooth_normal(t, bary).unwrap_or(Vec3::Z)
}

/// Positions and smooth normals of `points`.
pub(crate) fn positions_normals(mesh: &TriMesh, points: &[SurfacePoint]) -> Vec<[Vec3; 2]> {
    points
        .par_iter()
        .map(|p| {
            [
                position(mesh, p.triangle, p.bary),
                smooth_normal(mesh, p.triangle, p.bary),
            ]
        })
        .collect()
}

/// Below this cosine between two triangle normals, points do not interact at all: they are on
/// opposite sides of a thin part (the two faces of a slab, across a leg). The quality figures
/// use the same rule, so that they measure what the relaxation aims at.
pub(crate) const FACING_CUTOFF: f32 = -0.75;
/// From this cosine up, points interact fully. Between the two the weight rises linearly, so
/// that points crossing a sharp rim (e.g. a hoof's sole, at about 110°) see their neighbours
/// fade in and out instead of jumping, which would make them oscillate across the rim.
const FACING_FULL: f32 = -0.25;

/// Weight of the interaction between points on triangles whose normals have cosine `dot`.
#[inline]
pub(crate) fn facing_weight(dot: f32) -> f32 {
    ((dot - FACING_CUTOFF) / (FACING_FULL - FACING_CUTOFF)).clamp(0.0, 1.0)
}

/// Cap on edge crossings in one walk, against ping-pong at vertices.
const MAX_CROSSINGS: usize = 64;

/// Barycentric change for a displacement `v` in the plane of the triangle `[a, b, c]` (the
/// out-of-plane part of `v` is ignored by the least-squares solve).
#[inline]
fn bary_delta([a, b, c]: [Vec3; 3], v: Vec3) -> Option<[f32; 3]> {
    let (e1, e2) = (b - a, c - a);
    let (d00, d01, d11) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let denom = d00 * d11 - d01 * d01;
    if denom.is_nan() || denom <= 0.0 {
        return None;
    }
    let (v1, v2) = (v.dot(e1), v.dot(e2));
    let beta = (d11 * v1 - d01 * v2) / denom;
    let gamma = (d00 * v2 - d01 * v1) / denom;
    Some([-beta - gamma, beta, gamma])
}

/// Clamps barycentric weights to be non-negative and sum to one.
#[inline]
fn normalize_bary(b: [f32; 3]) -> [f32; 3] {
    let b = b.map(|x| x.max(0.0));
    let s = b[0] + b[1] + b[2];
    if s > 0.0 {
        b.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// Moves a surface point by the displacement `disp` (tangent to its triangle) along the
/// surface: straight within a triangle up to an edge, then on in the neighbouring triangle
/// with the remaining displacement rotated about the shared edge into that triangle's plane
/// (unfolding). Stops at boundary and non-manifold edges.
pub(crate) fn walk(mesh: &TriMesh, mut t: u32, bary: [f32; 3], mut disp: Vec3) -> (u32, [f32; 3]) {
    let mut lambda = normalize_bary(bary);
    let tris = mesh.triangles();
    let adjacency = mesh.adjacency();
    let positions = mesh.positions();
    for _ in 0..MAX_CROSSINGS {
        let corners = mesh.corners(t);
        let Some(dl) = bary_delta(corners, disp) else {
            break;
        };
        // Earliest edge crossing along the move: the first weight to reach zero.
        let mut exit = None;
        let mut s_exit = 1.0f32;
        for k in 0..3 {
            if dl[k] < 0.0 {
                let s = (-lambda[k] / dl[k]).max(0.0);
                if s < s_exit {
                    s_exit = s;
                    exit = Some(k);
                }
            }
        }
        let Some(k) = exit else {
            lambda = normalize_bary([0, 1, 2].map(|m| lambda[m] + dl[m]));
            break;
        };
        let mut at_edge = [0, 1, 2].map(|m| lambda[m] + s_exit * dl[m]);
        at_edge[k] = 0.0;
        lambda = normalize_bary(at_edge);
        let next = adjacency[t as usize][k];
        if next == NONE {
            break;
        }
        disp *= 1.0 - s_exit;
        // The shared edge runs from u to w; carry their weights over to the next triangle.
        let tri = tris[t as usize];
        let (u, w) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let (lu, lw) = (lambda[(k + 1) % 3], lambda[(k + 2) % 3]);
        let ntri = tris[next as usize];
        let mut nl = [0.0f32; 3];
        let mut opposite = 0;
        for m in 0..3 {
            if ntri[m] == u {
                nl[m] = lu;
            } else if ntri[m] == w {
                nl[m] = lw;
            } else {
                opposite = m;
            }
        }
        // Rotate the rest of the move about the edge: keep the along-edge part, and turn the
        // across-edge part to point into the next triangle, preserving length.
        let (pu, pw) = (positions[u as usize], positions[w as usize]);
        let e = (pw - pu).normalize_or_zero();
        let along = disp.dot(e);
        let across = (disp - along * e).length();
        let to_opp = positions[ntri[opposite] as usize] - pu;
        let inward = (to_opp - to_opp.dot(e) * e).normalize_or_zero();
        disp = along * e + across * inward;
        t = next;
        lambda = nl;
    }
    (t, lambda)
}
