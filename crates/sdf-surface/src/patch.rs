//! Manifold patches: the welded mesh cut at its non-manifold edges and vertices, which the
//! surface graph is built on.
//!
//! At an edge with three or more triangles (a fin, a T-joint of panels) the two triangles
//! of the largest patches, wound oppositely along the edge where possible, stay joined and
//! the others are cut off along it; a vertex whose triangles then form several fans (two
//! parts touching at one vertex, the end of a cut) gets one copy per fan. Every patch is a
//! manifold surface (with boundary), so distances along it, Voronoi cells and their dual
//! can no longer leak from one sheet into another through a shared edge or vertex.

use glam::Vec3;
use sdf_core::DisjointSets;

use crate::mesh::{NONE, TriMesh};

/// The cut mesh: the welded mesh's triangles (same indices) over vertices split where the
/// surface is not manifold.
pub(crate) struct Patches {
    /// The mesh's positions, then the copies of split vertices.
    pub positions: Vec<Vec3>,
    /// The mesh's triangles, corners renumbered onto the copies.
    pub triangles: Vec<[u32; 3]>,
    /// Neighbour across the edge opposite each corner, reciprocal; [`NONE`] on borders and
    /// cuts.
    pub adjacency: Vec<[u32; 3]>,
    /// Patch of every triangle, numbered in order of the first triangle (for a manifold
    /// mesh these are the mesh's components).
    pub patch: Vec<u32>,
    /// Number of patches.
    pub count: usize,
    /// Area of the mesh.
    pub total_area: f64,
}

#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

impl Patches {
    /// Cuts `mesh` into manifold patches.
    pub fn new(mesh: &TriMesh) -> Patches {
        let nt = mesh.triangle_count();
        let tris = mesh.triangles();
        let raw = mesh.adjacency();
        let mut adjacency: Vec<[u32; 3]> = (0..nt)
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
        let mut parent = DisjointSets::new(nt);
        for (t, a) in adjacency.iter().enumerate() {
            for &u in a {
                if u != NONE {
                    parent.join(t as u32, u);
                }
            }
        }
        let mut area = vec![0.0f64; nt];
        for t in 0..nt {
            area[parent.find(t as u32) as usize] += mesh.areas()[t] as f64;
        }
        // Open edge sides: (edge, triangle, corner opposite). Groups of three or more are
        // non-manifold edges.
        let mut open: Vec<(u64, u32, u8)> = Vec::new();
        for (t, a) in adjacency.iter().enumerate() {
            for k in 0..3 {
                if a[k] == NONE {
                    let (x, y) = (tris[t][(k + 1) % 3], tris[t][(k + 2) % 3]);
                    open.push((edge_key(x, y), t as u32, k as u8));
                }
            }
        }
        open.sort_unstable();
        for g in open.chunk_by(|x, y| x.0 == y.0) {
            if g.len() < 3 {
                continue;
            }
            // The pair to keep joined: wound oppositely along the edge first, then the largest
            // patches, then the lowest triangles.
            let forward = |&(_, t, k): &(u64, u32, u8)| {
                let tri = tris[t as usize];
                tri[(k as usize + 1) % 3] < tri[(k as usize + 2) % 3]
            };
            let mut best: Option<((bool, f64), usize, usize)> = None;
            for i in 0..g.len() {
                for j in i + 1..g.len() {
                    let opposite = forward(&g[i]) != forward(&g[j]);
                    let a =
                        area[parent.find(g[i].1) as usize].min(area[parent.find(g[j].1) as usize]);
                    let score = (opposite, a);
                    if best.is_none_or(|(s, _, _)| score > s) {
                        best = Some((score, i, j));
                    }
                }
            }
            if let Some((_, i, j)) = best {
                let ((_, t, k), (_, u, l)) = (g[i], g[j]);
                adjacency[t as usize][k as usize] = u;
                adjacency[u as usize][l as usize] = t;
                parent.join(t, u);
            }
        }
        // Split every vertex into its fans: triangles around it joined across the edges
        // through it.
        let mut positions = mesh.positions().to_vec();
        let mut triangles = tris.to_vec();
        let mut local = DisjointSets::new(0);
        for v in 0..mesh.positions().len() as u32 {
            let star = mesh.vertex_triangles(v);
            if star.len() < 2 {
                continue;
            }
            local.reset(star.len());
            for (i, &t) in star.iter().enumerate() {
                let tri = tris[t as usize];
                for k in 0..3 {
                    let u = adjacency[t as usize][k];
                    // The edge opposite corner k passes through v unless v is that corner.
                    if u != NONE
                        && tri[k] != v
                        && let Some(j) = star.iter().position(|&s| s == u)
                    {
                        local.join(i as u32, j as u32);
                    }
                }
            }
            let root0 = local.find(0);
            let mut copies: Vec<(u32, u32)> = Vec::new();
            for (i, &t) in star.iter().enumerate() {
                let r = local.find(i as u32);
                if r == root0 {
                    continue;
                }
                let c = match copies.iter().find(|c| c.0 == r) {
                    Some(c) => c.1,
                    None => {
                        positions.push(positions[v as usize]);
                        let c = positions.len() as u32 - 1;
                        copies.push((r, c));
                        c
                    }
                };
                for x in &mut triangles[t as usize] {
                    if *x == v {
                        *x = c;
                    }
                }
            }
        }
        let mut id = vec![NONE; nt];
        let mut patch = Vec::with_capacity(nt);
        let mut count = 0u32;
        for t in 0..nt as u32 {
            let r = parent.find(t) as usize;
            if id[r] == NONE {
                id[r] = count;
                count += 1;
            }
            patch.push(id[r]);
        }
        Patches {
            positions,
            triangles,
            adjacency,
            patch,
            count: count as usize,
            total_area: mesh.total_area(),
        }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// `V − E + F` of every patch.
    pub fn euler(&self) -> Vec<i64> {
        let mut chi = vec![0i64; self.count];
        let mut vpatch = vec![NONE; self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            let p = self.patch[t];
            chi[p as usize] += 1;
            for &v in tri {
                vpatch[v as usize] = p;
            }
        }
        for &p in &vpatch {
            if p != NONE {
                chi[p as usize] += 1;
            }
        }
        // Every edge once: from the triangle with the lower index (or alone on a border).
        for (t, a) in self.adjacency.iter().enumerate() {
            for &u in a {
                if u == NONE || (u as usize) > t {
                    chi[self.patch[t] as usize] -= 1;
                }
            }
        }
        chi
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes;

    #[test]
    fn a_fin_is_cut_off_and_a_pinch_is_split() {
        let mut raw = test_shapes::icosphere(1.0, 2);
        let m = raw.weld().unwrap();
        let [a, b, _] = m.triangles()[0];
        let (pa, pb) = (m.positions()[a as usize], m.positions()[b as usize]);
        // A fin on the first edge, and a second sphere touching at vertex a.
        let base = raw.positions.len() as u32;
        raw.positions.extend([pa, pb, 0.5 * (pa + pb) * 1.3]);
        raw.triangles.push([base, base + 1, base + 2]);
        let mut other = test_shapes::icosphere(0.3, 1);
        let far = other
            .positions
            .iter()
            .copied()
            .min_by(|x, y| x.dot(pa).total_cmp(&y.dot(pa)))
            .unwrap();
        for p in &mut other.positions {
            *p = if *p == far { pa } else { *p - far + pa };
        }
        raw.append(&other);
        let mesh = raw.weld().unwrap();
        assert!(mesh.report().non_manifold_edges >= 1);
        let p = Patches::new(&mesh);
        assert_eq!(p.count, 3, "sphere, fin, small sphere");
        let mut chi = p.euler();
        chi.sort_unstable();
        assert_eq!(chi, vec![1, 2, 2]);
        assert!(p.positions.len() > mesh.positions().len());
    }
}
