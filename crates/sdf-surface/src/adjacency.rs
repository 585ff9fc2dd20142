//! The vertex adjacency of a refined mesh, with edge lengths, as flat rows: the Voronoi
//! search's neighbour lists. The fitting rounds refine one mesh again and again and the
//! refinements differ only where crowded points were separated, so the adjacency of the
//! cached refinement is kept (`refine::RefineCache`) and a round remakes only the rows of
//! the vertices its separation touched ([`Neighbours::patched`]).

use std::sync::Arc;

use glam::Vec3;
use rayon::prelude::*;

use crate::mesh::NONE;
use crate::rows::Rows;

/// Every vertex's neighbours (each once, in increasing order) and the lengths of the edges
/// to them.
pub(crate) struct Adjacency {
    rows: Rows<u32>,
    /// `len[k]`: the length of the edge to `rows.items[k]`.
    len: Vec<f32>,
    /// The mean of `len`, made once, since every build over a kept adjacency reads it (0 in
    /// the rows a `Neighbours` patches, whose mean nothing reads).
    mean: f32,
}

impl Adjacency {
    /// The rows of the vertices `0..positions.len()` of `triangles`. Each block of
    /// triangles scatters the other two corners of every corner into its own vertex rows,
    /// in parallel; a vertex's row gathers its rows from every block, sorted and
    /// deduplicated (inside a surface every edge comes twice, from both its triangles), so
    /// the rows do not depend on how the triangles were split.
    pub(crate) fn new(positions: &[Vec3], triangles: &[[u32; 3]]) -> Adjacency {
        let n = positions.len();
        let blocks = rayon::current_num_threads().clamp(1, 8);
        let per_block = triangles.len().div_ceil(blocks).max(1);
        // The corners themselves rather than triangle numbers: the gather below then reads
        // each block's row in one place instead of every triangle's corners at random.
        let lists: Vec<Rows<u32>> = triangles
            .par_chunks(per_block)
            .map(|tris| {
                Rows::by_corner(n, tris, |i, k| [tris[i][(k + 1) % 3], tris[i][(k + 2) % 3]])
            })
            .collect();
        let vertices: Vec<u32> = (0..n as u32).collect();
        let rows = Rows::build(&vertices, |v, out| {
            let start = out.len();
            for list in &lists {
                out.extend_from_slice(list.row(v as usize));
            }
            out[start..].sort_unstable();
            let mut kept = start;
            for k in start..out.len() {
                if kept == start || out[k] != out[kept - 1] {
                    out[kept] = out[k];
                    kept += 1;
                }
            }
            out.truncate(kept);
        });
        let len = lengths(&rows, positions, |v| v);
        let mean = (len.iter().map(|&x| x as f64).sum::<f64>() / len.len().max(1) as f64) as f32;
        Adjacency { rows, len, mean }
    }

    #[inline]
    fn row(&self, k: usize) -> (&[u32], &[f32]) {
        let r = self.rows.offsets[k] as usize..self.rows.offsets[k + 1] as usize;
        (&self.rows.items[r.clone()], &self.len[r])
    }
}

/// The lengths of the edges of `rows`, whose row `k` belongs to vertex `vertex(k)`: filled
/// in parallel blocks of rows, each into its own part of the result.
fn lengths(
    rows: &Rows<u32>,
    positions: &[Vec3],
    vertex: impl Fn(usize) -> usize + Sync,
) -> Vec<f32> {
    const BLOCK: usize = 4096;
    let count = rows.offsets.len().saturating_sub(1);
    let mut len = vec![0.0f32; rows.items.len()];
    let mut parts = Vec::with_capacity(count.div_ceil(BLOCK));
    let mut rest = &mut len[..];
    for start in (0..count).step_by(BLOCK) {
        let end = (start + BLOCK).min(count);
        let size = (rows.offsets[end] - rows.offsets[start]) as usize;
        let (part, tail) = rest.split_at_mut(size);
        parts.push((start..end, part));
        rest = tail;
    }
    parts.into_par_iter().for_each(|(range, out)| {
        let base = rows.offsets[range.start] as usize;
        for k in range {
            let p = positions[vertex(k)];
            let items = rows.offsets[k] as usize..rows.offsets[k + 1] as usize;
            for i in items {
                out[i - base] = p.distance(positions[rows.items[i] as usize]);
            }
        }
    });
    len
}

/// The adjacency of one refinement: a kept one, with the rows of some vertices replaced.
pub(crate) struct Neighbours {
    base: Arc<Adjacency>,
    /// Per vertex, its row in `patch`, or [`NONE`] for its row in `base`; empty when
    /// nothing is replaced.
    slot: Vec<u32>,
    patch: Adjacency,
}

impl Neighbours {
    /// The adjacency of `triangles`, made afresh.
    pub(crate) fn fresh(positions: &[Vec3], triangles: &[[u32; 3]]) -> Neighbours {
        Neighbours {
            base: Arc::new(Adjacency::new(positions, triangles)),
            slot: Vec::new(),
            patch: Adjacency {
                rows: Rows::default(),
                len: Vec::new(),
                mean: 0.0,
            },
        }
    }

    /// The adjacency of `triangles` from `base`, the adjacency of a mesh that differs from
    /// it only in triangles whose corners are all among `touched` (sorted, each once; every
    /// vertex `base` does not cover must be among them): the rows of the touched vertices
    /// are made from the triangles that have them as corners. Rows hold the same neighbours
    /// as [`Neighbours::fresh`] would give.
    pub(crate) fn patched(
        base: Arc<Adjacency>,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        touched: &[u32],
    ) -> Neighbours {
        let mut slot = vec![NONE; positions.len()];
        for (k, &v) in touched.iter().enumerate() {
            slot[v as usize] = k as u32;
        }
        let mut pairs: Vec<(u32, u32)> = triangles
            .par_iter()
            .flat_map_iter(|t| {
                let slot = &slot;
                (0..3).flat_map(move |k| {
                    let s = slot[t[k] as usize];
                    let others = [t[(k + 1) % 3], t[(k + 2) % 3]];
                    (s != NONE)
                        .then_some(others.map(|u| (s, u)))
                        .into_iter()
                        .flatten()
                })
            })
            .collect();
        pairs.par_sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0u32; touched.len() + 1];
        for &(s, _) in &pairs {
            offsets[s as usize + 1] += 1;
        }
        for k in 0..touched.len() {
            offsets[k + 1] += offsets[k];
        }
        let rows = Rows {
            offsets,
            items: pairs.into_iter().map(|(_, u)| u).collect(),
        };
        let len = lengths(&rows, positions, |k| touched[k] as usize);
        Neighbours {
            base,
            slot,
            patch: Adjacency {
                rows,
                len,
                mean: 0.0,
            },
        }
    }

    /// Vertex `v`'s neighbours and the lengths of the edges to them.
    #[inline]
    pub(crate) fn row(&self, v: u32) -> (&[u32], &[f32]) {
        match self.slot.get(v as usize) {
            Some(&s) if s != NONE => self.patch.row(s as usize),
            _ => self.base.row(v as usize),
        }
    }

    /// Mean edge length of the kept adjacency (the search's bucket width: any width gives
    /// the same labels).
    pub(crate) fn mean_length(&self) -> f32 {
        self.base.mean
    }
}
