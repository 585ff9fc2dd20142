//! Input validation, welding and triangle connectivity.

use glam::{DVec3, Vec3};
use std::collections::HashMap;

use crate::Error;

/// Marks "no neighbour" in [`Mesh::adj`].
pub(crate) const NONE: u32 = u32::MAX;

/// The welded, validated mesh every later stage works on.
pub(crate) struct Mesh {
    /// Welded positions (one per distinct input position).
    pub pos: Vec<DVec3>,
    /// Triangles in welded indices.
    pub tris: Vec<[u32; 3]>,
    /// Unit face normal (zero for degenerate triangles).
    pub normal: Vec<DVec3>,
    /// Area-smoothed normal, used only to decide where charts go (scans are noisy).
    pub smooth_normal: Vec<DVec3>,
    pub area: Vec<f64>,
    pub centroid: Vec<DVec3>,
    /// Zero or near-zero area: kept out of charts (they would make the solver singular)
    /// and collapsed to a point in the final layout.
    pub degenerate: Vec<bool>,
    /// An earlier triangle on the same three vertices, or [`NONE`]. Such duplicates are kept
    /// out of charts like degenerate triangles (they would make every edge non-manifold) and
    /// take their twin's place in the layout.
    pub twin: Vec<u32>,
    /// Neighbour across edge `e` (corner `e` -> corner `e+1`), or [`NONE`] where the edge is
    /// open, non-manifold, inconsistently oriented or next to a degenerate triangle.
    pub adj: Vec<[u32; 3]>,
    /// The neighbour's edge index that matches edge `e`.
    pub adj_edge: Vec<[u8; 3]>,
}

impl Mesh {
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<Mesh, Error> {
        if triangles.is_empty() || positions.is_empty() {
            return Err(Error::EmptyMesh);
        }
        if let Some(v) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::NonFinitePosition { vertex: v });
        }
        for (t, tri) in triangles.iter().enumerate() {
            for &i in tri {
                if i as usize >= positions.len() {
                    return Err(Error::IndexOutOfRange {
                        triangle: t,
                        index: i,
                        vertices: positions.len(),
                    });
                }
            }
        }

        let welded = sdf_core::weld::weld(positions);
        let pos: Vec<_> = welded
            .first
            .iter()
            .map(|&i| positions[i as usize].as_dvec3())
            .collect();
        let weld = welded.map;
        let tris: Vec<[u32; 3]> = triangles
            .iter()
            .map(|t| {
                [
                    weld[t[0] as usize],
                    weld[t[1] as usize],
                    weld[t[2] as usize],
                ]
            })
            .collect();

        let (lo, hi) = pos.iter().fold((DVec3::MAX, DVec3::MIN), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
        let diag2 = (hi - lo).length_squared();

        let n = tris.len();
        let mut normal = vec![DVec3::ZERO; n];
        let mut area = vec![0.0; n];
        let mut centroid = vec![DVec3::ZERO; n];
        let mut degenerate = vec![false; n];
        let mut twin = vec![NONE; n];
        let mut first_on: HashMap<[u32; 3], u32> = HashMap::with_capacity(n);
        for (t, tri) in tris.iter().enumerate() {
            let [a, b, c] = tri.map(|i| pos[i as usize]);
            centroid[t] = (a + b + c) / 3.0;
            let cr = (b - a).cross(c - a);
            let len = cr.length();
            let max_e2 = (b - a)
                .length_squared()
                .max((c - b).length_squared())
                .max((a - c).length_squared());
            // Slivers whose smallest angle is ~1e-5 rad or less, and specks far below any
            // texel, carry no texture and only ruin the solver's conditioning.
            let degen = tri[0] == tri[1]
                || tri[1] == tri[2]
                || tri[0] == tri[2]
                || len <= 1e-5 * max_e2
                || len <= 1e-13 * diag2;
            let mut key = *tri;
            key.sort_unstable();
            if !degen && let Some(&first) = first_on.get(&key) {
                twin[t] = first;
            } else if !degen {
                first_on.insert(key, t as u32);
            }
            let degen = degen || twin[t] != NONE;
            degenerate[t] = degen;
            area[t] = 0.5 * len;
            if !degen {
                normal[t] = cr / len;
            }
        }

        // Edges: sort (min, max, tri, edge) so that each undirected edge's uses are adjacent.
        let mut edges: Vec<(u32, u32, u32, u8)> = Vec::with_capacity(3 * n);
        for (t, tri) in tris.iter().enumerate() {
            if degenerate[t] {
                continue;
            }
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                edges.push((a.min(b), a.max(b), t as u32, e as u8));
            }
        }
        edges.sort_unstable();
        let mut adj = vec![[NONE; 3]; n];
        let mut adj_edge = vec![[0u8; 3]; n];
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
                j += 1;
            }
            // Only a manifold, consistently oriented edge joins two triangles; anything else
            // (open, three or more faces, flipped neighbour) becomes a chart boundary.
            if j - i == 2 {
                let (_, _, t0, e0) = edges[i];
                let (_, _, t1, e1) = edges[i + 1];
                let from = |t: u32, e: u8| tris[t as usize][e as usize];
                if t0 != t1 && from(t0, e0) != from(t1, e1) {
                    adj[t0 as usize][e0 as usize] = t1;
                    adj_edge[t0 as usize][e0 as usize] = e1;
                    adj[t1 as usize][e1 as usize] = t0;
                    adj_edge[t1 as usize][e1 as usize] = e0;
                }
            }
            i = j;
        }

        // Two passes of area-weighted neighbour averaging tame scan noise for segmentation.
        let mut smooth_normal = normal.clone();
        for _ in 0..2 {
            let prev = smooth_normal.clone();
            for t in 0..n {
                if degenerate[t] {
                    continue;
                }
                let mut s = prev[t] * area[t];
                for &u in &adj[t] {
                    if u != NONE {
                        s += prev[u as usize] * area[u as usize];
                    }
                }
                smooth_normal[t] = s.try_normalize().unwrap_or(normal[t]);
            }
        }

        Ok(Mesh {
            pos,
            tris,
            normal,
            smooth_normal,
            area,
            centroid,
            degenerate,
            twin,
            adj,
            adj_edge,
        })
    }
}
