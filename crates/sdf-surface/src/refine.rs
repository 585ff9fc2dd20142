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
    tri: Vec<[u32; 3]>,
    /// Neighbour across the edge opposite each corner (leaves only).
    adj: Vec<[u32; 3]>,
    /// First child, or [`NONE`] for a leaf.
    child: Vec<u32>,
    split: Vec<u8>,
    depth: Vec<u8>,
    /// Corner opposite the longest edge and that edge's squared length, per node.
    long: Vec<(u8, f32)>,
    /// Squared edge length below which a node needs no refinement (inherited from the root).
    limit: Vec<f32>,
}

#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

impl Bisection {
    /// Corner opposite the longest edge, with that edge's squared length; ties go to the
    /// smaller edge key, so that the order of edges is strict and LEPP always terminates.
    #[inline]
    fn longest(&self, t: u32) -> (usize, f32) {
        let (k, l) = self.long[t as usize];
        (k as usize, l)
    }

    fn compute_longest(&self, v: [u32; 3]) -> (u8, f32) {
        let mut best = (0usize, -1.0f32, 0u64);
        for k in 0..3 {
            let (a, b) = (v[(k + 1) % 3], v[(k + 2) % 3]);
            let l = self.pos[a as usize].distance_squared(self.pos[b as usize]);
            let key = edge_key(a, b);
            if l > best.1 || (l == best.1 && key < best.2) {
                best = (k, l, key);
            }
        }
        (best.0 as u8, best.1)
    }

    /// Splits leaf `t` at vertex `m` on the edge opposite corner `k`. Returns the children
    /// holding corner `k + 1` and corner `k + 2`; their adjacency across the split edge is
    /// left to the caller.
    fn bisect(&mut self, t: u32, k: usize, m: u32) -> (u32, u32) {
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        let tu = t as usize;
        let v = self.tri[tu];
        let adj = self.adj[tu];
        let c0 = self.tri.len() as u32;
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
                let w = self.tri[x as usize];
                for s in 0..3 {
                    if self.adj[x as usize][s] == t && edge_key(w[(s + 1) % 3], w[(s + 2) % 3]) == e
                    {
                        self.adj[x as usize][s] = c;
                    }
                }
            }
        }
        let d = self.depth[tu] + 1;
        self.tri.extend([v1, v2]);
        self.adj.extend([a1, a2]);
        self.child.extend([NONE, NONE]);
        self.split.extend([0, 0]);
        self.depth.extend([d, d]);
        let l1 = self.compute_longest(v1);
        let l2 = self.compute_longest(v2);
        self.long.extend([l1, l2]);
        let lim = self.limit[tu];
        self.limit.extend([lim, lim]);
        self.child[tu] = c0;
        self.split[tu] = k as u8;
        (c0, c1)
    }

    /// Bisects leaf `t` across its longest edge, first bisecting whatever the longest-edge
    /// propagation path requires.
    fn lepp(&mut self, t: u32, stack: &mut Vec<u32>) {
        stack.clear();
        stack.push(t);
        while let Some(&x) = stack.last() {
            if self.child[x as usize] != NONE {
                stack.pop();
                continue;
            }
            let (k, _) = self.longest(x);
            let v = self.tri[x as usize];
            let (b, c) = (v[(k + 1) % 3], v[(k + 2) % 3]);
            let u = self.adj[x as usize][k];
            if u == NONE {
                let m = self.midpoint(b, c, true);
                self.bisect(x, k, m);
                stack.pop();
                continue;
            }
            let (ku, _) = self.longest(u);
            let vu = self.tri[u as usize];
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
            self.adj[xb as usize][k] = ub;
            self.adj[ub as usize][ku] = xb;
            self.adj[xc as usize][k] = uc;
            self.adj[uc as usize][ku] = xc;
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
        while self.child[n as usize] != NONE {
            let k = self.split[n as usize] as usize;
            let (first, nb) = step(k, b);
            n = self.child[n as usize] + first;
            b = nb;
        }
        (n, b)
    }
}

/// One descent step at a node split opposite corner `k`: which child (0 or 1) holds the
/// point with barycentrics `b`, and its barycentrics in that child.
#[inline]
fn step(k: usize, b: [f32; 3]) -> (u32, [f32; 3]) {
    let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
    let mut nb = b;
    if b[k1] >= b[k2] {
        // Child 0: corners k, k + 1 and the midpoint in slot k + 2.
        nb[k1] = b[k1] - b[k2];
        nb[k2] = 2.0 * b[k2];
        (0, nb)
    } else {
        nb[k2] = b[k2] - b[k1];
        nb[k1] = 2.0 * b[k1];
        (1, nb)
    }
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
        tri: Vec::with_capacity(guess),
        adj: Vec::with_capacity(guess),
        child: Vec::with_capacity(guess),
        split: Vec::with_capacity(guess),
        depth: Vec::with_capacity(guess),
        long: Vec::with_capacity(guess),
        limit: Vec::with_capacity(guess),
    };
    b.pos.extend_from_slice(mesh.positions());
    b.border.extend_from_slice(&border);
    b.tri.extend_from_slice(&tri);
    b.adj.extend_from_slice(&adj);
    b.child.resize(nt, NONE);
    b.split.resize(nt, 0);
    b.depth.resize(nt, 0);
    let limit = max_edge * max_edge;
    for &v in &tri {
        let l = b.compute_longest(v);
        b.long.push(l);
        b.limit.push(limit.min(l.1 * RELATIVE * RELATIVE));
    }

    let mut stack = Vec::new();
    let mut i = 0;
    while i < b.tri.len() {
        if b.child[i] == NONE && b.longest(i as u32).1 > b.limit[i] {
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
            .filter(|g| g.len() > 1 && b.depth[g[0] as usize] < MAX_DEPTH)
            .map(|g| g[0])
            .collect();
        crowded.dedup();
        if crowded.is_empty() {
            break;
        }
        for t in crowded {
            if b.child[t as usize] == NONE && b.longest(t).1 > 0.0 {
                b.lepp(t, &mut stack);
            }
        }
    }

    // Leaves in node order are the refined triangles.
    let mut triangles = Vec::with_capacity(b.tri.len() / 2 + nt);
    let mut depth = 0u32;
    let tree: Vec<u32> = (0..b.tri.len())
        .map(|n| {
            if b.child[n] == NONE {
                let leaf = LEAF | triangles.len() as u32;
                triangles.push(b.tri[n]);
                depth = depth.max(b.depth[n] as u32);
                leaf
            } else {
                (b.child[n] << 2) | b.split[n] as u32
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
