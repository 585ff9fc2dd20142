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

use glam::Vec3;

use crate::mesh::{NONE, TriMesh};

/// Tree entries with this bit set are leaves: the low bits are the refined triangle.
const LEAF: u32 = 1 << 31;
/// Every input triangle is refined until its edges are at most this fraction of its own
/// longest edge (and of the target length): fine parts of the input (thin horns, tails) are
/// fine because they are curved, and their cells need the extra resolution to come out as
/// disks.
const RELATIVE: f32 = 0.5;
/// Leaves holding several points are bisected at most this deep.
const MAX_DEPTH: u8 = 48;

/// The refined mesh and the bisection trees over the input triangles.
pub(crate) struct Refinement {
    /// Vertex positions: the input's, then the midpoints.
    pub positions: Vec<Vec3>,
    /// Refined triangles (the leaves of the trees), corners in input orientation.
    pub triangles: Vec<[u32; 3]>,
    /// Refined vertices on an input border (or non-manifold edge).
    pub border: Vec<bool>,
    /// Deepest bisection level.
    pub depth: u32,
    /// Bisection trees: entry `t < input triangles` is the root of input triangle `t`. A leaf
    /// is `LEAF | refined triangle`; an inner node `first_child << 2 | k` with children
    /// `first_child` (holding corner `k + 1`) and `first_child + 1` (holding corner `k + 2`),
    /// split at the midpoint of the edge opposite corner `k`.
    pub tree: Vec<u32>,
    roots: usize,
}

impl Refinement {
    /// Number of input triangles (tree roots).
    pub fn roots(&self) -> usize {
        self.roots
    }
}

/// Work state of the bisection.
struct Bisection {
    pos: Vec<Vec3>,
    border: Vec<bool>,
    node: Vec<Node>,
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
        let p = &mut self.node[t as usize];
        p.child = c0;
        p.split = k as u8;
        (c0, c1)
    }

    /// Bisects leaf `t` across its longest edge, first bisecting whatever the longest-edge
    /// propagation path requires.
    fn lepp(&mut self, t: u32, stack: &mut Vec<u32>) {
        stack.clear();
        stack.push(t);
        while let Some(&x) = stack.last() {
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
    const NEXT: [usize; 3] = [1, 2, 0];
    let (k1, k2) = (NEXT[k], NEXT[NEXT[k]]);
    let (x, y) = (b[k1], b[k2]);
    // Child 0 (corners k, k + 1 and the midpoint in slot k + 2) when b[k1] >= b[k2]: then
    // b[k1] becomes b[k1] - b[k2] and b[k2] doubles; child 1 the other way round.
    let first = x >= y;
    let (hi, lo) = if first { (x, y) } else { (y, x) };
    let (diff, twice) = (hi - lo, 2.0 * lo);
    let mut nb = b;
    nb[k1] = if first { diff } else { twice };
    nb[k2] = if first { twice } else { diff };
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
/// [`MAX_DEPTH`] levels deep for that).
pub(crate) fn refine(mesh: &TriMesh, max_edge: f32, points: &[(u32, [f32; 3])]) -> Refinement {
    let nt = mesh.triangle_count();
    let tri = mesh.triangles().to_vec();
    // Only reciprocal neighbours count (anything else is treated as a border).
    let raw = mesh.adjacency();
    let adj: Vec<[u32; 3]> = (0..nt)
        .map(|t| {
            raw[t].map(|u| {
                if u != NONE && (u as usize) < nt && raw[u as usize].contains(&(t as u32)) {
                    u
                } else {
                    NONE
                }
            })
        })
        .collect();
    let mut border = vec![false; mesh.positions().len()];
    for (v, a) in tri.iter().zip(&adj) {
        for k in 0..3 {
            if a[k] == NONE {
                border[v[(k + 1) % 3] as usize] = true;
                border[v[(k + 2) % 3] as usize] = true;
            }
        }
    }
    // A rough size guess (about 2.3 leaves per max_edge² of area) avoids regrowing.
    let guess = (mesh.total_area() / (max_edge as f64).powi(2) * 5.0).min(5e7) as usize + 2 * nt;
    let mut b = Bisection {
        pos: Vec::with_capacity(guess / 2 + mesh.positions().len()),
        border: Vec::with_capacity(guess / 2 + mesh.positions().len()),
        node: Vec::with_capacity(guess),
    };
    b.pos.extend_from_slice(mesh.positions());
    b.border.extend_from_slice(&border);
    let limit = max_edge * max_edge;
    for (&v, &a) in tri.iter().zip(&adj) {
        let (long_k, long_len) = longest_edge(&b.pos, v);
        b.node.push(Node {
            tri: v,
            adj: a,
            child: NONE,
            long_len,
            limit: limit.min(long_len * RELATIVE * RELATIVE),
            long_k,
            split: 0,
            depth: 0,
        });
    }

    let mut stack = Vec::new();
    let mut i = 0;
    while i < b.node.len() {
        if b.node[i].child == NONE && b.node[i].long_len > b.node[i].limit {
            b.lepp(i as u32, &mut stack);
        }
        i += 1;
    }
    // Separate points sharing a refined triangle, so that every point gets seed corners of
    // its own.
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
            if b.node[t as usize].child == NONE && b.longest(t).1 > 0.0 {
                b.lepp(t, &mut stack);
            }
        }
    }

    // Leaves in node order are the refined triangles.
    let mut triangles = Vec::with_capacity(b.node.len() / 2 + nt);
    let mut depth = 0u32;
    let tree: Vec<u32> = b
        .node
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
        positions: b.pos,
        triangles,
        border: b.border,
        depth,
        tree,
        roots: nt,
    }
}
