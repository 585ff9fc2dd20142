//! Chart segmentation: variational shape approximation (Cohen-Steiner et al. 2004, the L2,1
//! normal metric) grown over manifold edges, plus the two-way splits used when a chart's
//! parameterisation is rejected.

use glam::DVec3;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::mesh::{Mesh, NONE};

/// A set of triangles with adjacency restricted to the set (local indices).
pub(crate) struct Patch {
    /// Global triangle ids, sorted.
    pub tris: Vec<u32>,
    pub adj: Vec<[u32; 3]>,
}

impl Patch {
    pub fn new(mesh: &Mesh, mut tris: Vec<u32>) -> Patch {
        tris.sort_unstable();
        if tris.len() > 1 << 16 {
            // A large share of the mesh: a dense map beats a binary search per edge.
            let mut local = vec![NONE; mesh.tris.len()];
            for (i, &t) in tris.iter().enumerate() {
                local[t as usize] = i as u32;
            }
            let adj = tris
                .iter()
                .map(|&t| {
                    mesh.adj[t as usize].map(|u| if u == NONE { NONE } else { local[u as usize] })
                })
                .collect();
            return Patch { tris, adj };
        }
        let adj = tris
            .iter()
            .map(|&t| {
                mesh.adj[t as usize].map(|u| {
                    if u == NONE {
                        NONE
                    } else {
                        tris.binary_search(&u).map_or(NONE, |i| i as u32)
                    }
                })
            })
            .collect();
        Patch { tris, adj }
    }

    fn len(&self) -> usize {
        self.tris.len()
    }

    /// Area-weighted mean of per-triangle `normals` over the patch (+Z if they cancel).
    pub fn mean_normal(&self, mesh: &Mesh, normals: &[DVec3]) -> DVec3 {
        self.tris
            .iter()
            .fold(DVec3::ZERO, |s, &g| {
                s + normals[g as usize] * mesh.area[g as usize]
            })
            .try_normalize()
            .unwrap_or(DVec3::Z)
    }
}

/// What region growing works on: the triangles of a patch, or clusters of them (a coarse
/// level for large meshes).
trait Graph {
    fn len(&self) -> usize;
    /// Neighbours of node `t`; [`NONE`] entries are skipped.
    fn neighbours(&self, t: u32) -> &[u32];
    /// Unit (smoothed) normal.
    fn normal(&self, t: u32) -> DVec3;
    fn area(&self, t: u32) -> f64;
}

/// The triangles of a patch.
struct Fine<'a> {
    mesh: &'a Mesh,
    patch: &'a Patch,
}

impl Graph for Fine<'_> {
    fn len(&self) -> usize {
        self.patch.len()
    }
    fn neighbours(&self, t: u32) -> &[u32] {
        &self.patch.adj[t as usize]
    }
    fn normal(&self, t: u32) -> DVec3 {
        self.mesh.smooth_normal[self.patch.tris[t as usize] as usize]
    }
    fn area(&self, t: u32) -> f64 {
        self.mesh.area[self.patch.tris[t as usize] as usize]
    }
}

/// Connected clusters of about `size` triangles, with their area-weighted normals and the
/// clusters they share an edge with (CSR).
struct Coarse {
    /// Cluster of each triangle of the fine graph.
    of: Vec<u32>,
    start: Vec<u32>,
    adj: Vec<u32>,
    normal: Vec<DVec3>,
    area: Vec<f64>,
}

impl Graph for Coarse {
    fn len(&self) -> usize {
        self.normal.len()
    }
    fn neighbours(&self, t: u32) -> &[u32] {
        &self.adj[self.start[t as usize] as usize..self.start[t as usize + 1] as usize]
    }
    fn normal(&self, t: u32) -> DVec3 {
        self.normal[t as usize]
    }
    fn area(&self, t: u32) -> f64 {
        self.area[t as usize]
    }
}

/// Fine graphs above this many nodes are segmented on clusters first: each region-growing
/// pass costs about the node count, and the Lloyd rounds need many passes.
const COARSE_NODES: usize = 1 << 14;

impl Coarse {
    /// Breadth-first clusters in triangle order, about `nodes` of them; `None` if that
    /// would be fewer than 8 triangles per cluster.
    fn build(fine: &Fine, nodes: usize) -> Option<Coarse> {
        let n = fine.len();
        let size = n / nodes;
        if size < 8 {
            return None;
        }
        let mut of = vec![NONE; n];
        // Members of each cluster, contiguous and in visiting order.
        let mut members: Vec<u32> = Vec::with_capacity(n);
        let mut first = vec![0u32];
        for s in 0..n as u32 {
            if of[s as usize] != NONE {
                continue;
            }
            let c = first.len() as u32 - 1;
            let begin = members.len();
            of[s as usize] = c;
            members.push(s);
            let mut next = begin;
            while next < members.len() && members.len() - begin < size {
                let t = members[next];
                next += 1;
                for &u in fine.neighbours(t) {
                    if u != NONE && of[u as usize] == NONE && members.len() - begin < size {
                        of[u as usize] = c;
                        members.push(u);
                    }
                }
            }
            first.push(members.len() as u32);
        }
        let clusters = first.len() - 1;
        let mut start = Vec::with_capacity(clusters + 1);
        start.push(0u32);
        let mut adj = Vec::new();
        let mut normal = Vec::with_capacity(clusters);
        let mut area = Vec::with_capacity(clusters);
        let mut around: Vec<u32> = Vec::new();
        for c in 0..clusters {
            let list = &members[first[c] as usize..first[c + 1] as usize];
            let (mut sum, mut a) = (DVec3::ZERO, 0.0);
            around.clear();
            for &t in list {
                sum += fine.normal(t) * fine.area(t);
                a += fine.area(t);
                for &u in fine.neighbours(t) {
                    if u != NONE && of[u as usize] != c as u32 {
                        around.push(of[u as usize]);
                    }
                }
            }
            around.sort_unstable();
            around.dedup();
            adj.extend_from_slice(&around);
            start.push(adj.len() as u32);
            normal.push(sum.try_normalize().unwrap_or(fine.normal(list[0])));
            area.push(a);
        }
        Some(Coarse {
            of,
            start,
            adj,
            normal,
            area,
        })
    }
}

/// A heap entry: `(cost, triangle, region)` packed into one integer that orders like the
/// tuple, so that comparing two is cheap. Non-negative finite costs order like their bit
/// patterns, which keeps the heap total and deterministic (ties broken by triangle, then
/// region).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct HeapItem(Reverse<u128>);

impl HeapItem {
    /// Pops after every other entry.
    const LAST: HeapItem = HeapItem(Reverse(u128::MAX));

    fn new(cost: f64, t: u32, r: u32) -> HeapItem {
        HeapItem(Reverse(
            (cost.to_bits() as u128) << 64 | (t as u128) << 32 | r as u128,
        ))
    }

    /// Cost, triangle, region.
    fn get(self) -> (f64, u32, u32) {
        let v = self.0.0;
        (f64::from_bits((v >> 64) as u64), (v >> 32) as u32, v as u32)
    }
}

/// Grows all regions at once from their seeds, cheapest triangle first.
fn grow<G: Graph>(graph: &G, seeds: &[u32], proxies: &[DVec3]) -> Vec<u32> {
    let mut label = vec![NONE; graph.len()];
    // The best entry pushed so far for each triangle: a later one that does not beat it
    // could never be popped first, so it is not pushed at all.
    let mut best = vec![HeapItem::LAST; graph.len()];
    let mut heap: BinaryHeap<HeapItem> = BinaryHeap::with_capacity(graph.len());
    for (r, &s) in seeds.iter().enumerate() {
        let item = HeapItem::new(0.0, s, r as u32);
        if item > best[s as usize] {
            best[s as usize] = item;
            heap.push(item);
        }
    }
    expand(graph, proxies, &mut label, &mut best, &mut heap);
    label
}

/// The priority of node `u` joining region `r`, as a heap entry.
fn entry<G: Graph>(graph: &G, proxies: &[DVec3], label: &[u32], u: u32, r: u32) -> HeapItem {
    let d = graph.normal(u) - proxies[r as usize];
    let c = graph.area(u) * d.length_squared();
    // Triangles already bordered by the region on two sides go first: keeps boundaries
    // straight where normals are noisy.
    let k = graph
        .neighbours(u)
        .iter()
        .filter(|&&w| w != NONE && label[w as usize] == r)
        .count();
    let c = if k >= 2 { 0.3 * c } else { c };
    HeapItem::new(c, u, r)
}

/// Pops the cheapest entry and labels its node, until every node reachable is labelled.
fn expand<G: Graph>(
    graph: &G,
    proxies: &[DVec3],
    label: &mut [u32],
    best: &mut [HeapItem],
    heap: &mut BinaryHeap<HeapItem>,
) {
    while let Some((_, t, r)) = heap.pop().map(HeapItem::get) {
        if label[t as usize] != NONE {
            continue;
        }
        label[t as usize] = r;
        for &u in graph.neighbours(t) {
            if u != NONE && label[u as usize] == NONE {
                let item = entry(graph, proxies, label, u, r);
                if item > best[u as usize] {
                    best[u as usize] = item;
                    heap.push(item);
                }
            }
        }
    }
}

/// Grows the regions into the unlabelled nodes from the labelled ones around them, like
/// [`grow`] does from seeds.
fn regrow<G: Graph>(graph: &G, proxies: &[DVec3], label: &mut [u32]) {
    let mut best = vec![HeapItem::LAST; graph.len()];
    let mut heap: BinaryHeap<HeapItem> = BinaryHeap::new();
    for t in 0..graph.len() as u32 {
        if label[t as usize] != NONE {
            continue;
        }
        for &u in graph.neighbours(t) {
            if u != NONE && label[u as usize] != NONE {
                let item = entry(graph, proxies, label, t, label[u as usize]);
                if item > best[t as usize] {
                    best[t as usize] = item;
                    heap.push(item);
                }
            }
        }
    }
    expand(graph, proxies, label, &mut best, &mut heap);
}

/// Relabels so that each region is connected: a region in several pieces becomes several
/// regions (numbered by their first node). Returns the region count.
fn connected(patch: &Patch, label: &mut [u32]) -> usize {
    let mut out = vec![NONE; label.len()];
    let mut stack = Vec::new();
    let mut regions = 0u32;
    for s in 0..label.len() {
        if out[s] != NONE {
            continue;
        }
        out[s] = regions;
        stack.push(s as u32);
        while let Some(t) = stack.pop() {
            for &u in &patch.adj[t as usize] {
                if u != NONE && out[u as usize] == NONE && label[u as usize] == label[s] {
                    out[u as usize] = regions;
                    stack.push(u);
                }
            }
        }
        regions += 1;
    }
    label.copy_from_slice(&out);
    regions as usize
}

/// Area-weighted mean normal per region and the triangle closest to it.
fn fit<G: Graph>(graph: &G, label: &[u32], regions: usize) -> (Vec<DVec3>, Vec<u32>) {
    let mut sum = vec![DVec3::ZERO; regions];
    for (i, &r) in label.iter().enumerate() {
        sum[r as usize] += graph.normal(i as u32) * graph.area(i as u32);
    }
    let proxies: Vec<DVec3> = sum
        .iter()
        .map(|s| s.try_normalize().unwrap_or(DVec3::Z))
        .collect();
    let mut best = vec![(f64::INFINITY, NONE); regions];
    for (i, &r) in label.iter().enumerate() {
        let d = (graph.normal(i as u32) - proxies[r as usize]).length_squared();
        if d < best[r as usize].0 {
            best[r as usize] = (d, i as u32);
        }
    }
    (proxies, best.iter().map(|b| b.1).collect())
}

fn regions_to_lists(patch: &Patch, label: &[u32], regions: usize) -> Vec<Vec<u32>> {
    let mut out = vec![Vec::new(); regions];
    for (i, &r) in label.iter().enumerate() {
        out[r as usize].push(patch.tris[i]);
    }
    out.retain(|c| !c.is_empty());
    out
}

/// Splits every non-degenerate triangle into charts whose (smoothed) normals stay within
/// `acos(cos_max)` of the chart's mean normal.
pub(crate) fn segment(mesh: &Mesh, cos_max: f64) -> Vec<Vec<u32>> {
    segment_at(mesh, cos_max, COARSE_NODES)
}

/// [`segment`], on about `coarse_nodes` clusters first if there are at least 8 triangles
/// per cluster.
pub(crate) fn segment_at(mesh: &Mesh, cos_max: f64, coarse_nodes: usize) -> Vec<Vec<u32>> {
    let all: Vec<u32> = (0..mesh.tris.len() as u32)
        .filter(|&t| !mesh.degenerate[t as usize])
        .collect();
    if all.is_empty() {
        return Vec::new();
    }
    let patch = Patch::new(mesh, all);
    let fine = Fine {
        mesh,
        patch: &patch,
    };
    let (mut label, regions) = match Coarse::build(&fine, coarse_nodes) {
        Some(coarse) => {
            // Regions found on the clusters. The triangles of clusters on a region boundary
            // are then grown again from the rest (and each region's seed), with the
            // regions' triangle normals, which puts the boundaries between triangles.
            let (coarse_label, regions) = vsa(&coarse, cos_max);
            let mut label: Vec<u32> = coarse
                .of
                .iter()
                .map(|&c| coarse_label[c as usize])
                .collect();
            let (proxies, seeds) = fit(&fine, &label, regions);
            let on_boundary: Vec<bool> = (0..coarse.len() as u32)
                .map(|c| {
                    let r = coarse_label[c as usize];
                    coarse
                        .neighbours(c)
                        .iter()
                        .any(|&d| coarse_label[d as usize] != r)
                })
                .collect();
            let mut keep = vec![false; label.len()];
            for &s in &seeds {
                keep[s as usize] = true;
            }
            for (t, l) in label.iter_mut().enumerate() {
                if on_boundary[coarse.of[t] as usize] && !keep[t] {
                    *l = NONE;
                }
            }
            regrow(&fine, &proxies, &mut label);
            let regions = connected(&patch, &mut label);
            (label, regions)
        }
        None => vsa(&fine, cos_max),
    };
    smooth_boundaries(&patch, &mut label);
    regions_to_lists(&patch, &label, regions)
}

/// Variational shape approximation over the graph: a label per node and the region count.
fn vsa<G: Graph>(graph: &G, cos_max: f64) -> (Vec<u32>, usize) {
    // Initial partition: flood fill within a cone around each seed's normal. It also gives
    // every connected component at least one region.
    let mut label = vec![NONE; graph.len()];
    let mut seeds = Vec::new();
    let mut stack = Vec::new();
    for s in 0..graph.len() {
        if label[s] != NONE {
            continue;
        }
        let r = seeds.len() as u32;
        seeds.push(s as u32);
        let ns = graph.normal(s as u32);
        label[s] = r;
        stack.push(s as u32);
        while let Some(t) = stack.pop() {
            for &u in graph.neighbours(t) {
                if u != NONE && label[u as usize] == NONE && graph.normal(u).dot(ns) >= cos_max {
                    label[u as usize] = r;
                    stack.push(u);
                }
            }
        }
    }
    let (mut proxies, mut seeds) = fit(graph, &label, seeds.len());

    // Lloyd relaxation, adding a region wherever the cone is still violated.
    for _round in 0..8 {
        for _ in 0..2 {
            label = grow(graph, &seeds, &proxies);
            (proxies, seeds) = fit(graph, &label, seeds.len());
        }
        let mut worst = vec![(cos_max, NONE); seeds.len()];
        for (i, &r) in label.iter().enumerate() {
            let d = graph.normal(i as u32).dot(proxies[r as usize]);
            if d < worst[r as usize].0 {
                worst[r as usize] = (d, i as u32);
            }
        }
        let mut added = false;
        for &(_, t) in &worst {
            if t != NONE {
                seeds.push(t);
                proxies.push(graph.normal(t));
                added = true;
            }
        }
        if !added {
            break;
        }
    }
    (grow(graph, &seeds, &proxies), seeds.len())
}

/// Moves "teeth" (a triangle with two edge neighbours in one other chart) across, which
/// straightens the zigzag boundaries noisy normals leave. Charts then pack tighter. A tooth
/// has at most one neighbour in its own chart, so no path through its chart uses it:
/// charts stay connected.
fn smooth_boundaries(patch: &Patch, label: &mut [u32]) {
    for _ in 0..4 {
        let mut moved = false;
        for t in 0..patch.len() {
            let mine = label[t];
            let nb = patch.adj[t].map(|u| if u == NONE { NONE } else { label[u as usize] });
            let other = if nb[0] != mine && nb[0] != NONE && (nb[0] == nb[1] || nb[0] == nb[2]) {
                nb[0]
            } else if nb[1] != mine && nb[1] != NONE && nb[1] == nb[2] {
                nb[1]
            } else {
                continue;
            };
            label[t] = other;
            moved = true;
        }
        if !moved {
            break;
        }
    }
}

/// Farthest triangle from `from` by Dijkstra over centroid distances (ties: lowest index).
fn dijkstra(mesh: &Mesh, patch: &Patch, sources: &[u32]) -> (Vec<f64>, Vec<u32>) {
    let mut dist = vec![f64::INFINITY; patch.len()];
    let mut label = vec![NONE; patch.len()];
    let mut heap: BinaryHeap<HeapItem> = BinaryHeap::new();
    for (r, &s) in sources.iter().enumerate() {
        heap.push(HeapItem::new(0.0, s, r as u32));
    }
    while let Some((d, t, r)) = heap.pop().map(HeapItem::get) {
        if label[t as usize] != NONE {
            continue;
        }
        label[t as usize] = r;
        dist[t as usize] = d;
        let c = mesh.centroid[patch.tris[t as usize] as usize];
        for &u in &patch.adj[t as usize] {
            if u != NONE && label[u as usize] == NONE {
                let nd = d + c.distance(mesh.centroid[patch.tris[u as usize] as usize]);
                heap.push(HeapItem::new(nd, u, r));
            }
        }
    }
    (dist, label)
}

fn farthest(dist: &[f64]) -> u32 {
    let mut best = 0;
    for (i, &d) in dist.iter().enumerate() {
        if d > dist[best] {
            best = i;
        }
    }
    best as u32
}

/// Splits a rejected chart in two (or more, if it was not connected).
///
/// `by_normal` seeds the halves at the two most different normals, which is what cures too
/// much stretch; otherwise (flips, self-overlap) the chart is cut across its longest extent.
pub(crate) fn split(mesh: &Mesh, tris: &[u32], by_normal: bool) -> Vec<Vec<u32>> {
    let patch = Patch::new(mesh, tris.to_vec());
    if patch.len() < 2 {
        return vec![patch.tris];
    }
    if by_normal {
        let mean = patch.mean_normal(mesh, &mesh.smooth_normal);
        let pick = |reference: DVec3| {
            let mut best = (f64::INFINITY, 0u32);
            for (i, &g) in patch.tris.iter().enumerate() {
                let d = mesh.smooth_normal[g as usize].dot(reference);
                if d < best.0 {
                    best = (d, i as u32);
                }
            }
            best.1
        };
        let a = pick(mean);
        let b = pick(mesh.smooth_normal[patch.tris[a as usize] as usize]);
        if a != b {
            let mut seeds = vec![a, b];
            let mut proxies: Vec<DVec3> = seeds
                .iter()
                .map(|&s| mesh.smooth_normal[patch.tris[s as usize] as usize])
                .collect();
            let fine = Fine {
                mesh,
                patch: &patch,
            };
            let mut label = grow(&fine, &seeds, &proxies);
            for _ in 0..3 {
                (proxies, seeds) = fit(&fine, &label, 2);
                if seeds[0] == seeds[1] {
                    break;
                }
                label = grow(&fine, &seeds, &proxies);
            }
            let parts = regions_to_lists(&patch, &label, 2);
            // A lopsided normal split (a sliver off the rim) makes little progress; then cut
            // geometrically instead.
            let small = parts.iter().map(|p| p.len()).min().unwrap_or(0);
            if parts.len() == 2 && small * 20 >= patch.len() {
                return parts;
            }
        }
    }
    let (d0, lab0) = dijkstra(mesh, &patch, &[0]);
    if lab0.contains(&NONE) {
        // Not connected: return the components (cannot happen for grown charts, but cheap).
        let mut parts = vec![Vec::new(), Vec::new()];
        for (i, &l) in lab0.iter().enumerate() {
            parts[(l == NONE) as usize].push(patch.tris[i]);
        }
        return parts;
    }
    let a = farthest(&d0);
    let (da, _) = dijkstra(mesh, &patch, &[a]);
    let b = farthest(&da);
    let (_, label) = dijkstra(mesh, &patch, &[a, b]);
    regions_to_lists(&patch, &label, 2)
}
