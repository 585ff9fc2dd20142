//! Labelling strategies (thesis §4.4, ch. 5) on a graph: random, spots (BFS), stripes (DFS),
//! round-robin clusters, branching trees, irregular Voronoi, one label per point, by tag and
//! from per-point values. Every strategy works on any [`LabelGraph`], flat or on a surface.
//!
//! Conventions: label 0 with style 0 is the background; foreground labels use style 1
//! unless the strategy says otherwise.

use crate::geom::Position;
use crate::mesh::{Csr, Mesh};
use crate::region::Labels;
use rand::Rng;
use rand::seq::SliceRandom;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

/// The graph labelling works on: canonical vertices only (a periodic texture's ghosts are
/// folded onto their originals), with edge lengths.
#[derive(Clone, Debug)]
pub struct LabelGraph<P> {
    adjacency: Csr,
    lengths: Vec<f32>,
    positions: Vec<P>,
}

impl<P: Position> LabelGraph<P> {
    /// The graph over the first `n_canonical` vertices of `mesh` (ghosts must come after the
    /// originals). Edges are the mesh edges with at least one canonical end, folded.
    pub fn from_mesh(mesh: &Mesh<P>, n_canonical: usize) -> LabelGraph<P> {
        let mut pairs: Vec<(u32, u32, f32)> = Vec::new();
        for (a, b) in mesh.edges() {
            if (a as usize) >= n_canonical && (b as usize) >= n_canonical {
                continue;
            }
            let (ca, cb) = (mesh.canonical(a), mesh.canonical(b));
            if ca == cb {
                continue;
            }
            let len = (mesh.position(a) - mesh.position(b)).length();
            pairs.push((ca, cb, len));
            pairs.push((cb, ca, len));
        }
        // Grouped by vertex (counting sort), then each vertex's few neighbours sorted, and
        // of an edge seen twice (a ghost's copy) the shorter length kept.
        let by_vertex = Csr::from_pairs(
            n_canonical,
            &(0..pairs.len() as u32)
                .map(|i| (pairs[i as usize].0, i))
                .collect::<Vec<_>>(),
        );
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(pairs.len());
        let mut lengths = Vec::with_capacity(pairs.len());
        let mut list: Vec<(u32, f32)> = Vec::new();
        for v in 0..n_canonical {
            list.clear();
            list.extend(by_vertex.get(v).iter().map(|&i| {
                let p = pairs[i as usize];
                (p.1, p.2)
            }));
            list.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
            list.dedup_by_key(|x| x.0);
            edges.extend(list.iter().map(|&(u, _)| (v as u32, u)));
            lengths.extend(list.iter().map(|&(_, l)| l));
        }
        let adjacency = Csr::from_pairs(n_canonical, &edges);
        LabelGraph {
            adjacency,
            lengths,
            positions: mesh.positions()[..n_canonical].to_vec(),
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    /// Whether the graph is empty.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    /// Neighbours of `v`.
    pub fn neighbors(&self, v: u32) -> &[u32] {
        self.adjacency.get(v as usize)
    }
    /// Neighbours of `v` with edge lengths.
    pub fn weighted_neighbors(&self, v: u32) -> impl Iterator<Item = (u32, f32)> + '_ {
        let o = self.adjacency.offset(v as usize);
        self.neighbors(v)
            .iter()
            .enumerate()
            .map(move |(i, &u)| (u, self.lengths[o + i]))
    }
    /// Vertex positions.
    pub fn positions(&self) -> &[P] {
        &self.positions
    }

    /// Graph distances from several sources at once: `(distance, nearest source index,
    /// predecessor)` per vertex (multi-source Dijkstra); unreachable vertices keep `f32::MAX`.
    pub fn multi_source_dijkstra(&self, sources: &[u32]) -> (Vec<f32>, Vec<u32>, Vec<u32>) {
        let n = self.len();
        let mut dist = vec![f32::MAX; n];
        let mut owner = vec![u32::MAX; n];
        let mut pred = vec![u32::MAX; n];
        let mut heap = BinaryHeap::new();
        for (i, &s) in sources.iter().enumerate() {
            dist[s as usize] = 0.0;
            owner[s as usize] = i as u32;
            heap.push(Reverse((OrdF32(0.0), s)));
        }
        while let Some(Reverse((OrdF32(d), v))) = heap.pop() {
            if d > dist[v as usize] {
                continue;
            }
            for (u, len) in self.weighted_neighbors(v) {
                let nd = d + len;
                if nd < dist[u as usize] {
                    dist[u as usize] = nd;
                    owner[u as usize] = owner[v as usize];
                    pred[u as usize] = v;
                    heap.push(Reverse((OrdF32(nd), u)));
                }
            }
        }
        (dist, owner, pred)
    }

    /// Vertices spread at least `spacing` apart along the graph, greedily in random order.
    pub fn spread_sites(&self, spacing: f32, rng: &mut impl Rng) -> Vec<u32> {
        let mut order: Vec<u32> = (0..self.len() as u32).collect();
        order.shuffle(rng);
        let mut taken = vec![f32::MAX; self.len()];
        let mut sites = Vec::new();
        let mut heap = BinaryHeap::new();
        for v in order {
            if taken[v as usize] < spacing {
                continue;
            }
            sites.push(v);
            // Bounded Dijkstra marks everything within `spacing` of the new site.
            taken[v as usize] = 0.0;
            heap.push(Reverse((OrdF32(0.0), v)));
            while let Some(Reverse((OrdF32(d), x))) = heap.pop() {
                if d > taken[x as usize] {
                    continue;
                }
                for (u, len) in self.weighted_neighbors(x) {
                    let nd = d + len;
                    if nd < spacing && nd < taken[u as usize] {
                        taken[u as usize] = nd;
                        heap.push(Reverse((OrdF32(nd), u)));
                    }
                }
            }
        }
        sites
    }
}

/// Total order on finite floats, for the heaps above.
#[derive(Copy, Clone, Debug)]
struct OrdF32(f32);
impl PartialEq for OrdF32 {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}
impl Eq for OrdF32 {}
impl PartialOrd for OrdF32 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrdF32 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

fn binary(fg: impl Iterator<Item = bool>) -> Labels {
    let label: Vec<u32> = fg.map(|f| f as u32).collect();
    Labels::from_labels(label)
}

/// Each vertex foreground with probability `p` (thesis fig. 4.11b, 4.18).
pub fn random_binary<P: Position>(g: &LabelGraph<P>, p: f32, rng: &mut impl Rng) -> Labels {
    binary((0..g.len()).map(|_| rng.random::<f32>() < p))
}

/// Foreground where `values[v] > threshold` (binary image labelling, thesis fig. 5.12).
pub fn threshold(values: &[f32], threshold: f32) -> Labels {
    binary(values.iter().map(|&v| v > threshold))
}

/// Foreground where `values[v] > α`, α uniform per vertex (grayscale image, fig. 5.13).
pub fn probabilistic(values: &[f32], rng: &mut impl Rng) -> Labels {
    binary(values.iter().map(|&v| v > rng.random::<f32>()))
}

/// Grows clusters from random seeds (thesis §4.4.1): breadth-first (`true`) pushes neighbours
/// to the back of the list and makes round spots, depth-first (`false`) to the front and makes
/// stripes. A cluster stops at `size(seed)` points; the points left in its list become
/// background. Each cluster gets its own label (1, 2, …) with style 1.
pub fn grow_clusters<P: Position>(
    g: &LabelGraph<P>,
    size: impl Fn(u32) -> usize,
    breadth_first: bool,
    rng: &mut impl Rng,
) -> Labels {
    const UNSET: u32 = u32::MAX;
    let n = g.len();
    let mut label = vec![UNSET; n];
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.shuffle(rng);
    let mut list: VecDeque<u32> = VecDeque::new();
    let mut next = 1u32;
    for seed in order {
        if label[seed as usize] != UNSET {
            continue;
        }
        let k = size(seed).max(1);
        let mut count = 0;
        list.clear();
        list.push_back(seed);
        while count < k {
            let Some(v) = list.pop_front() else { break };
            if label[v as usize] != UNSET {
                continue;
            }
            label[v as usize] = next;
            count += 1;
            let mut fresh: Vec<u32> = g
                .neighbors(v)
                .iter()
                .copied()
                .filter(|&u| label[u as usize] == UNSET)
                .collect();
            fresh.shuffle(rng);
            for u in fresh {
                if breadth_first {
                    list.push_back(u);
                } else {
                    list.push_front(u);
                }
            }
        }
        for &v in &list {
            if label[v as usize] == UNSET {
                label[v as usize] = 0;
            }
        }
        next += 1;
    }
    let style = label.iter().map(|&l| (l != 0) as u16).collect();
    Labels { label, style }
}

/// Round-robin clustering (thesis §4.4.2): `centres` random seeds each take one point in turn
/// from their own frontier until every point is labelled. Cluster `i` gets label `i` and style
/// `i % styles`.
pub fn round_robin<P: Position>(
    g: &LabelGraph<P>,
    centres: usize,
    styles: usize,
    rng: &mut impl Rng,
) -> Labels {
    const UNSET: u32 = u32::MAX;
    let n = g.len();
    let mut label = vec![UNSET; n];
    let mut seeds: Vec<u32> = (0..n as u32).collect();
    seeds.shuffle(rng);
    seeds.truncate(centres.clamp(1, n.max(1)));
    let mut fronts: Vec<VecDeque<u32>> = seeds.iter().map(|&s| VecDeque::from([s])).collect();
    let mut remaining = n;
    while remaining > 0 {
        let mut progressed = false;
        for (i, front) in fronts.iter_mut().enumerate() {
            while let Some(v) = front.pop_front() {
                if label[v as usize] != UNSET {
                    continue;
                }
                label[v as usize] = i as u32;
                remaining -= 1;
                progressed = true;
                front.extend(
                    g.neighbors(v)
                        .iter()
                        .copied()
                        .filter(|&u| label[u as usize] == UNSET),
                );
                break;
            }
        }
        if !progressed {
            // Components no centre reached: seed a new cluster there.
            let v = label.iter().position(|&l| l == UNSET).unwrap() as u32;
            fronts.push(VecDeque::from([v]));
        }
    }
    let style = label
        .iter()
        .map(|&l| (l as usize % styles.max(1)) as u16)
        .collect();
    Labels { label, style }
}

/// Branching structure (thesis fig. 4.17): an approximate Steiner tree through `terminals`
/// (Mehlhorn: minimum spanning tree of the terminals' graph-Voronoi adjacency, expanded to
/// shortest paths). Tree vertices are foreground, grown by `thickness` rings (any thickness:
/// the work does not grow with it).
pub fn branching<P: Position>(g: &LabelGraph<P>, terminals: &[u32], thickness: u32) -> Labels {
    let n = g.len();
    let mut fg = vec![false; n];
    if terminals.is_empty() {
        return binary(fg.into_iter());
    }
    let (dist, owner, pred) = g.multi_source_dijkstra(terminals);
    // Candidate terminal–terminal links through each edge between two Voronoi cells.
    let mut links: Vec<(OrdF32, u32, u32)> = Vec::new();
    for v in 0..n as u32 {
        for (u, len) in g.weighted_neighbors(v) {
            let (ov, ou) = (owner[v as usize], owner[u as usize]);
            if v < u && ov != ou && ov != u32::MAX && ou != u32::MAX {
                links.push((OrdF32(dist[v as usize] + len + dist[u as usize]), v, u));
            }
        }
    }
    links.sort_unstable_by(|a, b| a.0.cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut parent = crate::DisjointSets::new(terminals.len());
    let mark_path = |fg: &mut Vec<bool>, mut v: u32| {
        while v != u32::MAX && !fg[v as usize] {
            fg[v as usize] = true;
            v = pred[v as usize];
        }
    };
    for &t in terminals {
        fg[t as usize] = true;
    }
    for (_, v, u) in links {
        let (a, b) = (
            parent.find(owner[v as usize]),
            parent.find(owner[u as usize]),
        );
        if a != b {
            parent.join(a, b);
            mark_path(&mut fg, v);
            mark_path(&mut fg, u);
        }
    }
    // `thickness` rings, breadth-first from the tree: the same set as growing by every
    // neighbour `thickness` times (the graph is symmetric), in time independent of the
    // thickness; one past the graph's reach covers everything reachable.
    let mut ring: Vec<u32> = (0..n as u32).filter(|&v| fg[v as usize]).collect();
    let mut next = Vec::new();
    for _ in 0..thickness {
        if ring.is_empty() {
            break;
        }
        for &v in &ring {
            for &u in g.neighbors(v) {
                if !std::mem::replace(&mut fg[u as usize], true) {
                    next.push(u);
                }
            }
        }
        ring.clear();
        std::mem::swap(&mut ring, &mut next);
    }
    binary(fg.into_iter())
}

/// Irregular Voronoi / giraffe (thesis §5.5.2): each vertex takes the label of its nearest
/// site along the graph (sites `site_spacing` apart); vertices on a cell border, grown by
/// `width − 1` rings, become the outline (label 0, style 0). Cells get labels 1.. and style 1.
/// A width past what the cells can hold adds nothing more, and costs nothing more.
pub fn voronoi<P: Position>(
    g: &LabelGraph<P>,
    site_spacing: f32,
    width: u32,
    rng: &mut impl Rng,
) -> Labels {
    let sites = g.spread_sites(site_spacing, rng);
    let (_, owner, _) = g.multi_source_dijkstra(&sites);
    let n = g.len();
    // One side of each border (the cell with the larger index, side A) becomes outline; each
    // further unit of width adds one ring, alternately on side B (the smaller-index cell) and
    // deeper on side A, so the outline is `width` points thick (the thesis keeps d·w constant).
    let mut side_a: Vec<bool> = (0..n as u32)
        .map(|v| {
            g.neighbors(v)
                .iter()
                .any(|&u| owner[u as usize] < owner[v as usize])
        })
        .collect();
    let mut side_b = vec![false; n];
    // Rings that add nothing, in a row: after two (one of each side) nothing changes any
    // more, so a width past the cells' size costs no more than one that fills them.
    let mut idle = 0;
    for ring in 1..width.max(1) {
        if idle >= 2 {
            break;
        }
        let (from_a, into_b) = (ring % 2 == 1, ring % 2 == 1);
        let first_b = into_b && !side_b.iter().any(|&b| b);
        let grow: Vec<bool> = (0..n as u32)
            .map(|v| {
                let vi = v as usize;
                if side_a[vi] || side_b[vi] {
                    return false;
                }
                g.neighbors(v).iter().any(|&u| {
                    let ui = u as usize;
                    if first_b {
                        side_a[ui] && owner[vi] < owner[ui]
                    } else if from_a && into_b {
                        side_b[ui] && owner[vi] == owner[ui]
                    } else {
                        side_a[ui] && owner[vi] == owner[ui]
                    }
                })
            })
            .collect();
        let target = if into_b { &mut side_b } else { &mut side_a };
        let mut grew = false;
        for (t, g) in target.iter_mut().zip(grow) {
            grew |= g && !*t;
            *t |= g;
        }
        idle = if grew { 0 } else { idle + 1 };
    }
    let mut outline: Vec<bool> = side_a.iter().zip(&side_b).map(|(a, b)| *a || *b).collect();
    // Cell remnants of a few points cut off by the outline would show as specks: fold them
    // into the outline.
    let mut seen = vec![false; n];
    let mut stack = Vec::new();
    let mut island = Vec::new();
    for s in 0..n {
        if outline[s] || seen[s] {
            continue;
        }
        island.clear();
        seen[s] = true;
        stack.push(s as u32);
        while let Some(v) = stack.pop() {
            island.push(v);
            for &u in g.neighbors(v) {
                let u = u as usize;
                if !outline[u] && !seen[u] && owner[u] == owner[s] {
                    seen[u] = true;
                    stack.push(u as u32);
                }
            }
        }
        if island.len() < MIN_CELL_POINTS {
            for &v in &island {
                outline[v as usize] = true;
            }
        }
    }
    let label: Vec<u32> = (0..n)
        .map(|v| {
            if outline[v] {
                0
            } else {
                owner[v].wrapping_add(1)
            }
        })
        .collect();
    let style = label.iter().map(|&l| (l != 0) as u16).collect();
    Labels { label, style }
}

/// Smallest cell fragment kept by [`voronoi`]; smaller ones join the outline.
const MIN_CELL_POINTS: usize = 4;

/// Every vertex its own label, style 1 (rounded spots, thesis §5.4.1).
pub fn unique<P: Position>(g: &LabelGraph<P>) -> Labels {
    Labels {
        label: (1..=g.len() as u32).collect(),
        style: vec![1; g.len()],
    }
}

/// Bands of a linear function of position: label `⌊p·direction / width⌋` (shifted to start
/// at 0), style `label % styles`. On a surface graph the bands follow height or any direction.
pub fn bands<P: Position>(
    g: &LabelGraph<P>,
    direction: [f32; 3],
    width: f32,
    styles: usize,
) -> Labels {
    let value = |p: P| (0..P::DIM).map(|k| p.coord(k) * direction[k]).sum::<f32>() / width;
    let raw: Vec<i64> = g
        .positions()
        .iter()
        .map(|&p| value(p).floor() as i64)
        .collect();
    let lo = raw.iter().copied().min().unwrap_or(0);
    let label: Vec<u32> = raw.iter().map(|&b| (b - lo) as u32).collect();
    let style = label
        .iter()
        .map(|&l| (l as usize % styles.max(1)) as u16)
        .collect();
    Labels { label, style }
}

/// Label = tag (one label per grid row: smooth stripes, thesis §5.4.2); style = tag % styles.
pub fn by_tag(tags: &[u32], styles: usize) -> Labels {
    Labels {
        label: tags.to_vec(),
        style: tags
            .iter()
            .map(|&t| (t as usize % styles.max(1)) as u16)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::delaunay;
    use glam::Vec2;
    use rand::SeedableRng;

    fn graph() -> LabelGraph<Vec2> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let dom = crate::points::Domain {
            periodic: false,
            margin: 0.0,
        };
        let pts = crate::points::poisson(dom, 0.03, None, &mut rng).unwrap();
        let mesh = delaunay(&pts, None).unwrap();
        LabelGraph::from_mesh(&mesh, mesh.num_vertices())
    }

    fn rng() -> rand_pcg::Pcg64Mcg {
        rand_pcg::Pcg64Mcg::seed_from_u64(9)
    }

    #[test]
    fn clusters_respect_size_and_are_connected() {
        let g = graph();
        for bfs in [true, false] {
            let l = grow_clusters(&g, |_| 8, bfs, &mut rng());
            let mut sizes = std::collections::HashMap::new();
            for &x in &l.label {
                if x != 0 {
                    *sizes.entry(x).or_insert(0) += 1;
                }
            }
            assert!(sizes.values().all(|&s| s <= 8));
            assert!(sizes.values().filter(|&&s| s == 8).count() > sizes.len() / 3);
            assert!(l.label.iter().all(|&x| x != u32::MAX));
        }
    }

    #[test]
    fn round_robin_labels_everything() {
        let g = graph();
        let l = round_robin(&g, 5, 3, &mut rng());
        assert!(l.label.iter().all(|&x| x < 5));
        assert!(l.style.iter().all(|&s| s < 3));
    }

    #[test]
    fn branching_connects_terminals() {
        let g = graph();
        let terms = [0u32, 100, 200, 300];
        let l = branching(&g, &terms, 0);
        // The foreground is one connected tree containing all terminals.
        let fg: Vec<bool> = l.label.iter().map(|&x| x == 1).collect();
        let mut seen = vec![false; g.len()];
        let mut stack = vec![0u32];
        seen[0] = true;
        while let Some(v) = stack.pop() {
            for &u in g.neighbors(v) {
                if fg[u as usize] && !seen[u as usize] {
                    seen[u as usize] = true;
                    stack.push(u);
                }
            }
        }
        assert!(terms.iter().all(|&t| seen[t as usize]));
        assert!(fg.iter().filter(|&&f| f).count() < g.len() / 4);
    }

    #[test]
    fn voronoi_cells_are_separated_by_outline() {
        let g = graph();
        let l = voronoi(&g, 0.2, 1, &mut rng());
        for v in 0..g.len() as u32 {
            for &u in g.neighbors(v) {
                let (a, b) = (l.label[v as usize], l.label[u as usize]);
                assert!(a == b || a == 0 || b == 0, "cells touch without outline");
            }
        }
        assert!(l.label.iter().filter(|&&x| x == 0).count() > 0);
    }
}
