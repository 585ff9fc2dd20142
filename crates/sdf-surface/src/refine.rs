//! Adaptive refinement of a triangle mesh by longest-edge bisection (Rivara's LEPP
//! algorithm), for the surface graph's Voronoi labelling.
//!
//! Every triangle whose longest edge exceeds a target length is bisected at the midpoint of
//! its longest edge, together with the neighbour across that edge; where that edge is not the
//! neighbour's longest, the neighbour is bisected first (recursively along the "longest-edge
//! propagation path"). The result is conforming (no hanging vertices), keeps the orientation
//! and the surface of the input, and refines only where the input is coarse: a mesh whose
//! triangles are already small relative to the target is left nearly alone, and a mesh with a
//! few huge triangles (long slivers included) gets small triangles everywhere without
//! multiplying the fine parts.
//!
//! The bisections form a binary tree per input triangle, stored compactly so that a point
//! given on the input mesh (triangle and barycentrics) is found in the refined mesh by a
//! descent of a few dozen steps at most. Everything is sequential and depends only on the
//! input, so the result is the same for any thread count.

use std::sync::Arc;

use glam::Vec3;
use rayon::prelude::*;

use crate::adjacency::{Adjacency, Neighbours};
use crate::mesh::NONE;
use crate::patch::Patches;
use crate::simd;
#[cfg(target_arch = "x86_64")]
use crate::simd::Level;

/// Tree entries with this bit set are leaves: the low bits are the refined triangle.
pub(crate) const LEAF: u32 = 1 << 31;
/// Every input triangle is refined until its edges are at most this fraction of its own
/// longest edge (and of the target length): fine parts of the input (thin horns, tails) are
/// fine because they are curved, and their cells need the extra resolution to come out as
/// disks.
const RELATIVE: f32 = 0.5;
/// The relative refinement stops at half the target edge on input triangles whose
/// neighbours all lie within this angle of their plane: a dense scan of a smooth surface is
/// fine enough already, while thin curved parts (and rims) keep it.
const FLAT_ANGLE_DEG: f32 = 10.0;
/// Leaves holding several points are bisected at most this deep.
const MAX_DEPTH: u8 = 48;
/// Most nodes any refinement may have: inner entries of the tree hold `first_child << 2`
/// below the [`LEAF`] bit.
const MAX_NODES: usize = (1 << 29) - 8;

/// The refined mesh and the bisection trees over the input triangles. Its arrays are
/// shared: the cache keeps an unchanged refinement that several builds and their graphs
/// read.
#[derive(Clone)]
pub(crate) struct Refinement {
    /// Vertex positions: the input's, then the midpoints.
    pub positions: Arc<Vec<Vec3>>,
    /// Refined triangles (the leaves of the trees), corners in input orientation.
    pub triangles: Arc<Vec<[u32; 3]>>,
    /// Refined vertices on an input border (or non-manifold edge).
    pub border: Arc<Vec<bool>>,
    /// Deepest bisection level.
    pub depth: u32,
    /// Bisection trees: entry `t < input triangles` is the root of input triangle `t`. A leaf
    /// is `LEAF | refined triangle`; an inner node `first_child << 2 | k` with children
    /// `first_child` (holding corner `k + 1`) and `first_child + 1` (holding corner `k + 2`),
    /// split at the midpoint of the edge opposite corner `k`.
    pub tree: Arc<Vec<u32>>,
    roots: usize,
    /// From a cached refinement: its adjacency, and what differs here.
    kept: Option<Kept>,
}

/// What a refinement from a [`RefineCache`] shares with the cached one.
#[derive(Clone)]
struct Kept {
    /// The cached refinement's target edge (its bits).
    edge: u32,
    /// Its vertex adjacency.
    adjacency: Arc<Adjacency>,
    /// The vertices whose rows differ here (those of the triangles the separation bisected,
    /// and the new ones), sorted.
    touched: Vec<u32>,
}

impl Refinement {
    /// Number of input triangles (tree roots).
    pub fn roots(&self) -> usize {
        self.roots
    }

    /// The vertex adjacency of the refined mesh: the cached refinement's with the rows the
    /// separation changed made again, or made afresh.
    pub(crate) fn neighbours(&self) -> Neighbours {
        match &self.kept {
            Some(k) => Neighbours::patched(
                k.adjacency.clone(),
                &self.positions,
                &self.triangles,
                &k.touched,
            ),
            None => Neighbours::fresh(&self.positions, &self.triangles),
        }
    }

    /// From a cached refinement: its target edge's bits and the vertices that differ from it
    /// here (sorted; every vertex the cached one does not have is among them). Two
    /// refinements from one cached one have the same vertices but for those, with the same
    /// neighbours and positions.
    pub(crate) fn cached(&self) -> Option<(u32, &[u32])> {
        self.kept.as_ref().map(|k| (k.edge, &k.touched[..]))
    }
}

/// Work state of the bisection.
#[derive(Clone)]
struct Bisection {
    pos: Vec<Vec3>,
    border: Vec<bool>,
    node: Vec<Node>,
    /// Most nodes allowed; a bisection that would pass it is not made.
    max_nodes: usize,
    /// Most nodes seen at a budget check: a run passes every check of any budget of at
    /// least `peak + 4`, with the same result.
    peak: usize,
    /// While points are separated in a cached bisection: the nodes it had before, and the
    /// earlier values of those of them that the separation changed, so that it can be
    /// undone ([`Bisection::undo`]) instead of separating in a copy.
    log: Option<(usize, Vec<(u32, Node)>)>,
}

/// The refinement to the target edge alone (before points crowding one refined triangle are
/// separated), kept between graph builds on one mesh with one spacing: the fitting rounds
/// change the points, not the spacing, so only the separation is made again. The result is
/// that of [`refine`] without a cache, to the bit; its vertex adjacency is kept as well, so
/// that a build remakes only the rows its separation changed.
#[derive(Default)]
pub(crate) struct RefineCache {
    entries: Vec<CacheEntry>,
}

/// One refinement of a [`RefineCache`].
struct CacheEntry {
    /// The target edge's bits.
    edge: u32,
    /// The bisection after the target-edge pass.
    bisection: Bisection,
    /// Its vertex adjacency, once made.
    adjacency: Option<Arc<Adjacency>>,
    /// The refinement itself, once a build needed it unchanged (no points to separate).
    unchanged: Option<Refinement>,
}

impl CacheEntry {
    fn new(edge: u32, bisection: Bisection) -> CacheEntry {
        CacheEntry {
            edge,
            bisection,
            adjacency: None,
            unchanged: None,
        }
    }

    fn adjacency(&mut self) -> Arc<Adjacency> {
        let b = &self.bisection;
        self.adjacency
            .get_or_insert_with(|| {
                let leaves: Vec<[u32; 3]> = b
                    .node
                    .par_iter()
                    .filter(|n| n.child == NONE)
                    .map(|n| n.tri)
                    .collect();
                Arc::new(Adjacency::new(&b.pos, &leaves))
            })
            .clone()
    }
}

/// One node of the bisection trees. One record per node, so that a bisection, which reads
/// and writes the nodes on both sides of an edge, touches one place in memory per node.
#[derive(Clone, Copy)]
struct Node {
    tri: [u32; 3],
    /// Neighbour across the edge opposite each corner (leaves only).
    adj: [u32; 3],
    /// First child, or [`NONE`] for a leaf.
    child: u32,
    /// Squared length of the longest edge.
    long_len: f32,
    /// Squared edge length below which the node needs no refinement (inherited from the root).
    limit: f32,
    /// Corner opposite the longest edge.
    long_k: u8,
    /// Corner opposite the split edge (inner nodes).
    split: u8,
    depth: u8,
}

#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

/// Corner of triangle `v` opposite its longest edge, with that edge's squared length; ties go
/// to the smaller edge key, so that the order of edges is strict and LEPP always terminates.
#[inline]
fn longest_edge(pos: &[Vec3], v: [u32; 3]) -> (u8, f32) {
    let mut best = (0usize, -1.0f32, 0u64);
    for k in 0..3 {
        let (a, b) = (v[(k + 1) % 3], v[(k + 2) % 3]);
        let l = pos[a as usize].distance_squared(pos[b as usize]);
        // The edge key only matters between equal lengths.
        if l > best.1 || (l == best.1 && edge_key(a, b) < best.2) {
            best = (k, l, edge_key(a, b));
        }
    }
    (best.0 as u8, best.1)
}

impl Bisection {
    /// Corner opposite the longest edge of node `t`, with that edge's squared length.
    #[inline]
    fn longest(&self, t: u32) -> (usize, f32) {
        let n = &self.node[t as usize];
        (n.long_k as usize, n.long_len)
    }

    /// Splits leaf `t` at vertex `m` on the edge opposite corner `k`. Returns the children
    /// holding corner `k + 1` and corner `k + 2`; their adjacency across the split edge is
    /// left to the caller.
    fn bisect(&mut self, t: u32, k: usize, m: u32) -> (u32, u32) {
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        let parent = self.node[t as usize];
        let (v, adj) = (parent.tri, parent.adj);
        let c0 = self.node.len() as u32;
        let c1 = c0 + 1;
        let mut v1 = v;
        v1[k2] = m;
        let mut v2 = v;
        v2[k1] = m;
        let mut a1 = [NONE; 3];
        a1[k1] = c1;
        a1[k2] = adj[k2];
        let mut a2 = [NONE; 3];
        a2[k1] = adj[k1];
        a2[k2] = c0;
        // Outer neighbours across (k, k + 1) and (k + 2, k) now see the children.
        for (x, c, e) in [
            (adj[k2], c0, edge_key(v[k], v[k1])),
            (adj[k1], c1, edge_key(v[k2], v[k])),
        ] {
            if x != NONE {
                self.note(x);
                let nx = &mut self.node[x as usize];
                let w = nx.tri;
                for s in 0..3 {
                    if nx.adj[s] == t && edge_key(w[(s + 1) % 3], w[(s + 2) % 3]) == e {
                        nx.adj[s] = c;
                    }
                }
            }
        }
        let child = |tri: [u32; 3], adj: [u32; 3]| {
            let (long_k, long_len) = longest_edge(&self.pos, tri);
            Node {
                tri,
                adj,
                child: NONE,
                long_len,
                limit: parent.limit,
                long_k,
                split: 0,
                depth: parent.depth + 1,
            }
        };
        let children = [child(v1, a1), child(v2, a2)];
        self.node.extend(children);
        self.note(t);
        let p = &mut self.node[t as usize];
        p.child = c0;
        p.split = k as u8;
        (c0, c1)
    }

    /// Bisects leaf `t` across its longest edge, first bisecting whatever the longest-edge
    /// propagation path requires. Returns `false`, leaving the mesh conforming but `t`
    /// perhaps unsplit, if that would pass the node budget.
    fn lepp(&mut self, t: u32, stack: &mut Vec<u32>) -> bool {
        stack.clear();
        stack.push(t);
        while let Some(&x) = stack.last() {
            // A step adds at most four nodes.
            self.peak = self.peak.max(self.node.len());
            if self.node.len() + 4 > self.max_nodes {
                return false;
            }
            if self.node[x as usize].child != NONE {
                stack.pop();
                continue;
            }
            let (k, _) = self.longest(x);
            let v = self.node[x as usize].tri;
            let (b, c) = (v[(k + 1) % 3], v[(k + 2) % 3]);
            let u = self.node[x as usize].adj[k];
            if u == NONE {
                let m = self.midpoint(b, c, true);
                self.bisect(x, k, m);
                stack.pop();
                continue;
            }
            let (ku, _) = self.longest(u);
            let vu = self.node[u as usize].tri;
            if edge_key(vu[(ku + 1) % 3], vu[(ku + 2) % 3]) != edge_key(b, c) {
                // The neighbour's longest edge is longer: split it first.
                stack.push(u);
                continue;
            }
            let m = self.midpoint(b, c, false);
            let (xb, xc) = self.bisect(x, k, m);
            let (u1, u2) = self.bisect(u, ku, m);
            let (ub, uc) = if vu[(ku + 1) % 3] == b {
                (u1, u2)
            } else {
                (u2, u1)
            };
            self.node[xb as usize].adj[k] = ub;
            self.node[ub as usize].adj[ku] = xb;
            self.node[xc as usize].adj[k] = uc;
            self.node[uc as usize].adj[ku] = xc;
            stack.pop();
        }
        true
    }

    /// Keeps node `n`'s value for [`Bisection::undo`] if the log is on and `n` is older.
    #[inline]
    fn note(&mut self, n: u32) {
        if let Some((base, log)) = &mut self.log
            && (n as usize) < *base
        {
            log.push((n, self.node[n as usize]));
        }
    }

    /// Starts logging changes (see [`Bisection::log`]), with `max_nodes` as the budget.
    fn start_log(&mut self, max_nodes: usize) -> (usize, usize, usize) {
        let saved = (self.max_nodes, self.peak, self.pos.len());
        self.max_nodes = max_nodes;
        self.log = Some((self.node.len(), Vec::new()));
        saved
    }

    /// The vertices whose neighbours changed since [`Bisection::start_log`] (whose third
    /// value is `vertices`): the corners of the nodes changed (bisected, or their
    /// adjacency), and the new vertices. Sorted, each once.
    fn touched(&self, vertices: usize) -> Vec<u32> {
        let (_, log) = self.log.as_ref().expect("logging");
        let mut touched: Vec<u32> = log
            .iter()
            .flat_map(|(_, old)| old.tri)
            .chain(vertices as u32..self.pos.len() as u32)
            .collect();
        touched.sort_unstable();
        touched.dedup();
        touched
    }

    /// Undoes everything since [`Bisection::start_log`], which returned `saved`.
    fn undo(&mut self, (max_nodes, peak, vertices): (usize, usize, usize)) {
        let (base, log) = self.log.take().expect("logging");
        // In reverse, so that a node changed twice gets its first value back.
        for &(n, old) in log.iter().rev() {
            self.node[n as usize] = old;
        }
        self.node.truncate(base);
        self.pos.truncate(vertices);
        self.border.truncate(vertices);
        self.max_nodes = max_nodes;
        self.peak = peak;
    }

    fn midpoint(&mut self, a: u32, b: u32, border: bool) -> u32 {
        let m = self.pos.len() as u32;
        self.pos
            .push((self.pos[a as usize] + self.pos[b as usize]) * 0.5);
        self.border.push(border);
        m
    }

    /// Node of the tree under `root` holding the point with barycentrics `bary`, and its
    /// barycentrics there.
    #[inline]
    fn descend(&self, root: u32, bary: [f32; 3]) -> (u32, [f32; 3]) {
        let mut n = root;
        let mut b = bary;
        while self.node[n as usize].child != NONE {
            let k = self.node[n as usize].split as usize;
            let (first, nb) = step(k, b);
            n = self.node[n as usize].child + first;
            b = nb;
        }
        (n, b)
    }
}

/// One descent step at a node split opposite corner `k`: which child (0 or 1) holds the
/// point with barycentrics `b`, and its barycentrics in that child. Without branches: the
/// comparison goes either way about equally often, and a descent takes a dozen steps.
#[inline]
fn step(k: usize, b: [f32; 3]) -> (u32, [f32; 3]) {
    // Slots picked by selects rather than indexing, so the coordinates stay in registers (an
    // indexed store and reload per step costs more than the arithmetic).
    let (is0, is1) = (k == 0, k == 1);
    let pick = |on0: f32, on1: f32, on2: f32| {
        if is0 {
            on0
        } else if is1 {
            on1
        } else {
            on2
        }
    };
    let (x, y) = (pick(b[1], b[2], b[0]), pick(b[2], b[0], b[1]));
    // Child 0 (corners k, k + 1 and the midpoint in slot k + 2) when b[k1] >= b[k2]: then
    // b[k1] becomes b[k1] - b[k2] and b[k2] doubles; child 1 the other way round.
    let first = x >= y;
    // max and min pick exactly x and y here (coordinates are never NaN or −0).
    let (hi, lo) = (x.max(y), x.min(y));
    let (diff, twice) = (hi - lo, 2.0 * lo);
    let (at_k1, at_k2) = if first { (diff, twice) } else { (twice, diff) };
    // Slot j holds b[j] at k, the new b[k1] at k1 and the new b[k2] at k2.
    let nb = [
        pick(b[0], at_k2, at_k1),
        pick(at_k1, b[1], at_k2),
        pick(at_k2, at_k1, b[2]),
    ];
    (!first as u32, nb)
}

/// Refined triangle holding the point `(t, bary)` of the input mesh, and its barycentrics
/// there (clamped to a valid point of that triangle).
#[inline]
pub(crate) fn descend(tree: &[u32], t: u32, bary: [f32; 3]) -> (u32, [f32; 3]) {
    let mut n = tree[t as usize];
    let mut b = clamp_bary(bary);
    while n & LEAF == 0 {
        let k = (n & 3) as usize;
        let (first, nb) = step(k, b);
        n = tree[((n >> 2) + first) as usize];
        b = nb;
    }
    (n & !LEAF, clamp_bary(b))
}

/// [`descend`] for many points at once, with the same result for each. Where the processor
/// has AVX2, eight descents run side by side in vector lanes (the same IEEE operations in
/// the same order, so the same bits): a descent is a dozen or more steps of a few
/// selects and one subtraction, which one at a time cost far more in bookkeeping than in
/// arithmetic.
pub(crate) fn descend_many(tree: &[u32], queries: &[(u32, [f32; 3])], out: &mut [(u32, [f32; 3])]) {
    assert_eq!(queries.len(), out.len(), "one output per query");
    #[cfg(target_arch = "x86_64")]
    if simd::level() == Level::Avx2 {
        for (qs, os) in queries.chunks(8).zip(out.chunks_mut(8)) {
            let mut node = [LEAF; 8];
            let mut bary = [[0.0f32; 3]; 8];
            for (l, &(t, b)) in qs.iter().enumerate() {
                node[l] = tree[t as usize];
                bary[l] = clamp_bary(b);
            }
            // SAFETY: the processor supports AVX2 (its level); every inner entry of `tree`
            // points at children inside it (as `descend` relies on too).
            unsafe { simd::descend8(tree, &mut node, &mut bary) };
            for (o, (&n, &b)) in os.iter_mut().zip(node.iter().zip(&bary)) {
                *o = (n & !LEAF, clamp_bary(b));
            }
        }
        return;
    }
    for (o, &(t, b)) in out.iter_mut().zip(queries) {
        *o = descend(tree, t, b);
    }
}

/// Barycentrics clamped to non-negative values and renormalised (centroid if all vanish or
/// they are not finite).
#[inline]
pub(crate) fn clamp_bary(b: [f32; 3]) -> [f32; 3] {
    let c = b.map(|x| if x > 0.0 { x } else { 0.0 });
    let s = c[0] + c[1] + c[2];
    if s > 0.0 && s.is_finite() {
        c.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// Refines `mesh` until no triangle has an edge longer than `max_edge` and no refined
/// triangle holds more than one of `points` (given on the input mesh; bisected at most
/// [`MAX_DEPTH`] levels deep for that). `None` if that takes more than `max_triangles`
/// refined triangles: the work and memory never exceed what that many take (long slivers
/// multiply under bisection, about `(length / max_edge)^1.6` triangles each, so a single
/// vertex far from the rest of a model would otherwise ask for billions).
pub(crate) fn refine(
    mesh: &Patches,
    max_edge: f32,
    points: &[(u32, [f32; 3])],
    max_triangles: usize,
    cache: Option<&mut RefineCache>,
) -> Option<Refinement> {
    let nt = mesh.triangle_count();
    let max_nodes = node_budget(nt, max_triangles);
    if nt > max_nodes {
        return None;
    }
    let Some(cache) = cache else {
        let mut b = to_target_edge(mesh, max_edge, max_nodes)?;
        separate_points(&mut b, nt, points)?;
        return Some(finish(&b.node, b.pos, b.border, nt));
    };
    let key = max_edge.to_bits();
    let hit = cache
        .entries
        .iter()
        .position(|e| e.edge == key && e.bisection.peak + 4 <= max_nodes);
    let slot = match hit {
        Some(i) => i,
        None => {
            let b = to_target_edge(mesh, max_edge, max_nodes)?;
            cache.entries.retain(|e| e.edge != key);
            cache.entries.push(CacheEntry::new(key, b));
            cache.entries.len() - 1
        }
    };
    let entry = &mut cache.entries[slot];
    let adjacency = entry.adjacency();
    // The points are separated in the cached bisection itself and then undone: a copy of
    // its nodes per build cost more than the separation (page faults on fresh memory).
    let CacheEntry {
        bisection: b,
        unchanged,
        ..
    } = entry;
    let saved = b.start_log(max_nodes);
    let r = separate_points(b, nt, points).map(|()| {
        let touched = b.touched(saved.2);
        // Most builds separate nothing (points a spacing apart rarely share a refined
        // triangle): a copy of the refinement then costs far less than making it again.
        let make = || finish(&b.node, b.pos.clone(), b.border.clone(), nt);
        let mut r = if touched.is_empty() {
            unchanged.get_or_insert_with(make).clone()
        } else {
            make()
        };
        r.kept = Some(Kept {
            edge: key,
            adjacency,
            touched,
        });
        r
    });
    b.undo(saved);
    r
}

/// Most nodes a refinement of `nt` triangles into at most `max_triangles` may have.
fn node_budget(nt: usize, max_triangles: usize) -> usize {
    // Every bisection adds two nodes and one leaf: `nt` roots and `l` leaves are
    // `2 l - nt` nodes.
    max_triangles
        .saturating_mul(2)
        .saturating_sub(nt)
        .min(MAX_NODES)
}

impl RefineCache {
    /// Makes the target-edge pass that [`refine`] with these arguments would make and keep,
    /// ahead of the first build (alongside the relaxation, whose serial stretches leave a
    /// core idle); nothing past the budget.
    pub(crate) fn warm(&mut self, mesh: &Patches, max_edge: f32, max_triangles: usize) {
        let max_nodes = node_budget(mesh.triangle_count(), max_triangles);
        if mesh.triangle_count() > max_nodes
            || self.entries.iter().any(|e| e.edge == max_edge.to_bits())
        {
            return;
        }
        if let Some(b) = to_target_edge(mesh, max_edge, max_nodes) {
            self.entries.push(CacheEntry::new(max_edge.to_bits(), b));
        }
    }
}

/// The target-edge pass of [`refine`]: every triangle bisected until its edges are at most
/// `max_edge` (and [`RELATIVE`] of its own longest); `None` past `max_nodes`.
fn to_target_edge(mesh: &Patches, max_edge: f32, max_nodes: usize) -> Option<Bisection> {
    let nt = mesh.triangle_count();
    let tri = mesh.triangles.clone();
    // Patches' adjacency is reciprocal; cuts and borders are NONE.
    let adj = mesh.adjacency.clone();
    let mut border = vec![false; mesh.positions.len()];
    for (v, a) in tri.iter().zip(&adj) {
        for k in 0..3 {
            if a[k] == NONE {
                border[v[(k + 1) % 3] as usize] = true;
                border[v[(k + 2) % 3] as usize] = true;
            }
        }
    }
    // A rough size guess (about 2.3 leaves per max_edge² of area) avoids regrowing.
    let guess = ((mesh.total_area / (max_edge as f64).powi(2) * 5.0).min(5e7) as usize + 2 * nt)
        .min(max_nodes);
    let mut b = Bisection {
        pos: Vec::with_capacity(guess / 2 + mesh.positions.len()),
        border: Vec::with_capacity(guess / 2 + mesh.positions.len()),
        node: Vec::with_capacity(guess),
        max_nodes,
        peak: 0,
        log: None,
    };
    b.pos.extend_from_slice(&mesh.positions);
    b.border.extend_from_slice(&border);
    let limit = max_edge * max_edge;
    let normals: Vec<Vec3> = tri
        .iter()
        .map(|v| {
            let [p, q, r] = v.map(|i| mesh.positions[i as usize]);
            (q - p).cross(r - p).normalize_or_zero()
        })
        .collect();
    let flat_cos = FLAT_ANGLE_DEG.to_radians().cos();
    for (t, (&v, &a)) in tri.iter().zip(&adj).enumerate() {
        let (long_k, long_len) = longest_edge(&b.pos, v);
        // Flat where every neighbour lies within FLAT_ANGLE of this plane (a rim is not).
        let flat = a
            .iter()
            .all(|&o| o != NONE && normals[o as usize].dot(normals[t]) >= flat_cos);
        let own = long_len * RELATIVE * RELATIVE;
        let floor = if flat {
            limit * RELATIVE * RELATIVE
        } else {
            0.0
        };
        b.node.push(Node {
            tri: v,
            adj: a,
            child: NONE,
            long_len,
            limit: limit.min(own.max(floor)),
            long_k,
            split: 0,
            depth: 0,
        });
    }

    let mut stack = Vec::new();
    let mut i = 0;
    while i < b.node.len() {
        if b.node[i].child == NONE
            && b.node[i].long_len > b.node[i].limit
            && !b.lepp(i as u32, &mut stack)
        {
            return None;
        }
        i += 1;
    }
    Some(b)
}

/// Separates points sharing a refined triangle, so that every point gets seed corners of
/// its own; `None` past the node budget.
fn separate_points(b: &mut Bisection, nt: usize, points: &[(u32, [f32; 3])]) -> Option<()> {
    let mut stack = Vec::new();
    for _ in 0..MAX_DEPTH {
        let mut leaves: Vec<u32> = points
            .iter()
            .filter(|&&(t, _)| (t as usize) < nt)
            .map(|&(t, bary)| b.descend(t, clamp_bary(bary)).0)
            .collect();
        leaves.sort_unstable();
        let mut crowded: Vec<u32> = leaves
            .chunk_by(|x, y| x == y)
            .filter(|g| g.len() > 1 && b.node[g[0] as usize].depth < MAX_DEPTH)
            .map(|g| g[0])
            .collect();
        crowded.dedup();
        if crowded.is_empty() {
            break;
        }
        for t in crowded {
            if b.node[t as usize].child == NONE && b.longest(t).1 > 0.0 && !b.lepp(t, &mut stack) {
                return None;
            }
        }
    }
    Some(())
}

/// The refined mesh and its trees from the finished bisection's nodes and vertices.
fn finish(node: &[Node], pos: Vec<Vec3>, border: Vec<bool>, nt: usize) -> Refinement {
    // Leaves in node order are the refined triangles.
    let mut triangles = Vec::with_capacity(node.len() / 2 + nt);
    let mut depth = 0u32;
    let tree: Vec<u32> = node
        .iter()
        .map(|n| {
            if n.child == NONE {
                let leaf = LEAF | triangles.len() as u32;
                triangles.push(n.tri);
                depth = depth.max(n.depth as u32);
                leaf
            } else {
                (n.child << 2) | n.split as u32
            }
        })
        .collect();
    Refinement {
        positions: pos.into(),
        triangles: triangles.into(),
        border: border.into(),
        depth,
        tree: subtrees_together(&tree, nt).into(),
        roots: nt,
        kept: None,
    }
}

/// The same trees with every input triangle's subtree stored in one run, depth first (nodes
/// were numbered in the order bisections happened, which scatters a tree over the whole
/// array): the texels of one input triangle then descend through a few cache lines.
fn subtrees_together(tree: &[u32], roots: usize) -> Vec<u32> {
    let mut out = Vec::with_capacity(tree.len());
    out.extend_from_slice(&tree[..roots]);
    // (node in `tree`, its slot in `out`)
    let mut stack: Vec<(usize, usize)> = Vec::new();
    for root in 0..roots {
        stack.push((root, root));
        while let Some((node, slot)) = stack.pop() {
            let entry = tree[node];
            if entry & LEAF != 0 {
                out[slot] = entry;
                continue;
            }
            let (first, at) = ((entry >> 2) as usize, out.len());
            out.extend([0, 0]);
            out[slot] = ((at as u32) << 2) | (entry & 3);
            // The first child's subtree goes first.
            stack.push((first + 1, at + 1));
            stack.push((first, at));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes;

    /// A refinement made through the cache (the target-edge pass reused, points separated
    /// again) is the one made from scratch, for other points and other budgets too.
    #[test]
    fn cached_refinements_match_fresh_ones() {
        let mesh = test_shapes::icosphere(1.0, 2).weld().unwrap();
        let patches = Patches::new(&mesh);
        let nt = mesh.triangle_count() as u32;
        let points = |n: u32, salt: u32| -> Vec<(u32, [f32; 3])> {
            (0..n)
                .map(|i| {
                    let h = i.wrapping_mul(2654435761) ^ salt;
                    let (a, b) = ((h % 97) as f32 / 200.0, (h % 89) as f32 / 200.0);
                    (h % nt, [1.0 - a - b, a, b])
                })
                .collect()
        };
        // The cached adjacency with the separation's rows made again holds what a fresh
        // one does, row by row, lengths to the bit.
        let same_neighbours = |x: &Refinement, y: &Refinement| {
            let (a, b) = (x.neighbours(), y.neighbours());
            (0..x.positions.len() as u32).all(|v| {
                let ((na, la), (nb, lb)) = (a.row(v), b.row(v));
                na == nb && la.iter().zip(lb).all(|(p, q)| p.to_bits() == q.to_bits())
            })
        };
        let same = |x: &Refinement, y: &Refinement| {
            x.triangles == y.triangles
                && x.tree == y.tree
                && x.border == y.border
                && x.positions
                    .iter()
                    .zip(y.positions.iter())
                    .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits))
                && x.positions.len() == y.positions.len()
                && same_neighbours(x, y)
        };
        let mut cache = RefineCache::default();
        let mut touched = 0;
        for (n, salt, budget) in [
            (400, 1, usize::MAX),
            (420, 7, 100_000),
            (380, 9, usize::MAX),
            (3000, 5, usize::MAX),
            // One point separates nothing: the cached refinement as it is, twice.
            (1, 3, usize::MAX),
            (1, 4, usize::MAX),
        ] {
            let p = points(n, salt);
            let fresh = refine(&patches, 0.08, &p, budget, None).unwrap();
            let cached = refine(&patches, 0.08, &p, budget, Some(&mut cache)).unwrap();
            touched += cached.cached().map_or(0, |k| k.1.len());
            assert!(same(&fresh, &cached), "{n} points");
        }
        assert!(touched > 100, "the separations change rows: {touched}");
        // A cache warmed ahead of any build gives the same refinement too.
        let mut warmed = RefineCache::default();
        warmed.warm(&patches, 0.08, usize::MAX);
        assert_eq!(warmed.entries.len(), 1);
        let p = points(400, 1);
        let fresh = refine(&patches, 0.08, &p, usize::MAX, None).unwrap();
        let cached = refine(&patches, 0.08, &p, usize::MAX, Some(&mut warmed)).unwrap();
        assert!(same(&fresh, &cached), "warmed");
        // A budget the target-edge pass does not fit fails either way.
        assert!(refine(&patches, 0.08, &p, 100, None).is_none());
        assert!(refine(&patches, 0.08, &p, 100, Some(&mut cache)).is_none());
    }

    /// Longest edge over a refinement's leaves.
    fn leaf_longest(r: &Refinement) -> f32 {
        r.triangles
            .iter()
            .map(|t| longest_edge(&r.positions, *t).1.sqrt())
            .fold(0.0f32, f32::max)
    }

    /// Input finer than half the target edge is left as it is where it is flat (a dense
    /// scan is not multiplied), while a curved one (a coarse sphere: neighbours 20° apart)
    /// still gets the relative refinement to half its own longest edge.
    #[test]
    fn fine_flat_input_is_not_refined_further() {
        // Points in triangles far apart: nothing to separate.
        let points: Vec<(u32, [f32; 3])> = (0..8).map(|i| (i * 9, [0.2, 0.3, 0.5])).collect();
        for (subdivisions, flat) in [(4, true), (1, false)] {
            let mesh = test_shapes::icosphere(1.0, subdivisions).weld().unwrap();
            let patches = Patches::new(&mesh);
            let nt = mesh.triangle_count();
            let longest = mesh
                .triangles()
                .iter()
                .map(|t| longest_edge(mesh.positions(), *t).1.sqrt())
                .fold(0.0f32, f32::max);
            let r = refine(&patches, 2.5 * longest, &points, usize::MAX, None).unwrap();
            if flat {
                assert_eq!(r.triangles.len(), nt, "{subdivisions} subdivisions");
            } else {
                assert!(
                    r.triangles.len() >= 4 * nt,
                    "{} triangles",
                    r.triangles.len()
                );
                assert!(leaf_longest(&r) <= 0.5 * longest * 1.0001);
            }
        }
    }

    /// The batched descent (vector lanes where the processor has them) gives exactly what
    /// one descent at a time gives, leaf and barycentrics to the bit, on a deeply refined
    /// mesh and over partial batches.
    #[test]
    fn batched_descents_match_single_ones() {
        let mesh = test_shapes::icosphere(1.0, 1).weld().unwrap();
        let mut next = crate::test_rng::unit(0x2545_f491);
        let mut random_point = || {
            let t = (next() * mesh.triangle_count() as f32) as u32 % mesh.triangle_count() as u32;
            let (a, b) = (next(), next());
            (t, [a, b, 1.0 - a - b])
        };
        // Points clustered in a few places force deep trees there.
        let points: Vec<(u32, [f32; 3])> = (0..300).map(|_| random_point()).collect();
        let r = refine(&Patches::new(&mesh), 0.05, &points, usize::MAX, None).unwrap();
        assert!(r.depth > 8, "depth {}", r.depth);
        let queries: Vec<(u32, [f32; 3])> = (0..1001).map(|_| random_point()).collect();
        let mut batched = vec![(0, [0.0; 3]); queries.len()];
        descend_many(&r.tree, &queries, &mut batched);
        for (&(t, b), &(leaf, lb)) in queries.iter().zip(&batched) {
            let (one_leaf, one_b) = descend(&r.tree, t, b);
            assert_eq!(leaf, one_leaf);
            assert_eq!(lb.map(f32::to_bits), one_b.map(f32::to_bits));
        }
    }
}
