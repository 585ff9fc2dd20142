//! Queries: mapping input-surface points onto the graph through per-face projection planes,
//! gathered into lane blocks around every graph vertex.

use glam::Vec3;

use super::{GraphLocation, SurfaceGraph};
use crate::mesh::NONE;
use crate::refine::{clamp_bary, descend, descend_many};

/// A located point counts as inside a graph face when all its barycentrics are at least
/// `-LOCATE_EPS`.
const LOCATE_EPS: f32 = 1e-4;

/// Projection of a point onto a face plane in three dot products: for `d = p − origin`,
/// the barycentrics of corners 1 and 2 are `d · gv` and `d · gw`, the plane distance `d · n`.
#[derive(Debug, Clone, Copy)]
pub(super) struct FacePlane {
    origin: Vec3,
    gv: Vec3,
    gw: Vec3,
    n: Vec3,
}

impl FacePlane {
    /// `None` for a degenerate face (never located into).
    pub(super) fn new([a, b, c]: [Vec3; 3]) -> Option<FacePlane> {
        let (e1, e2) = (b - a, c - a);
        let n = e1.cross(e2);
        let nn = n.length_squared();
        if nn <= 0.0 || !nn.is_finite() {
            return None;
        }
        // (d × e2) · n = d · (e2 × n) and (e1 × d) · n = d · (n × e1).
        Some(FacePlane {
            origin: a,
            gv: e2.cross(n) / nn,
            gw: n.cross(e1) / nn,
            n: n / nn.sqrt(),
        })
    }

    /// The plane of a degenerate face: every result is NaN, so it never wins.
    pub(super) const DEGENERATE: FacePlane = FacePlane {
        origin: Vec3::ZERO,
        gv: Vec3::NAN,
        gw: Vec3::NAN,
        n: Vec3::ZERO,
    };

    /// Barycentrics of the projection of `p` and its signed distance to the plane.
    #[inline]
    fn project(&self, p: Vec3) -> ([f32; 3], f32) {
        let d = p - self.origin;
        let (v, w, h) = (d.dot(self.gv), d.dot(self.gw), d.dot(self.n));
        ([1.0 - v - w, v, w], h)
    }

    /// [`locate_key`] of `p` against face `f` (this plane).
    #[inline]
    fn key(&self, f: u32, p: Vec3) -> u64 {
        let (b, h) = self.project(p);
        locate_key(b[0].min(b[1]).min(b[2]), h, f)
    }
}

/// Faces per [`PlaneBlock`]: graph vertices have 4 to 8 faces almost everywhere.
pub(super) const LANES: usize = 8;

/// The [`FacePlane`]s of up to [`LANES`] faces, component by component, so that
/// [`SurfaceGraph::locate`] tests them together (four at a time with SSE2 on x86-64). Unused
/// lanes hold a degenerate plane and face [`NONE`].
#[derive(Debug, Clone, Copy)]
pub(super) struct PlaneBlock {
    origin: [[f32; LANES]; 3],
    gv: [[f32; LANES]; 3],
    gw: [[f32; LANES]; 3],
    n: [[f32; LANES]; 3],
    face: [u32; LANES],
}

impl PlaneBlock {
    pub(super) fn new(faces: &[u32], planes: &[FacePlane]) -> PlaneBlock {
        let mut block = PlaneBlock {
            origin: [[0.0; LANES]; 3],
            gv: [[f32::NAN; LANES]; 3],
            gw: [[f32::NAN; LANES]; 3],
            n: [[0.0; LANES]; 3],
            face: [NONE; LANES],
        };
        for (i, &f) in faces.iter().enumerate() {
            let pl = &planes[f as usize];
            for c in 0..3 {
                block.origin[c][i] = pl.origin[c];
                block.gv[c][i] = pl.gv[c];
                block.gw[c][i] = pl.gw[c];
                block.n[c][i] = pl.n[c];
            }
            block.face[i] = f;
        }
        block
    }

    /// The smallest [`locate_key`] of `p` over the block's faces.
    #[inline]
    fn best_key(&self, p: Vec3) -> u64 {
        #[cfg(target_arch = "x86_64")]
        let rank = self.ranks_sse2(p);
        #[cfg(not(target_arch = "x86_64"))]
        let rank = self.ranks(p);
        let top = rank.iter().copied().min().unwrap_or(u32::MAX);
        let face = (0..LANES)
            .map(|i| if rank[i] == top { self.face[i] } else { NONE })
            .min()
            .unwrap_or(NONE);
        ((top as u64) << 32) | face as u64
    }

    /// [`locate_rank`] of `p` in every lane: the same arithmetic as [`FacePlane::key`], so
    /// the same bits.
    #[cfg(any(not(target_arch = "x86_64"), test))]
    fn ranks(&self, p: Vec3) -> [u32; LANES] {
        std::array::from_fn(|i| {
            let g = |a: &[[f32; LANES]; 3]| Vec3::new(a[0][i], a[1][i], a[2][i]);
            let d = p - g(&self.origin);
            let (v, w, h) = (d.dot(g(&self.gv)), d.dot(g(&self.gw)), d.dot(g(&self.n)));
            locate_rank((1.0 - v - w).min(v).min(w), h)
        })
    }

    /// [`PlaneBlock::ranks`] with SSE2 (see `simd`).
    #[cfg(target_arch = "x86_64")]
    #[inline]
    fn ranks_sse2(&self, p: Vec3) -> [u32; LANES] {
        crate::simd::locate_ranks_sse2([&self.origin, &self.gv, &self.gw, &self.n], p, LOCATE_EPS)
    }
}

/// Order of candidates in [`SurfaceGraph::locate`] as one integer, smaller is better: faces
/// the point projects into (smallest barycentric `m ≥ −ε`) by distance `|h|` to their plane,
/// then the others by how far outside they are (`−m`, flagged by the top bit), then
/// degenerate faces (`u32::MAX`). Both quantities are non-negative, so their bit patterns
/// order like their values; the face index in the low half breaks ties.
#[inline]
fn locate_rank(m: f32, h: f32) -> u32 {
    // For m < −ε the bits of m are those of −m with the top bit set.
    if m >= -LOCATE_EPS {
        h.abs().to_bits()
    } else if m < -LOCATE_EPS {
        m.to_bits()
    } else {
        u32::MAX
    }
}

/// [`locate_rank`] with the face index below it.
#[inline]
fn locate_key(m: f32, h: f32, f: u32) -> u64 {
    ((locate_rank(m, h) as u64) << 32) | f as u64
}

impl SurfaceGraph {
    /// Maps the input-surface point `(triangle, bary)` to the graph surface: the graph face
    /// holding its projection, barycentrics there and the projected position. `None` if the
    /// triangle is not part of the input mesh or no graph face is near (a component without
    /// points).
    ///
    /// Candidates are the faces around the owners of the point's refined triangle; the first
    /// one whose barycentrics are all `≥ −ε` wins, the nearest plane breaking ties (where a
    /// point projects into two faces over a convex fold). Where it projects into none (a
    /// concave fold) the face neighbours are tried too, then the face with the largest
    /// minimum barycentric wins and the coordinates are clamped onto it. No allocation;
    /// safe to call from many threads.
    pub fn locate(&self, triangle: u32, bary: [f32; 3]) -> Option<GraphLocation> {
        if triangle as usize >= self.roots {
            return None;
        }
        let (ft, fb) = descend(&self.tree, triangle, bary);
        self.locate_refined(ft, fb)
    }

    /// [`locate`](Self::locate) for many points, with the same result for each, faster: the
    /// descents into the refined mesh run interleaved.
    pub fn locate_many(&self, queries: &[(u32, [f32; 3])], out: &mut [Option<GraphLocation>]) {
        assert_eq!(queries.len(), out.len(), "one output per query");
        if self.roots == 0 {
            out.fill(None);
            return;
        }
        // Triangles outside the input go down the first tree and are answered `None` below.
        let valid: Vec<(u32, [f32; 3])> = queries
            .iter()
            .map(|&(t, b)| {
                if (t as usize) < self.roots {
                    (t, b)
                } else {
                    (0, b)
                }
            })
            .collect();
        let mut leaves = vec![(0u32, [0.0f32; 3]); queries.len()];
        descend_many(&self.tree, &valid, &mut leaves);
        for ((o, &(t, _)), &(ft, fb)) in out.iter_mut().zip(queries).zip(&leaves) {
            *o = if (t as usize) < self.roots {
                self.locate_refined(ft, fb)
            } else {
                None
            };
        }
    }

    /// [`locate`](Self::locate) from the refined triangle `ft` holding the point and its
    /// barycentrics `fb` there.
    fn locate_refined(&self, ft: u32, fb: [f32; 3]) -> Option<GraphLocation> {
        let corners = self.refined.get(ft as usize)?;
        let owners = corners.map(|v| self.owner[v as usize]);
        // The input position, rebuilt from the refined triangle (the same flat surface).
        let p = self.refined_point(ft, fb);

        // Candidates are ranked by one integer key (see `locate_rank`), so the winner is the
        // smallest key, whatever order the candidates come in.
        let distinct = |k: usize| owners[k] != NONE && !owners[..k].contains(&owners[k]);
        let mut best = u64::MAX;
        for k in (0..3).filter(|&k| distinct(k)) {
            let o = owners[k] as usize;
            for block in
                &self.fan_blocks[self.fan_start[o] as usize..self.fan_start[o + 1] as usize]
            {
                best = best.min(block.best_key(p));
            }
        }
        if best >> 63 != 0 {
            // Inside none of them: try their neighbours too.
            for k in (0..3).filter(|&k| distinct(k)) {
                for &f in self.mesh.vertex_faces(owners[k]) {
                    for g in self.mesh.face_neighbors(f) {
                        if g != sdf_core::NO_FACE {
                            best = best.min(self.planes[g as usize].key(g, p));
                        }
                    }
                }
            }
        }
        if best >> 32 == u32::MAX as u64 {
            return None;
        }
        let face = best as u32;
        let b = clamp_bary(self.planes[face as usize].project(p).0);
        let [a, bb, c] = self.mesh.triangle(face);
        Some(GraphLocation {
            face,
            bary: b,
            position: a * b[0] + bb * b[1] + c * b[2],
        })
    }

    fn refined_point(&self, ft: u32, b: [f32; 3]) -> Vec3 {
        // Midpoint refinement keeps the input surface, so this is the input point.
        let t = self.refined[ft as usize];
        let [a, bb, c] = t.map(|v| self.refined_pos[v as usize]);
        a * b[0] + bb * b[1] + c * b[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane-wise ranks (portable and SSE2) agree bit for bit with the one-face key, also
    /// for degenerate faces, empty lanes and points far outside.
    #[test]
    fn block_ranks_match_face_keys() {
        let corners = [
            [Vec3::ZERO, Vec3::X, Vec3::Y],
            [Vec3::X, Vec3::new(1.0, 1.0, 0.3), Vec3::Y],
            [Vec3::ZERO, Vec3::Y, Vec3::new(-0.7, 0.4, -0.2)],
            [Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            [
                Vec3::new(0.1, -0.5, 0.2),
                Vec3::new(0.9, -0.4, 0.1),
                Vec3::X,
            ],
        ];
        let planes: Vec<FacePlane> = corners
            .iter()
            .map(|&c| FacePlane::new(c).unwrap_or(FacePlane::DEGENERATE))
            .collect();
        let faces: Vec<u32> = (0..planes.len() as u32).collect();
        let block = PlaneBlock::new(&faces, &planes);
        let mut unit = crate::test_rng::unit(0x2545_f491);
        let mut next = || unit() * 4.0 - 2.0;
        for _ in 0..2000 {
            let p = Vec3::new(next(), next(), next() * 0.5);
            let ranks = block.ranks(p);
            #[cfg(target_arch = "x86_64")]
            assert_eq!(ranks, block.ranks_sse2(p), "at {p}");
            for (f, pl) in planes.iter().enumerate() {
                assert_eq!(
                    ((ranks[f] as u64) << 32) | f as u64,
                    pl.key(f as u32, p),
                    "face {f} at {p}"
                );
            }
            assert!(ranks[planes.len()..].iter().all(|&r| r == u32::MAX));
            let best = (0..planes.len() as u32)
                .map(|f| planes[f as usize].key(f, p))
                .min();
            assert_eq!(Some(block.best_key(p)), best);
        }
    }
}
