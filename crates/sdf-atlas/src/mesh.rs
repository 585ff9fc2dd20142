//! Input validation, welding and triangle connectivity.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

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
        // Per triangle (in parallel: nothing here depends on another triangle).
        let geometry: Vec<(DVec3, f64, DVec3, bool)> = tris
            .par_iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|i| pos[i as usize]);
                let cr = (b - a).cross(c - a);
                let len = cr.length();
                let max_e2 = (b - a)
                    .length_squared()
                    .max((c - b).length_squared())
                    .max((a - c).length_squared());
                // Slivers whose smallest angle is ~1e-5 rad or less, and specks far below
                // any texel, carry no texture and only ruin the solver's conditioning.
                let degen = tri[0] == tri[1]
                    || tri[1] == tri[2]
                    || tri[0] == tri[2]
                    || len <= 1e-5 * max_e2
                    || len <= 1e-13 * diag2;
                (cr / len, 0.5 * len, (a + b + c) / 3.0, degen)
            })
            .collect();
        // Triangles around each vertex (CSR, in triangle order), for twins and edges.
        let mut first = vec![0u32; pos.len() + 1];
        for tri in &tris {
            for &v in tri {
                first[v as usize + 1] += 1;
            }
        }
        for v in 0..pos.len() {
            first[v + 1] += first[v];
        }
        let mut around = vec![0u32; 3 * n];
        let mut fill = first.clone();
        for (t, tri) in tris.iter().enumerate() {
            for &v in tri {
                around[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        drop(fill);
        let around_of =
            |v: u32| &around[first[v as usize] as usize..first[v as usize + 1] as usize];
        // A twin is the earliest non-degenerate triangle on the same three vertices.
        let twin: Vec<u32> = (0..n)
            .into_par_iter()
            .map(|t| {
                if geometry[t].3 {
                    return NONE;
                }
                let mut key = tris[t];
                key.sort_unstable();
                around_of(tris[t][0])
                    .iter()
                    .copied()
                    .take_while(|&u| u < t as u32)
                    .find(|&u| {
                        let mut k = tris[u as usize];
                        k.sort_unstable();
                        k == key && !geometry[u as usize].3
                    })
                    .unwrap_or(NONE)
            })
            .collect();
        let mut normal = vec![DVec3::ZERO; n];
        let mut area = vec![0.0; n];
        let mut centroid = vec![DVec3::ZERO; n];
        let mut degenerate = vec![false; n];
        for (t, &(nrm, a, c, degen)) in geometry.iter().enumerate() {
            centroid[t] = c;
            let degen = degen || twin[t] != NONE;
            degenerate[t] = degen;
            area[t] = a;
            if !degen {
                normal[t] = nrm;
            }
        }
        drop(geometry);

        // Only a manifold, consistently oriented edge joins two triangles; anything else
        // (open, three or more faces, flipped neighbour) becomes a chart boundary. Both
        // sides find each other, so the relation is symmetric.
        let links: Vec<([u32; 3], [u8; 3])> = (0..n)
            .into_par_iter()
            .map(|t| {
                let (mut adj, mut edge) = ([NONE; 3], [0u8; 3]);
                if degenerate[t] {
                    return (adj, edge);
                }
                let tri = tris[t];
                for e in 0..3 {
                    let (a, b) = (tri[e], tri[(e + 1) % 3]);
                    let mut others = around_of(a).iter().filter(|&&u| {
                        u != t as u32 && !degenerate[u as usize] && tris[u as usize].contains(&b)
                    });
                    let (Some(&u), None) = (others.next(), others.next()) else {
                        continue;
                    };
                    let other = tris[u as usize];
                    // Opposite orientation: `u` runs b -> a.
                    if let Some(f) = (0..3).find(|&f| other[f] == b && other[(f + 1) % 3] == a) {
                        adj[e] = u;
                        edge[e] = f as u8;
                    }
                }
                (adj, edge)
            })
            .collect();
        drop(around);
        let (adj, adj_edge): (Vec<[u32; 3]>, Vec<[u8; 3]>) = links.into_iter().unzip();

        // Two passes of area-weighted neighbour averaging tame scan noise for segmentation.
        let mut smooth_normal = normal.clone();
        for _ in 0..2 {
            let prev = smooth_normal;
            smooth_normal = (0..n)
                .into_par_iter()
                .map(|t| {
                    if degenerate[t] {
                        return prev[t];
                    }
                    let mut s = prev[t] * area[t];
                    for &u in &adj[t] {
                        if u != NONE {
                            s += prev[u as usize] * area[u as usize];
                        }
                    }
                    s.try_normalize().unwrap_or(normal[t])
                })
                .collect();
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
