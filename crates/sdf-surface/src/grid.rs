//! Spatial hash: a uniform 3D grid of cubic cells stored in a hash table, for radius and
//! nearest-neighbour queries among points on a surface.

use glam::{IVec3, Vec3};
use rayon::prelude::*;

/// A static spatial hash over a set of points.
///
/// The occupied cells sit in an open-addressing table (linear probing, at most half full),
/// each with the range of its points, in increasing point index, in one flat array. A cell is
/// found by comparing cell keys, never by testing its points, and iteration order depends only
/// on the input — never on threads.
pub(crate) struct PointGrid {
    inv_cell: f32,
    cell: f32,
    mask: usize,
    table: Vec<CellSlot>,
    items: Vec<u32>,
    /// `item_pos[k]`: the position of point `items[k]`, so that a query reads the positions
    /// of a cell's points in a row instead of one by one from wherever they sit.
    item_pos: Vec<Vec3>,
    lo: IVec3,
    hi: IVec3,
}

/// One slot of the cell table: a cell and its points `items[start..end]`.
#[derive(Copy, Clone)]
struct CellSlot {
    cell: IVec3,
    start: u32,
    end: u32,
}

/// Start of a free table slot.
const FREE: u32 = u32::MAX;

fn hash(c: IVec3) -> u64 {
    // Large odd multipliers, then the high bits mixed down: cheap and spreads lattice
    // neighbours well.
    let h = (c.x as u32 as u64).wrapping_mul(0x9E37_79B1_85EB_CA87)
        ^ (c.y as u32 as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c.z as u32 as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^ (h >> 29)
}

/// `v.floor().as_ivec3()` without a call to `floorf` (which the baseline x86-64 target does
/// not inline): truncate, then step down where truncation rounded up.
#[inline]
fn floor_cell(v: Vec3) -> IVec3 {
    let t = v.as_ivec3();
    IVec3::select(v.cmplt(t.as_vec3()), t - IVec3::ONE, t)
}

/// A permutation that puts `points` in Morton (Z-curve) order of cubic cells of edge `cell`,
/// input order within a cell. Points near each other in space end up near each other in
/// memory, so that neighbour queries over them hit the cache.
pub(crate) fn spatial_order(points: &[Vec3], cell: f32) -> Vec<u32> {
    /// The low 21 bits of `v` spread to every third bit.
    fn spread(v: u32) -> u64 {
        let mut x = (v & 0x1f_ffff) as u64;
        x = (x | x << 32) & 0x001f_0000_0000_ffff;
        x = (x | x << 16) & 0x001f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    let inv = 1.0 / cell;
    let cells: Vec<IVec3> = points.iter().map(|&p| floor_cell(p * inv)).collect();
    let lo = cells
        .iter()
        .fold(IVec3::splat(i32::MAX), |lo, &c| lo.min(c));
    let mut keyed: Vec<(u64, u32)> = cells
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let d = (c - lo).as_uvec3();
            (spread(d.x) | spread(d.y) << 1 | spread(d.z) << 2, i as u32)
        })
        .collect();
    // Keys are distinct (the index breaks ties), so the parallel sort is deterministic.
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

impl PointGrid {
    /// Builds the grid with cubic cells of edge `cell` (> 0).
    pub(crate) fn new(points: &[Vec3], cell: f32) -> Self {
        let inv_cell = 1.0 / cell;
        // At least twice as many slots as cells (there are at most as many cells as points).
        let slots = (points.len() * 2).next_power_of_two().max(16);
        let mask = slots - 1;
        let cells: Vec<IVec3> = points.iter().map(|&p| floor_cell(p * inv_cell)).collect();
        let (lo, hi) = cells.iter().fold(
            (IVec3::splat(i32::MAX), IVec3::splat(i32::MIN)),
            |(lo, hi), &c| (lo.min(c), hi.max(c)),
        );
        let mut table = vec![
            CellSlot {
                cell: IVec3::ZERO,
                start: FREE,
                end: 0,
            };
            slots
        ];
        // Each point's slot; `end` counts the cell's points for now.
        let slot_of: Vec<usize> = cells
            .iter()
            .map(|&c| {
                let mut k = hash(c) as usize & mask;
                loop {
                    let e = &mut table[k];
                    if e.start == FREE {
                        *e = CellSlot {
                            cell: c,
                            start: 0,
                            end: 1,
                        };
                        return k;
                    }
                    if e.cell == c {
                        e.end += 1;
                        return k;
                    }
                    k = (k + 1) & mask;
                }
            })
            .collect();
        // Ranges in slot order, then the points in index order within each (a counting sort).
        let mut next = 0u32;
        for e in table.iter_mut().filter(|e| e.start != FREE) {
            let count = e.end;
            e.start = next;
            e.end = next;
            next += count;
        }
        let mut items = vec![0u32; points.len()];
        let mut item_pos = vec![Vec3::ZERO; points.len()];
        for (i, &k) in slot_of.iter().enumerate() {
            let e = &mut table[k];
            items[e.end as usize] = i as u32;
            item_pos[e.end as usize] = points[i];
            e.end += 1;
        }
        Self {
            inv_cell,
            cell,
            mask,
            table,
            items,
            item_pos,
            lo,
            hi,
        }
    }

    #[inline]
    /// The cells' edge length.
    pub(crate) fn cell(&self) -> f32 {
        self.cell
    }

    fn cell_of(&self, p: Vec3) -> IVec3 {
        floor_cell(p * self.inv_cell)
    }

    /// Where the cell `c`'s points sit in `items`.
    #[inline]
    fn cell_range(&self, c: IVec3) -> std::ops::Range<usize> {
        let mut k = hash(c) as usize & self.mask;
        loop {
            let e = &self.table[k];
            if e.start == FREE {
                return 0..0;
            }
            if e.cell == c {
                return e.start as usize..e.end as usize;
            }
            k = (k + 1) & self.mask;
        }
    }

    /// The points in the cell `c`, in increasing index.
    #[inline]
    fn in_cell(&self, c: IVec3) -> impl Iterator<Item = u32> + '_ {
        self.items[self.cell_range(c)].iter().copied()
    }

    /// Calls `f` for every point in the cell `c`.
    #[inline]
    fn visit_cell(&self, c: IVec3, f: &mut impl FnMut(u32)) {
        self.in_cell(c).for_each(f);
    }

    /// The occupied cells overlapping the cube of half-size `radius` around `p`, as the
    /// corners of a box (clamped, so that huge radii do not loop over empty space).
    #[inline]
    fn cell_box(&self, p: Vec3, radius: f32) -> (IVec3, IVec3) {
        (
            self.cell_of(p - Vec3::splat(radius)).max(self.lo),
            self.cell_of(p + Vec3::splat(radius)).min(self.hi),
        )
    }

    /// Calls `f` for every point whose cell overlaps the cube of half-size `radius` around
    /// `p` (a superset of the points within `radius`; callers test the distance).
    pub(crate) fn for_each_candidate(&self, p: Vec3, radius: f32, mut f: impl FnMut(u32)) {
        self.for_each_candidate_at(p, radius, |j, _| f(j));
    }

    /// As [`for_each_candidate`](Self::for_each_candidate), with each point's position (as
    /// given to [`PointGrid::new`]) read from the grid's own copy.
    pub(crate) fn for_each_candidate_at(&self, p: Vec3, radius: f32, mut f: impl FnMut(u32, Vec3)) {
        if self.items.is_empty() {
            return;
        }
        let (a, b) = self.cell_box(p, radius);
        for z in a.z..=b.z {
            for y in a.y..=b.y {
                for x in a.x..=b.x {
                    let range = self.cell_range(IVec3::new(x, y, z));
                    for (&j, &q) in self.items[range.clone()].iter().zip(&self.item_pos[range]) {
                        f(j, q);
                    }
                }
            }
        }
    }

    /// Whether `f` holds for a point whose cell overlaps the cube of half-size `radius`
    /// around `p` (the candidates of [`for_each_candidate`](Self::for_each_candidate)).
    /// Looks in `p`'s own cell first and stops at the first success.
    pub(crate) fn any_candidate(
        &self,
        p: Vec3,
        radius: f32,
        mut f: impl FnMut(u32) -> bool,
    ) -> bool {
        self.any_candidate_at(p, radius, |j, _| f(j))
    }

    /// As [`any_candidate`](Self::any_candidate), with each point's position read from the
    /// grid's own copy (see [`for_each_candidate_at`](Self::for_each_candidate_at)).
    pub(crate) fn any_candidate_at(
        &self,
        p: Vec3,
        radius: f32,
        mut f: impl FnMut(u32, Vec3) -> bool,
    ) -> bool {
        if self.items.is_empty() {
            return false;
        }
        let mut in_cell = |c: IVec3| {
            let range = self.cell_range(c);
            (self.items[range.clone()].iter().zip(&self.item_pos[range])).any(|(&j, &q)| f(j, q))
        };
        let own = self.cell_of(p);
        let (a, b) = self.cell_box(p, radius);
        let own_in_box = own.cmpge(a).all() && own.cmple(b).all();
        if own_in_box && in_cell(own) {
            return true;
        }
        for z in a.z..=b.z {
            for y in a.y..=b.y {
                for x in a.x..=b.x {
                    let c = IVec3::new(x, y, z);
                    if c != own && in_cell(c) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Nearest point to `p` among those accepted by `accept`, with its distance, or `None`
    /// when no point is accepted. Searches shells of cells outwards and stops once no
    /// unvisited cell can hold anything closer.
    pub(crate) fn nearest(
        &self,
        p: Vec3,
        points: &[Vec3],
        mut accept: impl FnMut(u32) -> bool,
    ) -> Option<(u32, f32)> {
        if self.items.is_empty() {
            return None;
        }
        let c = self.cell_of(p);
        // Beyond this shell index every cell lies outside the occupied box.
        let max_shell = (c - self.lo).abs().max((self.hi - c).abs()).max_element();
        let mut best: Option<(u32, f32)> = None;
        let mut consider = |i: u32, best: &mut Option<(u32, f32)>| {
            if accept(i) {
                let d = points[i as usize].distance_squared(p);
                if best.is_none_or(|(bi, bd)| d < bd || (d == bd && i < bi)) {
                    *best = Some((i, d));
                }
            }
        };
        for k in 0..=max_shell {
            // Cells at Chebyshev distance exactly k from c, clipped to the occupied box.
            let a = (c - IVec3::splat(k)).max(self.lo);
            let b = (c + IVec3::splat(k)).min(self.hi);
            for z in a.z..=b.z {
                for y in a.y..=b.y {
                    let on_face = (z - c.z).abs() == k || (y - c.y).abs() == k;
                    if on_face {
                        for x in a.x..=b.x {
                            self.visit_cell(IVec3::new(x, y, z), &mut |i| consider(i, &mut best));
                        }
                    } else {
                        for x in [c.x - k, c.x + k] {
                            if x >= a.x && x <= b.x {
                                self.visit_cell(IVec3::new(x, y, z), &mut |i| {
                                    consider(i, &mut best)
                                });
                            }
                            if k == 0 {
                                break;
                            }
                        }
                    }
                }
            }
            // Anything in shell k + 1 or beyond is at least k cells away.
            if let Some((_, d2)) = best {
                let bound = k as f32 * self.cell;
                if d2 <= bound * bound {
                    break;
                }
            }
        }
        best.map(|(i, d2)| (i, d2.sqrt()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn nearest_and_radius_match_brute_force() {
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let mut rand_vec = |s: f32| {
            Vec3::new(
                rng.random::<f32>(),
                rng.random::<f32>(),
                rng.random::<f32>(),
            ) * s
                - Vec3::splat(0.3)
        };
        let points: Vec<Vec3> = (0..500).map(|_| rand_vec(1.0)).collect();
        let queries: Vec<Vec3> = (0..300).map(|_| rand_vec(1.6)).collect();
        for cell in [0.03, 0.1, 0.7] {
            let grid = PointGrid::new(&points, cell);
            for &q in &queries {
                // Accept only every third point to exercise the filter.
                let accept = |i: u32| i.is_multiple_of(3);
                let brute = (0..points.len() as u32)
                    .filter(|&i| accept(i))
                    .map(|i| (i, points[i as usize].distance(q)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                let got = grid.nearest(q, &points, accept).unwrap();
                assert_eq!(got.0, brute.0, "cell {cell} query {q}");
                let r = 0.15;
                let mut within = vec![];
                grid.for_each_candidate(q, r, |i| {
                    if points[i as usize].distance(q) < r {
                        within.push(i)
                    }
                });
                let any = grid.any_candidate(q, r, |i| points[i as usize].distance(q) < r);
                assert_eq!(any, !within.is_empty());
                within.sort_unstable();
                let expected: Vec<u32> = (0..points.len() as u32)
                    .filter(|&i| points[i as usize].distance(q) < r)
                    .collect();
                assert_eq!(within, expected);
            }
        }
    }
}
