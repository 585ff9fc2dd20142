//! Compressed rows (a list of lists in one buffer), built in parallel: the neighbour rows
//! of the repulsion, of sample elimination and of the Voronoi search's refined mesh.

use rayon::prelude::*;

/// Compressed rows: row `i` is `items[offsets[i]..offsets[i + 1]]`.
pub(crate) struct Rows<T> {
    pub(crate) offsets: Vec<u32>,
    pub(crate) items: Vec<T>,
}

impl<T> Default for Rows<T> {
    fn default() -> Self {
        Self {
            offsets: Vec::new(),
            items: Vec::new(),
        }
    }
}

impl<T: Copy + Send + Sync> Rows<T> {
    /// Row `k` filled by `fill(keys[k], row)` (appending), in parallel blocks of consecutive
    /// rows: one buffer per block instead of one allocation per row.
    pub(crate) fn build<K: Copy + Sync>(keys: &[K], fill: impl Fn(K, &mut Vec<T>) + Sync) -> Self {
        const BLOCK: usize = 512;
        let blocks: Vec<Rows<T>> = keys
            .par_chunks(BLOCK)
            .map(|block| {
                let mut part = Rows {
                    offsets: Vec::with_capacity(block.len()),
                    items: Vec::with_capacity(16 * block.len()),
                };
                for &key in block {
                    fill(key, &mut part.items);
                    part.offsets.push(part.items.len() as u32);
                }
                part
            })
            .collect();
        let mut rows = Rows {
            offsets: Vec::with_capacity(keys.len() + 1),
            items: Vec::with_capacity(blocks.iter().map(|b| b.items.len()).sum()),
        };
        rows.offsets.push(0);
        for part in blocks {
            let base = rows.items.len() as u32;
            rows.offsets.extend(part.offsets.iter().map(|&e| base + e));
            rows.items.extend_from_slice(&part.items);
        }
        rows
    }

    /// The rows given one by one.
    pub(crate) fn new(rows: Vec<Vec<T>>) -> Self {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0u32);
        for row in &rows {
            offsets.push(offsets[offsets.len() - 1] + row.len() as u32);
        }
        Rows {
            offsets,
            items: rows.into_iter().flatten().collect(),
        }
    }

    /// Row `i`.
    #[inline]
    pub(crate) fn row(&self, i: usize) -> &[T] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
}

impl Rows<u32> {
    /// Vertex → triangles: row `v` holds the index of every triangle of `tris` with a
    /// corner at `v` (of `n` vertices), in triangle order.
    pub(crate) fn vertex_triangles(n: usize, tris: &[[u32; 3]]) -> Self {
        Self::by_corner(n, tris, |i, _| [i as u32])
    }

    /// Vertex → items of its triangles: row `v` holds the `K` items `item(i, k)` for every
    /// triangle `i` of `tris` whose corner `k` is `v` (of `n` vertices), in triangle order.
    /// A counting sort: one pass to size the rows, one to fill them.
    pub(crate) fn by_corner<const K: usize>(
        n: usize,
        tris: &[[u32; 3]],
        item: impl Fn(usize, usize) -> [u32; K],
    ) -> Self {
        let mut offsets = vec![0u32; n + 1];
        for t in tris {
            for &v in t {
                offsets[v as usize + 1] += K as u32;
            }
        }
        for v in 0..n {
            offsets[v + 1] += offsets[v];
        }
        let mut fill = offsets[..n].to_vec();
        let mut items = vec![0u32; offsets[n] as usize];
        for (i, t) in tris.iter().enumerate() {
            for (k, &v) in t.iter().enumerate() {
                let f = &mut fill[v as usize];
                items[*f as usize..*f as usize + K].copy_from_slice(&item(i, k));
                *f += K as u32;
            }
        }
        Rows { offsets, items }
    }
}
