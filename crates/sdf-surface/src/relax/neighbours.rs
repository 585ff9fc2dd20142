//! Verlet neighbour lists of the repulsion loop: each point's neighbours within the radius
//! plus a skin, kept between rebuilds while few points have moved far.

use glam::Vec3;
use rayon::prelude::*;

use crate::grid::PointGrid;

use crate::rows::Rows;

/// Per-point neighbour lists in compressed rows, and the positions they were built at.
///
/// Between rebuilds, points that have moved more than half the skin ("escaped", typically a
/// few rocking across a crease) are tracked one by one instead of rebuilding every list:
/// their own rows are searched afresh each iteration, and every other point gets them as
/// extra neighbours. The others' rows stay valid, since two points that have each moved
/// less than half the skin were within the radius plus the skin at the build.
pub(super) struct NeighbourLists {
    /// Each point's candidates at the build.
    rows: Rows<u32>,
    built_at: Vec<Vec3>,
    /// Grid over `built_at`.
    grid: PointGrid,
    /// Escaped points in the order they escaped, and each point's place in that list.
    escaped: Vec<u32>,
    escape_slot: Vec<u32>,
    /// Rows of the escaped points (in `escaped` order), searched at their current positions.
    fresh: Rows<u32>,
    /// For every point that has not escaped: the escaped points near it.
    extra: Rows<u32>,
}

/// Not escaped (see [`NeighbourLists`]).
const STAYED: u32 = u32::MAX;

impl NeighbourLists {
    /// Lists of the points in the same component within `radius_factor · local[i] + skin` of
    /// every point `i`, in the order a grid of cell size `cell` visits them.
    pub(super) fn new(
        pn: &[[Vec3; 2]],
        comp: &[u32],
        local: &[f32],
        radius_factor: f32,
        skin: f32,
        cell: f32,
    ) -> Self {
        let pos: Vec<Vec3> = pn.iter().map(|&[p, _]| p).collect();
        let grid = PointGrid::new(&pos, cell);
        let index: Vec<usize> = (0..pos.len()).collect();
        let rows = Rows::build(&index, |i, row| {
            let p = pos[i];
            let r = radius_factor * local[i] + skin;
            grid.for_each_candidate_at(p, r, |j, pj| {
                if pj.distance_squared(p) < r * r && j as usize != i && comp[j as usize] == comp[i]
                {
                    row.push(j);
                }
            });
        });
        let n = pos.len();
        NeighbourLists {
            rows,
            built_at: pos,
            grid,
            escaped: Vec::new(),
            escape_slot: vec![STAYED; n],
            fresh: Rows::default(),
            extra: Rows::default(),
        }
    }

    /// Calls `f` with every neighbour candidate of point `i` (a superset of the points
    /// within the repulsion radius), in an order that depends only on the positions.
    #[inline]
    pub(super) fn for_each(&self, i: usize, mut f: impl FnMut(u32)) {
        let slot = self.escape_slot[i];
        // (row, how much of it lists build-time neighbours, which skip escaped points)
        let (built, rest): (&[u32], &[u32]) = if slot != STAYED {
            (&[], self.fresh.row(slot as usize))
        } else if self.escaped.is_empty() {
            (&[], self.rows.row(i))
        } else {
            (self.rows.row(i), self.extra.row(i))
        };
        // One loop, so that `f` (the force kernel) is inlined once rather than called.
        let n_built = built.len();
        for (k, &j) in built.iter().chain(rest).enumerate() {
            if k < n_built && self.escape_slot[j as usize] != STAYED {
                continue;
            }
            f(j);
        }
    }

    /// Brings the lists up to date with the points at `pn` for a uniform repulsion radius
    /// `r` and the lists' `skin`; returns `false` when more points have escaped than
    /// `max_escaped` (or a sixty-fourth of the points, if more), where a rebuild is cheaper.
    pub(super) fn track_escapes(
        &mut self,
        pn: &[[Vec3; 2]],
        comp: &[u32],
        r: f32,
        skin: f32,
        max_escaped: usize,
    ) -> bool {
        let n = pn.len();
        let limit = 0.25 * skin * skin;
        let newly: Vec<u32> = (0..n as u32)
            .into_par_iter()
            .filter(|&i| {
                self.escape_slot[i as usize] == STAYED
                    && pn[i as usize][0].distance_squared(self.built_at[i as usize]) > limit
            })
            .collect();
        if newly.is_empty() {
            // Escaped points moved: their rows are searched again below all the same.
            if self.escaped.is_empty() {
                return true;
            }
        }
        if self.escaped.len() + newly.len() > max_escaped.max(n / 64) {
            return false;
        }
        for i in newly {
            self.escape_slot[i as usize] = self.escaped.len() as u32;
            self.escaped.push(i);
        }
        // Fresh rows: points that stayed, found around the escaped point's current position
        // in the build grid (they are within half the skin of their build positions), then
        // the other escaped points.
        let (grid, built_at, escaped, slot) =
            (&self.grid, &self.built_at, &self.escaped, &self.escape_slot);
        let rows: Vec<Vec<u32>> = escaped
            .par_iter()
            .map(|&e| {
                let e = e as usize;
                let p = pn[e][0];
                let mut row = Vec::with_capacity(32);
                let reach = r + 0.5 * skin;
                grid.for_each_candidate(p, reach, |j| {
                    let j = j as usize;
                    if slot[j] == STAYED
                        && comp[j] == comp[e]
                        && built_at[j].distance_squared(p) < reach * reach
                    {
                        row.push(j as u32);
                    }
                });
                for &o in escaped {
                    let o = o as usize;
                    if o != e && comp[o] == comp[e] && pn[o][0].distance_squared(p) < r * r {
                        row.push(o as u32);
                    }
                }
                row
            })
            .collect();
        // Extra rows: the escaped points near each point that stayed, in escape order.
        let mut counts = vec![0u32; n + 1];
        for row in &rows {
            for &j in row {
                if slot[j as usize] == STAYED {
                    counts[j as usize + 1] += 1;
                }
            }
        }
        for k in 0..n {
            counts[k + 1] += counts[k];
        }
        let mut fill = counts.clone();
        let mut extra = vec![0u32; counts[n] as usize];
        for (row, &e) in rows.iter().zip(escaped) {
            for &j in row {
                if slot[j as usize] == STAYED {
                    extra[fill[j as usize] as usize] = e;
                    fill[j as usize] += 1;
                }
            }
        }
        self.extra = Rows {
            offsets: counts,
            items: extra,
        };
        self.fresh = Rows::new(rows);
        true
    }
}
