//! The Voronoi labelling of the refined mesh (step 2): a label-correcting search over
//! [`NeighbourRows`], run on two halves at once, and the adoption of unreached vertices.

use glam::Vec3;
use rayon::prelude::*;

use crate::adjacency::Neighbours;
use crate::mesh::NONE;
use crate::refine::Refinement;

/// Multi-source Dijkstra: the nearest point (along refined edges, 3D lengths) of every
/// refined vertex. Ties go to the lower point index, so the result is deterministic: it is
/// the least fixed point of `(d, o)(v) = min(seed(v), min_u (d(u) + |uv|, o(u)))`, which any
/// label-correcting order reaches. That is what makes it parallel: the two halves of the
/// mesh either side of a median plane are searched at once, each on its own, and a second
/// search from the cut corrects the vertices that the other half reaches sooner (a band a
/// cell or so wide).
pub(super) fn voronoi(r: &Refinement, seeds: &[(u32, Vec3)]) -> Vec<u32> {
    let neighbours = r.neighbours();
    fresh(r, &NeighbourRows::new(r, &neighbours), seeds).owner
}

/// A point as the fitting rounds keep it between builds: its input triangle and the bits
/// of its barycentrics (a point kept has the same position).
pub(super) type PointKey = (u32, [u32; 3]);

/// A build's labels, kept for the next build of the fitting rounds ([`voronoi_again`]).
pub(super) struct KeptLabels {
    /// The cached refinement's target edge (bits) and the vertices that differed from it;
    /// `None` for a refinement made without the cache.
    cached: Option<(u32, Vec<u32>)>,
    /// Every point's key and seed corners.
    points: Vec<PointKey>,
    corners: Vec<[u32; 3]>,
    label: Labels,
}

impl KeptLabels {
    /// The nearest point of every refined vertex, as [`voronoi`] gives it.
    pub(super) fn owners(&self) -> &[u32] {
        &self.label.owner
    }
}

/// [`voronoi`] for the points `keys` (one per seed), starting from the `last` build's
/// labels where both refinements come from one cached refinement, with the same owners:
/// the labels are the search's least fixed point, which a search reaches from any labels
/// that are true path lengths once every vertex that might improve a neighbour is queued.
/// So the cells that nothing changed keep their labels (their points kept, with the same
/// seeds, none of their vertices touched by either separation: their shortest paths are
/// all still there), and the search starts from the new seeds and from the kept vertices
/// beside the others. Returns the labels to keep for the next build.
pub(super) fn voronoi_again(
    r: &Refinement,
    seeds: &[(u32, Vec3)],
    keys: Vec<PointKey>,
    last: Option<KeptLabels>,
) -> KeptLabels {
    let neighbours = r.neighbours();
    let rows = NeighbourRows::new(r, &neighbours);
    let cached = r.cached().map(|(edge, touched)| (edge, touched.to_vec()));
    let corners: Vec<[u32; 3]> = seeds
        .iter()
        .map(|&(t, _)| r.triangles[t as usize])
        .collect();
    let same_base = |l: &KeptLabels| match (&l.cached, &cached) {
        (Some((a, _)), Some((b, _))) => a == b,
        _ => false,
    };
    let label = match last.filter(same_base) {
        Some(last) => {
            let touched = cached.as_ref().map_or(&[][..], |c| &c.1[..]);
            again(r, &rows, seeds, &keys, &corners, touched, last)
        }
        None => fresh(r, &rows, seeds),
    };
    KeptLabels {
        cached,
        points: keys,
        corners,
        label,
    }
}

/// The labels of [`voronoi_again`] from the last build's (see there).
fn again(
    r: &Refinement,
    rows: &NeighbourRows,
    seeds: &[(u32, Vec3)],
    keys: &[PointKey],
    corners: &[[u32; 3]],
    touched: &[u32],
    last: KeptLabels,
) -> Labels {
    let n = r.positions.len();
    let old = last.label;
    let old_n = old.owner.len();
    // The last build's points among these: the rounds keep points in order and add new
    // ones at the end, so the kept ones are matched in one pass. An index map that keeps
    // their order keeps the ties among the kept labels as they were.
    let mut map = vec![NONE; last.points.len()];
    let mut j = 0;
    for (i, k) in last.points.iter().enumerate() {
        if keys.get(j) == Some(k) {
            map[i] = j as u32;
            j += 1;
        }
    }
    // Cells to search again: of points dropped or seeded elsewhere, and of those owning a
    // vertex that either separation touched (its neighbours may differ).
    let mut redo: Vec<bool> = (0..last.points.len())
        .map(|i| map[i] == NONE || last.corners[i] != corners[map[i] as usize])
        .collect();
    let mut stale = vec![false; old_n];
    let last_touched = last.cached.as_ref().map_or(&[][..], |c| &c.1[..]);
    for &v in last_touched.iter().chain(touched) {
        if let Some(s) = stale.get_mut(v as usize) {
            *s = true;
            let o = old.owner[v as usize];
            if o != NONE {
                redo[o as usize] = true;
            }
        }
    }
    let mut label = Labels {
        dist: vec![f32::INFINITY; n],
        owner: vec![NONE; n],
    };
    for (v, (&o, &stale)) in old.owner.iter().zip(&stale).enumerate().take(n) {
        if o != NONE && !stale && !redo[o as usize] {
            label.dist[v] = old.dist[v];
            label.owner[v] = map[o as usize];
        }
    }
    drop(old);
    // Kept vertices beside the others start the search (before the seeds label some of
    // those others), and so do the seeds that improve a label.
    let mut queued = vec![false; n];
    let mut starts = Vec::new();
    for v in 0..n as u32 {
        if label.owner[v as usize] != NONE {
            continue;
        }
        for &u in rows.row(v) {
            if label.owner[u as usize] != NONE && !queued[u as usize] {
                queued[u as usize] = true;
                starts.push(u);
            }
        }
    }
    label.seed(r, seeds, &mut starts);
    rows.settle(&mut label, &starts, |_| true);
    label
}

/// The labels of [`voronoi`], searched afresh.
fn fresh(r: &Refinement, rows: &NeighbourRows, seeds: &[(u32, Vec3)]) -> Labels {
    let n = r.positions.len();
    let mut label = Labels {
        dist: vec![f32::INFINITY; n],
        owner: vec![NONE; n],
    };
    let mut seeded = Vec::with_capacity(3 * seeds.len());
    label.seed(r, seeds, &mut seeded);
    let upper = upper_half(&r.positions);
    let halves = [false, true].map(|side| {
        seeded
            .iter()
            .copied()
            .filter(|&v| upper[v as usize] == side)
            .collect::<Vec<u32>>()
    });
    let search_half = |side: bool, starts: &[u32]| {
        let mut own = label.clone();
        rows.settle(&mut own, starts, |v| upper[v as usize] == side);
        own
    };
    let (lower, higher) = rayon::join(
        || search_half(false, &halves[0]),
        || search_half(true, &halves[1]),
    );
    for (v, &up) in upper.iter().enumerate() {
        let from = if up { &higher } else { &lower };
        label.dist[v] = from.dist[v];
        label.owner[v] = from.owner[v];
    }
    // The cut: every vertex that a neighbour across it reaches sooner restarts the search.
    let mut starts = Vec::new();
    for v in 0..n as u32 {
        for &u in rows.row(v) {
            if upper[u as usize] != upper[v as usize] && label.owner[u as usize] != NONE {
                let d = label.dist[u as usize] + rows.length(u, v);
                if label.improve(v, d, label.owner[u as usize]) {
                    starts.push(v);
                }
            }
        }
    }
    rows.settle(&mut label, &starts, |_| true);
    label
}

/// Gives every refined vertex that no search reached (a patch without points: a part
/// smaller than the spacing, a fin, a crumb) the point nearest to it in space, so that the
/// pattern there is the one of the surface around it rather than nothing. Ties go to the
/// lower point.
///
/// Unreached vertices come in whole patches, thousands to a cell of the grid, often several
/// spacings from the nearest point: each occupied cell first gathers the points that can be
/// nearest to anything inside it (those no farther from the cell than the nearest point's
/// farthest corner is), and its vertices then compare only those.
pub(super) fn adopt_unreached(owner: &mut [u32], refined: &[Vec3], points: &[Vec3], spacing: f32) {
    if !owner.contains(&NONE) || points.is_empty() {
        return;
    }
    let cell = spacing.max(f32::MIN_POSITIVE);
    let key = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut grid: std::collections::HashMap<glam::IVec3, Vec<u32>> =
        std::collections::HashMap::new();
    let (mut lo, mut hi) = (glam::IVec3::MAX, glam::IVec3::MIN);
    for (i, &p) in points.iter().enumerate() {
        let k = key(p);
        lo = lo.min(k);
        hi = hi.max(k);
        grid.entry(k).or_default().push(i as u32);
    }
    // Unreached vertices grouped by cell, cells in key order (deterministic).
    let mut unreached: Vec<(glam::IVec3, u32)> = (0..owner.len())
        .filter(|&v| owner[v] == NONE)
        .map(|v| (key(refined[v]), v as u32))
        .collect();
    // Keys are distinct (the vertex is in them), so the parallel sort is deterministic.
    unreached.par_sort_unstable_by_key(|&(k, v)| (k.x, k.y, k.z, v));
    let groups: Vec<&[(glam::IVec3, u32)]> = unreached.chunk_by(|a, b| a.0 == b.0).collect();
    // Rounding in the box distances against the vertices' own: a little slack only adds
    // candidates, and the choice among them is the exact one below.
    let slack = |d: f32| d * (1.0 + 1e-4) + 1e-6 * cell;
    let found: Vec<Vec<(u32, u32)>> = groups
        .par_iter()
        .map(|group| {
            let home = group[0].0;
            // The cell's box, from its vertices (all inside it, up to rounding).
            let (bl, bh) = group
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), &(_, v)| {
                    (l.min(refined[v as usize]), h.max(refined[v as usize]))
                });
            let near = |q: Vec3| (q - q.clamp(bl, bh)).length();
            let far = |q: Vec3| (q - bl).abs().max((q - bh).abs()).length();
            // `bound`: no vertex of the cell is farther than this from its nearest point.
            let mut bound = f32::INFINITY;
            let mut candidates: Vec<(f32, u32)> = Vec::new();
            let reach = (hi - home).max(home - lo).max_element().max(0) + 1;
            let visit = |i: u32, candidates: &mut Vec<(f32, u32)>, bound: &mut f32| {
                let q = points[i as usize];
                *bound = bound.min(far(q));
                candidates.push((near(q), i));
            };
            for r in 0..=reach {
                // Points in ring r lie at least (r - 1) cells from the box.
                if slack(bound) < (r - 1).max(0) as f32 * cell {
                    break;
                }
                if (2 * r as i64 + 1).pow(3) > 8 * points.len() as i64 {
                    candidates.clear();
                    for i in 0..points.len() as u32 {
                        visit(i, &mut candidates, &mut bound);
                    }
                    break;
                }
                for x in -r..=r {
                    for y in -r..=r {
                        for z in -r..=r {
                            if x.abs().max(y.abs()).max(z.abs()) != r {
                                continue;
                            }
                            if let Some(list) = grid.get(&(home + glam::IVec3::new(x, y, z))) {
                                for &i in list {
                                    visit(i, &mut candidates, &mut bound);
                                }
                            }
                        }
                    }
                }
            }
            let limit = slack(bound);
            candidates.retain(|c| c.0 <= limit);
            // Nearest to the box first: a vertex's search ends at the first candidate whose
            // distance to the box (a lower bound of its own, but for rounding) is past the
            // best found.
            candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            group
                .iter()
                .map(|&(_, v)| {
                    let p = refined[v as usize];
                    let mut best = (f32::INFINITY, NONE);
                    for &(lower, i) in &candidates {
                        if lower > slack(best.0) {
                            break;
                        }
                        let d = p.distance(points[i as usize]);
                        if d < best.0 || (d == best.0 && i < best.1) {
                            best = (d, i);
                        }
                    }
                    (v, best.1)
                })
                .collect()
        })
        .collect();
    for (v, o) in found.into_iter().flatten() {
        owner[v as usize] = o;
    }
}

/// Distances and owners of the Voronoi search.
#[derive(Clone)]
struct Labels {
    dist: Vec<f32>,
    owner: Vec<u32>,
}

impl Labels {
    /// Takes `(d, o)` at `v` if it is lexicographically smaller than what `v` has.
    #[inline]
    fn improve(&mut self, v: u32, d: f32, o: u32) -> bool {
        let v = v as usize;
        if d < self.dist[v] || (d == self.dist[v] && o < self.owner[v]) {
            self.dist[v] = d;
            self.owner[v] = o;
            true
        } else {
            false
        }
    }

    /// Seeds every point `(refined triangle, position)` of `seeds` on the corners of its
    /// triangle, pushing onto `starts` each corner whose label that improves.
    fn seed(&mut self, r: &Refinement, seeds: &[(u32, Vec3)], starts: &mut Vec<u32>) {
        for (i, &(ft, p)) in seeds.iter().enumerate() {
            for c in r.triangles[ft as usize] {
                if self.improve(c, r.positions[c as usize].distance(p), i as u32) {
                    starts.push(c);
                }
            }
        }
    }
}

/// The refined mesh's vertex adjacency, with edge lengths.
struct NeighbourRows<'a> {
    pos: &'a [Vec3],
    neighbours: &'a Neighbours,
    /// Width of the search queue's distance buckets.
    bucket: f32,
}

impl<'a> NeighbourRows<'a> {
    /// The rows of `r` (every vertex's neighbours, each once, and the edge lengths, in flat
    /// arrays, so that the inner loop reads neighbours without going through the
    /// triangles), from `neighbours` (kept between the fitting rounds where the refinement
    /// is cached). The queue's buckets are half the mean edge, so that most relaxations land
    /// in a later bucket.
    fn new(r: &'a Refinement, neighbours: &'a Neighbours) -> NeighbourRows<'a> {
        NeighbourRows {
            pos: &r.positions,
            neighbours,
            bucket: 0.5 * neighbours.mean_length(),
        }
    }

    #[inline]
    fn row(&self, v: u32) -> &[u32] {
        self.neighbours.row(v).0
    }

    #[inline]
    fn length(&self, u: u32, v: u32) -> f32 {
        self.pos[u as usize].distance(self.pos[v as usize])
    }

    /// Label-correcting search from `starts` (whose labels are set), over the vertices
    /// `within` accepts, until no label improves. The labels it ends with do not depend on
    /// the order vertices are taken in, so the queue is a bucket queue: vertices roughly in
    /// distance order (by buckets of `bucket`), any order within a bucket, a vertex whose
    /// label improved after it was taken taken again.
    fn settle(&self, label: &mut Labels, starts: &[u32], within: impl Fn(u32) -> bool) {
        // Buckets far out (a seed alone on a large part) share the last one: still correct.
        const MAX_BUCKETS: usize = 1 << 20;
        let inv = 1.0 / self.bucket.max(f32::MIN_POSITIVE);
        let bucket_of = |d: f32| ((d * inv) as usize).min(MAX_BUCKETS - 1);
        // (distance bits, vertex): an entry is stale once the vertex's distance changed.
        let mut buckets: Vec<Vec<(u32, u32)>> = Vec::new();
        let push = |buckets: &mut Vec<Vec<(u32, u32)>>, d: f32, v: u32| {
            let b = bucket_of(d);
            if b >= buckets.len() {
                buckets.resize_with(b + 1, Vec::new);
            }
            buckets[b].push((d.to_bits(), v));
        };
        for &v in starts {
            push(&mut buckets, label.dist[v as usize], v);
        }
        // Pushes never go below the bucket being emptied: a vertex's neighbours get at least
        // its own distance. Starts may lie anywhere, so the scan begins at the first.
        let mut current = 0;
        while current < buckets.len() {
            let Some((bits, v)) = buckets[current].pop() else {
                current += 1;
                continue;
            };
            let (d, o) = (label.dist[v as usize], label.owner[v as usize]);
            if bits != d.to_bits() {
                continue;
            }
            let (nbr, len) = self.neighbours.row(v);
            for (&u, &l) in nbr.iter().zip(len) {
                if within(u) && label.improve(u, d + l, o) {
                    push(&mut buckets, d + l, u);
                }
            }
        }
    }
}

/// Which side of the median plane across the longest axis of the bounding box each point
/// lies on (ties by index, so the halves are even and fixed by the input alone).
fn upper_half(pos: &[Vec3]) -> Vec<bool> {
    let (lo, hi) = pos.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let axis = (hi - lo).max_position();
    let mut order: Vec<(f32, u32)> = pos
        .iter()
        .enumerate()
        .map(|(i, p)| (p[axis], i as u32))
        .collect();
    let mut upper = vec![false; pos.len()];
    if order.is_empty() {
        return upper;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for &(_, i) in &order[mid..] {
        upper[i as usize] = true;
    }
    upper
}

#[cfg(test)]
mod tests {
    use std::cmp::Reverse;

    use super::*;
    use crate::patch::Patches;
    use crate::refine::{descend, refine};

    /// The seeds of `points` (on the input mesh) in the refinement `r`: refined triangle and
    /// position, as a graph build makes them.
    fn seeds_of(
        mesh: &crate::mesh::TriMesh,
        r: &crate::refine::Refinement,
        points: &[(u32, [f32; 3])],
    ) -> Vec<(u32, Vec3)> {
        points
            .iter()
            .map(|&(t, w)| {
                let [a, b, c] = mesh.corners(t);
                (descend(&r.tree, t, w).0, a * w[0] + b * w[1] + c * w[2])
            })
            .collect()
    }

    /// The two-half bucket-queue search gives the owners a textbook Dijkstra (one binary
    /// heap over the whole refined mesh, ties to the lower seed) gives.
    #[test]
    fn voronoi_matches_a_plain_dijkstra() {
        use std::collections::BinaryHeap;
        let mesh = crate::test_shapes::torus(1.0, 0.35, 40, 16).weld().unwrap();
        let mut next = crate::test_rng::xorshift(0x9e37_79b9);
        let points: Vec<(u32, [f32; 3])> = (0..300)
            .map(|_| {
                let t = next() % mesh.triangle_count() as u32;
                let (a, b) = (
                    (next() % 1000) as f32 / 1000.0,
                    (next() % 1000) as f32 / 1000.0,
                );
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                (t, [1.0 - a - b, a, b])
            })
            .collect();
        let r = refine(&Patches::new(&mesh), 0.05, &points, usize::MAX, None).unwrap();
        let seeds = seeds_of(&mesh, &r, &points);
        let owner = voronoi(&r, &seeds);

        let n = r.positions.len();
        let mut nbrs = vec![Vec::new(); n];
        for &[a, b, c] in r.triangles.iter() {
            for (v, x, y) in [(a, b, c), (b, c, a), (c, a, b)] {
                nbrs[v as usize].extend([x, y]);
            }
        }
        let mut label = Labels {
            dist: vec![f32::INFINITY; n],
            owner: vec![NONE; n],
        };
        let mut heap = BinaryHeap::new();
        for (i, &(ft, p)) in seeds.iter().enumerate() {
            for c in r.triangles[ft as usize] {
                if label.improve(c, r.positions[c as usize].distance(p), i as u32) {
                    heap.push(Reverse((label.dist[c as usize].to_bits(), c)));
                }
            }
        }
        while let Some(Reverse((bits, v))) = heap.pop() {
            let (d, o) = (label.dist[v as usize], label.owner[v as usize]);
            if bits != d.to_bits() {
                continue;
            }
            let pv = r.positions[v as usize];
            for &u in &nbrs[v as usize] {
                if label.improve(u, d + pv.distance(r.positions[u as usize]), o) {
                    heap.push(Reverse((label.dist[u as usize].to_bits(), u)));
                }
            }
        }
        assert!(n > 5000, "a refined mesh worth searching: {n} vertices");
        assert_eq!(owner, label.owner);
    }

    /// Unreached vertices get the point nearest them in space, as a scan of all points
    /// gives it (lower point on ties), in clusters far from the points and near them.
    #[test]
    fn unreached_vertices_take_the_nearest_point() {
        let mut next = crate::test_rng::unit(0x2545_f491);
        let mut vertices = Vec::new();
        for centre in [
            Vec3::ZERO,
            Vec3::new(3.0, 0.5, 0.0),
            Vec3::new(0.2, 4.0, 1.0),
        ] {
            for _ in 0..400 {
                vertices.push(centre + Vec3::new(next(), next(), next()) * 0.8);
            }
        }
        let mut points: Vec<Vec3> = (0..60)
            .map(|_| Vec3::new(next(), next(), next()) * 5.0)
            .collect();
        // A tie: two points at one place.
        points.push(points[7]);
        let mut owner: Vec<u32> = (0..vertices.len() as u32)
            .map(|v| if v % 3 == 0 { 0 } else { NONE })
            .collect();
        let before = owner.clone();
        adopt_unreached(&mut owner, &vertices, &points, 0.3);
        for (v, (&o, &b)) in owner.iter().zip(&before).enumerate() {
            if b != NONE {
                assert_eq!(o, b, "vertex {v} was reached");
                continue;
            }
            let p = vertices[v];
            let nearest = (0..points.len() as u32)
                .min_by(|&i, &j| {
                    p.distance(points[i as usize])
                        .total_cmp(&p.distance(points[j as usize]))
                        .then(i.cmp(&j))
                })
                .unwrap();
            assert_eq!(o, nearest, "vertex {v}");
        }
    }

    /// Fitting rounds drop points, add others and separate them anew on one cached
    /// refinement: labels started from the last round's are the ones searched afresh.
    #[test]
    fn labels_from_the_last_round_are_the_fresh_ones() {
        use crate::refine::RefineCache;
        let mesh = crate::test_shapes::torus(1.0, 0.35, 40, 16).weld().unwrap();
        let patches = Patches::new(&mesh);
        let nt = mesh.triangle_count() as u32;
        let point = |h: u32| {
            let h = h.wrapping_mul(2_654_435_761);
            let (a, b) = ((h % 97) as f32 / 200.0, (h % 89) as f32 / 200.0);
            (h % nt, [1.0 - a - b, a, b])
        };
        let mut points: Vec<(u32, [f32; 3])> = (0..300).map(point).collect();
        let mut cache = RefineCache::default();
        let mut last = None;
        for round in 0..4u32 {
            let r = refine(&patches, 0.05, &points, usize::MAX, Some(&mut cache)).unwrap();
            let seeds = seeds_of(&mesh, &r, &points);
            let keys = points
                .iter()
                .map(|&(t, w)| (t, w.map(f32::to_bits)))
                .collect();
            let kept = voronoi_again(&r, &seeds, keys, last.take());
            assert_eq!(kept.owners(), &voronoi(&r, &seeds)[..], "round {round}");
            last = Some(kept);
            // Every seventh point dropped, and new ones, some in the same refined
            // triangles as kept ones (which the separation then splits).
            let mut k = 0;
            points.retain(|_| {
                k += 1;
                k % 7 != round as usize
            });
            let crowd: Vec<_> = points[..12]
                .iter()
                .map(|&(t, w)| (t, [w[0] * 0.9 + 0.1, w[1] * 0.9, w[2] * 0.9]))
                .collect();
            points.extend(crowd);
            points.extend((0..20).map(|i| point(1000 * (round + 1) + i)));
        }
    }
}
