//! `Mesh`: the triangle mesh a texture is defined on (thesis §4.1.1), with vertex and face
//! adjacency, plus a Delaunay constructor for 2D points and a face locator for the plane.

use crate::error::{Error, Result};
use crate::geom::Position;
use glam::Vec2;

/// Compressed adjacency lists: `items[offsets[i]..offsets[i + 1]]` belong to entry `i`.
#[derive(Clone, Debug, Default)]
pub struct Csr {
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl Csr {
    /// Builds lists from `(entry, item)` pairs; items keep the order in which they were given.
    pub fn from_pairs(n: usize, pairs: &[(u32, u32)]) -> Csr {
        let mut offsets = vec![0u32; n + 1];
        for &(i, _) in pairs {
            offsets[i as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut items = vec![0u32; pairs.len()];
        for &(i, item) in pairs {
            items[fill[i as usize] as usize] = item;
            fill[i as usize] += 1;
        }
        Csr { offsets, items }
    }

    /// The items of entry `i`.
    #[inline]
    pub fn get(&self, i: usize) -> &[u32] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Start of entry `i` in the flat item array (for per-item side tables).
    #[inline]
    pub fn offset(&self, i: usize) -> usize {
        self.offsets[i] as usize
    }
}

/// Moves the distinct values of sorted `items` to its front; returns how many there are.
fn dedup_sorted(items: &mut [u32]) -> usize {
    let mut kept = 0;
    for i in 0..items.len() {
        if kept == 0 || items[i] != items[kept - 1] {
            items[kept] = items[i];
            kept += 1;
        }
    }
    kept
}

/// A triangle mesh over points of the texture domain (`Vec2`) or of a surface (`Vec3`).
///
/// Vertices may be *ghosts*: copies of another vertex (a periodic image in a tileable texture).
/// `canonical(v)` names the vertex a ghost stands for; labels are assigned per canonical vertex.
#[derive(Clone, Debug)]
pub struct Mesh<P> {
    positions: Vec<P>,
    faces: Vec<[u32; 3]>,
    neighbors: Csr,
    vertex_faces: Csr,
    face_neighbors: Vec<[u32; 3]>,
    canonical: Vec<u32>,
}

/// Marks a missing face neighbour (a border edge).
pub const NO_FACE: u32 = u32::MAX;

impl<P: Position> Mesh<P> {
    /// Builds a mesh from positions and triangles. Degenerate triangles (repeated vertices) are
    /// rejected; `canonical` defaults to the identity.
    pub fn from_faces(positions: Vec<P>, faces: Vec<[u32; 3]>) -> Result<Mesh<P>> {
        let n = positions.len();
        let canonical = (0..n as u32).collect();
        Self::with_canonical(positions, faces, canonical)
    }

    /// As [`Mesh::from_faces`], with an explicit ghost → original vertex map.
    pub fn with_canonical(
        positions: Vec<P>,
        faces: Vec<[u32; 3]>,
        canonical: Vec<u32>,
    ) -> Result<Mesh<P>> {
        Self::with_adjacency(positions, faces, canonical, None)
    }

    /// As [`Mesh::with_canonical`]; `face_neighbors`, when the caller has them (a
    /// triangulation's half-edges give them for free), are taken instead of searched for.
    fn with_adjacency(
        positions: Vec<P>,
        faces: Vec<[u32; 3]>,
        canonical: Vec<u32>,
        face_neighbors: Option<Vec<[u32; 3]>>,
    ) -> Result<Mesh<P>> {
        let n = positions.len();
        if canonical.len() != n {
            return Err(Error::param("canonical", "one entry per vertex needed"));
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::Degenerate(format!("vertex {i} is not finite")));
        }
        for (fi, f) in faces.iter().enumerate() {
            if f.iter().any(|&v| v as usize >= n) {
                return Err(Error::Degenerate(format!(
                    "face {fi} indexes a missing vertex"
                )));
            }
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return Err(Error::Degenerate(format!("face {fi} repeats a vertex")));
            }
        }
        let vf_pairs: Vec<(u32, u32)> = faces
            .iter()
            .enumerate()
            .flat_map(|(fi, f)| f.iter().map(move |&v| (v, fi as u32)))
            .collect();
        let vertex_faces = Csr::from_pairs(n, &vf_pairs);

        // Vertex adjacency: the other corners of each vertex's faces, sorted and deduplicated
        // per vertex (a dozen items each, so no global sort of every edge).
        let mut neighbors = Csr {
            offsets: Vec::with_capacity(n + 1),
            items: Vec::with_capacity(faces.len() * 3 + n),
        };
        neighbors.offsets.push(0);
        for v in 0..n {
            let start = neighbors.items.len();
            for &fi in vertex_faces.get(v) {
                let f = faces[fi as usize];
                neighbors
                    .items
                    .extend(f.iter().copied().filter(|&u| u as usize != v));
            }
            neighbors.items[start..].sort_unstable();
            let kept = dedup_sorted(&mut neighbors.items[start..]);
            neighbors.items.truncate(start + kept);
            neighbors.offsets.push(neighbors.items.len() as u32);
        }

        // Face neighbours across each edge (edge k joins f[k] and f[k+1]).
        let face_neighbors = face_neighbors.unwrap_or_else(|| {
            let mut across = vec![[NO_FACE; 3]; faces.len()];
            for (fi, f) in faces.iter().enumerate() {
                for k in 0..3 {
                    let (a, b) = (f[k], f[(k + 1) % 3]);
                    for &g in vertex_faces.get(a as usize) {
                        if g as usize != fi && faces[g as usize].contains(&b) {
                            across[fi][k] = g;
                            break;
                        }
                    }
                }
            }
            across
        });
        Ok(Mesh {
            positions,
            faces,
            neighbors,
            vertex_faces,
            face_neighbors,
            canonical,
        })
    }

    /// Vertex positions.
    pub fn positions(&self) -> &[P] {
        &self.positions
    }
    /// Position of vertex `v`.
    #[inline]
    pub fn position(&self, v: u32) -> P {
        self.positions[v as usize]
    }
    /// Triangles as vertex triples.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }
    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }
    /// Number of faces.
    pub fn num_faces(&self) -> usize {
        self.faces.len()
    }
    /// Neighbours of vertex `v` along mesh edges, sorted.
    #[inline]
    pub fn neighbors(&self, v: u32) -> &[u32] {
        self.neighbors.get(v as usize)
    }
    /// Faces around vertex `v`.
    #[inline]
    pub fn vertex_faces(&self, v: u32) -> &[u32] {
        self.vertex_faces.get(v as usize)
    }
    /// Faces across the three edges of face `f` ([`NO_FACE`] on a border).
    #[inline]
    pub fn face_neighbors(&self, f: u32) -> [u32; 3] {
        self.face_neighbors[f as usize]
    }
    /// The vertex that `v` is a copy of (itself unless a ghost).
    #[inline]
    pub fn canonical(&self, v: u32) -> u32 {
        self.canonical[v as usize]
    }
    /// The three corner positions of face `f`.
    #[inline]
    pub fn triangle(&self, f: u32) -> [P; 3] {
        let [a, b, c] = self.faces[f as usize];
        [self.position(a), self.position(b), self.position(c)]
    }
    /// Every undirected edge once, as `(a, b)` with `a < b`.
    pub fn edges(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.num_vertices() as u32).flat_map(move |a| {
            self.neighbors(a)
                .iter()
                .copied()
                .filter(move |&b| a < b)
                .map(move |b| (a, b))
        })
    }
    /// Longest edge at vertex `v` (0 for an isolated vertex).
    pub fn longest_edge_at(&self, v: u32) -> f32 {
        let p = self.position(v);
        self.neighbors(v)
            .iter()
            .map(|&u| (self.position(u) - p).length())
            .fold(0.0, f32::max)
    }
}

/// Delaunay triangulation of 2D points (via `spade`). Vertex `i` of the mesh is `points[i]`;
/// `canonical` maps ghosts to the vertex they copy (identity if `None`).
///
/// ```
/// use glam::Vec2;
/// let pts = vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0)];
/// let mesh = sdf_core::delaunay(&pts, None)?;
/// assert_eq!(mesh.num_faces(), 2);
/// # Ok::<(), sdf_core::Error>(())
/// ```
pub fn delaunay(points: &[Vec2], canonical: Option<Vec<u32>>) -> Result<Mesh<Vec2>> {
    use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

    struct Vertex {
        pos: Point2<f64>,
        index: u32,
    }
    impl HasPosition for Vertex {
        type Scalar = f64;
        fn position(&self) -> Point2<f64> {
            self.pos
        }
    }
    let vertices: Vec<Vertex> = points
        .iter()
        .enumerate()
        .map(|(i, p)| Vertex {
            pos: Point2::new(p.x as f64, p.y as f64),
            index: i as u32,
        })
        .collect();
    let tri = DelaunayTriangulation::<Vertex>::bulk_load(vertices)
        .map_err(|e| Error::Degenerate(format!("triangulation failed: {e:?}")))?;
    if tri.num_vertices() != points.len() {
        return Err(Error::Degenerate(format!(
            "{} of {} points coincide with another point",
            points.len() - tri.num_vertices(),
            points.len()
        )));
    }
    // Edge k of a face runs from its vertex k to vertex k + 1 (spade's `adjacent_edges`
    // start at vertex 0's outgoing edge), so the face across it is that edge's twin's.
    // Inner faces are numbered from 1 (0 is the outer face), ours from 0.
    let mut faces: Vec<[u32; 3]> = Vec::with_capacity(tri.num_inner_faces());
    let mut across: Vec<[u32; 3]> = Vec::with_capacity(tri.num_inner_faces());
    let mut numbered = true;
    for (i, f) in tri.inner_faces().enumerate() {
        numbered &= f.fix().index() == i + 1;
        let edges = f.adjacent_edges();
        faces.push(edges.map(|e| e.from().data().index));
        across.push(edges.map(|e| {
            let g = e.rev().face();
            if g.is_outer() {
                NO_FACE
            } else {
                g.fix().index() as u32 - 1
            }
        }));
    }
    if faces.is_empty() {
        return Err(Error::Degenerate("points are collinear or too few".into()));
    }
    let canonical = canonical.unwrap_or_else(|| (0..points.len() as u32).collect());
    Mesh::with_adjacency(
        points.to_vec(),
        faces,
        canonical,
        numbered.then_some(across),
    )
}

/// Finds the face of a planar mesh that contains a point, through a uniform grid of face boxes.
#[derive(Clone, Debug)]
pub struct FaceLocator {
    origin: Vec2,
    inv_cell: f32,
    nx: usize,
    ny: usize,
    cells: Csr,
}

impl FaceLocator {
    /// Indexes every face of `mesh`.
    pub fn new(mesh: &Mesh<Vec2>) -> FaceLocator {
        let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        for &p in mesh.positions() {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let extent = (hi - lo).max(Vec2::splat(1e-6));
        let cell = (extent.x * extent.y / mesh.num_faces().max(1) as f32).sqrt() * 1.5;
        let nx = ((extent.x / cell).ceil() as usize).clamp(1, 4096);
        let ny = ((extent.y / cell).ceil() as usize).clamp(1, 4096);
        let inv_cell = (nx as f32 / extent.x).min(ny as f32 / extent.y);
        let mut pairs = Vec::with_capacity(mesh.num_faces() * 2);
        for f in 0..mesh.num_faces() as u32 {
            let [a, b, c] = mesh.triangle(f);
            let (flo, fhi) = (a.min(b).min(c), a.max(b).max(c));
            let (x0, y0) = Self::cell_of(lo, inv_cell, nx, ny, flo);
            let (x1, y1) = Self::cell_of(lo, inv_cell, nx, ny, fhi);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    pairs.push(((y * nx + x) as u32, f));
                }
            }
        }
        let cells = Csr::from_pairs(nx * ny, &pairs);
        FaceLocator {
            origin: lo,
            inv_cell,
            nx,
            ny,
            cells,
        }
    }

    fn cell_of(origin: Vec2, inv_cell: f32, nx: usize, ny: usize, p: Vec2) -> (usize, usize) {
        let c = (p - origin) * inv_cell;
        (
            (c.x.max(0.0) as usize).min(nx - 1),
            (c.y.max(0.0) as usize).min(ny - 1),
        )
    }

    /// The face containing `p` and its barycentric coordinates, or `None` outside the mesh.
    pub fn locate(&self, mesh: &Mesh<Vec2>, p: Vec2) -> Option<(u32, [f32; 3])> {
        let c = (p - self.origin) * self.inv_cell;
        if c.x < 0.0 || c.y < 0.0 || c.x >= self.nx as f32 + 1e-3 || c.y >= self.ny as f32 + 1e-3 {
            return None;
        }
        let (x, y) = Self::cell_of(self.origin, self.inv_cell, self.nx, self.ny, p);
        let mut best: Option<(u32, [f32; 3], f32)> = None;
        for &f in self.cells.get(y * self.nx + x) {
            let [a, b, c] = mesh.triangle(f);
            let bary = barycentric(a, b, c, p);
            let worst = bary[0].min(bary[1]).min(bary[2]);
            if worst >= 0.0 {
                return Some((f, bary));
            }
            // Points on an edge may miss every face by rounding: keep the nearest miss.
            if worst > -1e-5 && best.is_none_or(|b| worst > b.2) {
                best = Some((f, bary, worst));
            }
        }
        best.map(|(f, b, _)| (f, b))
    }
}

/// Barycentric coordinates of `p` in triangle `abc` (any orientation).
#[inline]
pub fn barycentric(a: Vec2, b: Vec2, c: Vec2, p: Vec2) -> [f32; 3] {
    let v0 = b - a;
    let v1 = c - a;
    let v2 = p - a;
    let den = v0.perp_dot(v1);
    if den == 0.0 {
        return [-1.0, -1.0, -1.0];
    }
    let v = v2.perp_dot(v1) / den;
    let w = v0.perp_dot(v2) / den;
    [1.0 - v - w, v, w]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<Vec2> {
        let mut pts = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let jitter = ((i * 31 + j * 17) % 7) as f32 * 0.01;
                pts.push(Vec2::new(i as f32 + jitter, j as f32 - jitter));
            }
        }
        pts
    }

    #[test]
    fn delaunay_mesh_is_consistent() {
        let mesh = delaunay(&grid(6), None).unwrap();
        // Euler: a triangulated disk has V - E + F = 1.
        let e = mesh.edges().count();
        assert_eq!(
            mesh.num_vertices() as i64 - e as i64 + mesh.num_faces() as i64,
            1
        );
        for f in 0..mesh.num_faces() as u32 {
            for (k, &g) in mesh.face_neighbors(f).iter().enumerate() {
                if g != NO_FACE {
                    assert!(
                        mesh.face_neighbors(g).contains(&f),
                        "face adjacency symmetric"
                    );
                    let [a, b] = [
                        mesh.faces()[f as usize][k],
                        mesh.faces()[f as usize][(k + 1) % 3],
                    ];
                    assert!(
                        mesh.faces()[g as usize].contains(&a)
                            && mesh.faces()[g as usize].contains(&b)
                    );
                }
            }
        }
    }

    #[test]
    fn delaunay_face_neighbours_match_the_search() {
        let mut pts = grid(9);
        pts.extend((0..40).map(|i| Vec2::new(0.37 + (i % 7) as f32 * 1.1, 0.51 + (i / 7) as f32)));
        let mesh = delaunay(&pts, None).unwrap();
        let searched = Mesh::from_faces(mesh.positions().to_vec(), mesh.faces().to_vec()).unwrap();
        for f in 0..mesh.num_faces() as u32 {
            assert_eq!(
                mesh.face_neighbors(f),
                searched.face_neighbors(f),
                "face {f}"
            );
        }
    }

    #[test]
    fn locator_finds_containing_face() {
        let mesh = delaunay(&grid(8), None).unwrap();
        let loc = FaceLocator::new(&mesh);
        for i in 0..200 {
            let p = Vec2::new(0.3 + (i % 20) as f32 * 0.3, 0.2 + (i / 20) as f32 * 0.6);
            let (f, b) = loc.locate(&mesh, p).expect("inside hull");
            assert!(b.iter().all(|&x| x >= -1e-5), "{b:?}");
            let [a, bb, c] = mesh.triangle(f);
            let q = a * b[0] + bb * b[1] + c * b[2];
            assert!((q - p).length() < 1e-4);
        }
        assert!(loc.locate(&mesh, Vec2::new(-5.0, -5.0)).is_none());
    }

    #[test]
    fn coincident_points_are_an_error() {
        let pts = vec![Vec2::ZERO, Vec2::X, Vec2::Y, Vec2::X];
        assert!(delaunay(&pts, None).is_err());
    }
}
