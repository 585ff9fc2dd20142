//! Welded triangle meshes with the topology needed to walk points across the surface.

// foldhash: fast on small keys, seeded per process (see `sdf_core::weld`).
use foldhash::{HashMap, HashMapExt};
use std::fmt;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::error::{Error, Result};

/// Marker for "no neighbour" in [`TriMesh::adjacency`] and for "no welded vertex".
pub const NONE: u32 = u32::MAX;

/// Triangles whose area is at most `DEGENERATE_AREA_EPS · diag²` (with `diag` the bounding-box
/// diagonal) are dropped. The value is far below anything an f32 mesh can resolve
/// meaningfully, so only truly collapsed triangles go, but it is relative so that the same
/// mesh at any scale loses the same triangles.
pub const DEGENERATE_AREA_EPS: f64 = 1e-12;

/// A welded triangle mesh with per-triangle geometry and edge topology.
///
/// Built from raw positions and triangle indices as they come out of OBJ or glTF loaders,
/// which split vertices at UV seams and normal creases. Vertices are **welded by exact
/// position**: two vertices merge when their coordinates have identical bit patterns
/// (with `-0.0` treated as `0.0`). Loaders duplicate seam vertices by copying, so exact
/// welding recovers the true topology without ever merging vertices that are merely close
/// (which a tolerance could do on thin parts).
#[derive(Debug, Clone)]
pub struct TriMesh {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    original_to_welded: Vec<u32>,
    triangle_to_original: Vec<u32>,
    /// Per input triangle: the triangle standing for it (`NONE` if degenerate) and where
    /// each of its corners is there.
    from_input: Vec<(u32, [u8; 3])>,
    flipped: Vec<bool>,
    areas: Vec<f32>,
    normals: Vec<Vec3>,
    vertex_normals: Vec<Vec3>,
    total_area: f64,
    component: Vec<u32>,
    component_areas: Vec<f64>,
    sheet: Vec<u32>,
    adjacency: Vec<[u32; 3]>,
    /// Edges with exactly one triangle, as (triangle, local edge), in increasing order.
    rim_edges: Vec<(u32, u8)>,
    vertex_tri_offsets: Vec<u32>,
    vertex_tri_list: Vec<u32>,
    bbox_min: Vec3,
    bbox_max: Vec3,
    report: MeshReport,
}

/// Counts describing a [`TriMesh`]: what welding did and what the topology looks like.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeshReport {
    /// Number of input positions.
    pub input_vertices: usize,
    /// Number of input triangles.
    pub input_triangles: usize,
    /// Number of vertices after welding (including any only used by dropped triangles).
    pub vertices: usize,
    /// Number of welded vertices used by at least one kept triangle.
    pub used_vertices: usize,
    /// Number of kept (non-degenerate) triangles.
    pub triangles: usize,
    /// Number of triangles dropped as degenerate.
    pub degenerate_triangles: usize,
    /// Number of triangles dropped as duplicates (the same three vertices as an earlier one).
    pub duplicate_triangles: usize,
    /// Number of distinct edges.
    pub edges: usize,
    /// Edges with exactly one incident triangle.
    pub boundary_edges: usize,
    /// Edges with more than two incident triangles.
    pub non_manifold_edges: usize,
    /// Triangles turned round to agree with their neighbours' winding.
    pub flipped_triangles: usize,
    /// Number of edge-connected components.
    pub components: usize,
    /// Euler characteristic `V − E + F` over used vertices (2 for a sphere, 0 for a torus).
    pub euler_characteristic: i64,
    /// Total surface area.
    pub total_area: f64,
}

impl fmt::Display for MeshReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} -> {} vertices ({} used), {} -> {} triangles ({} degenerate, {} duplicates dropped), {} edges \
             ({} boundary, {} non-manifold), {} triangles turned to agree with their neighbours, \
             {} components, chi = {}, area = {:.6}",
            self.input_vertices,
            self.vertices,
            self.used_vertices,
            self.input_triangles,
            self.triangles,
            self.degenerate_triangles,
            self.duplicate_triangles,
            self.edges,
            self.boundary_edges,
            self.non_manifold_edges,
            self.flipped_triangles,
            self.components,
            self.euler_characteristic,
            self.total_area
        )
    }
}

/// Orients every patch of triangles connected across manifold edges consistently, so that
/// each such edge is traversed once in each direction; a patch keeps the winding of the larger
/// part of its area. Swaps corners 1 and 2 (and the matching adjacency entries) of the
/// triangles it turns, and returns which those are. On a non-orientable patch (a Möbius
/// strip) some edge must stay inconsistent; which one depends only on the triangle order.
/// Also returns every triangle's patch (see [`TriMesh::sheets`]).
fn orient(
    tris: &mut [[u32; 3]],
    adjacency: &mut [[u32; 3]],
    areas: &[f64],
) -> (Vec<bool>, Vec<u32>) {
    let nt = tris.len();
    // Whether `u` runs along the edge (a, b) in the same direction.
    let same_direction =
        |u: &[u32; 3], a: u32, b: u32| (0..3).any(|j| u[j] == a && u[(j + 1) % 3] == b);
    let mut turn = vec![false; nt];
    let mut seen = vec![false; nt];
    let mut sheet = vec![0u32; nt];
    let mut sheets = 0u32;
    let mut patch: Vec<u32> = Vec::new();
    for start in 0..nt {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        sheet[start] = sheets;
        patch.clear();
        patch.push(start as u32);
        // Breadth-first through the patch; `turn` relative to its first triangle.
        let mut k = 0;
        while k < patch.len() {
            let t = patch[k] as usize;
            k += 1;
            for i in 0..3 {
                let u = adjacency[t][i];
                if u == NONE || seen[u as usize] {
                    continue;
                }
                let (a, b) = (tris[t][(i + 1) % 3], tris[t][(i + 2) % 3]);
                seen[u as usize] = true;
                sheet[u as usize] = sheets;
                turn[u as usize] = turn[t] ^ same_direction(&tris[u as usize], a, b);
                patch.push(u);
            }
        }
        let turned: f64 = patch
            .iter()
            .filter(|&&t| turn[t as usize])
            .map(|&t| areas[t as usize])
            .sum();
        let total: f64 = patch.iter().map(|&t| areas[t as usize]).sum();
        if 2.0 * turned > total {
            for &t in &patch {
                turn[t as usize] = !turn[t as usize];
            }
        }
        sheets += 1;
    }
    for t in (0..nt).filter(|&t| turn[t]) {
        tris[t].swap(1, 2);
        // Local edge i lies opposite corner i: the edges opposite corners 1 and 2 swap too.
        adjacency[t].swap(1, 2);
    }
    (turn, sheet)
}

/// An input triangle before deduplication: on repeated vertices, too small, or kept with
/// its area and unit normal; with its welded vertices.
enum Shape {
    Degenerate,
    Flat([u32; 3]),
    Kept([u32; 3], f64, Vec3),
}

impl TriMesh {
    /// Welds, validates and analyses a raw triangle soup.
    ///
    /// Errors on non-finite positions, out-of-range indices, more than `u32::MAX` elements,
    /// or when no non-degenerate triangle is left.
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<Self> {
        if positions.len() >= NONE as usize {
            return Err(Error::TooLarge(positions.len()));
        }
        if triangles.len() >= NONE as usize {
            return Err(Error::TooLarge(triangles.len()));
        }
        if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::NonFinitePosition { index });
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v as usize >= positions.len()) {
                return Err(Error::IndexOutOfRange {
                    triangle: t,
                    vertex: v,
                    vertex_count: positions.len(),
                });
            }
        }

        let weld = sdf_core::weld::weld(positions);
        let welded: Vec<Vec3> = weld.first.iter().map(|&i| positions[i as usize]).collect();
        let original_to_welded = weld.map;

        let (bbox_min, bbox_max) = welded.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let diag = if welded.is_empty() {
            0.0
        } else {
            (bbox_max - bbox_min).as_dvec3().length()
        };
        let area_eps = DEGENERATE_AREA_EPS * diag * diag;

        // Drop degenerate triangles; geometry in f64 so that the area test is not dominated by
        // f32 cancellation on long thin triangles. A second triangle on the same three
        // vertices (either winding) would make all its edges non-manifold: it is dropped, and
        // points given on it are mapped to its twin, the first triangle on those vertices
        // (in input order) that is not degenerate.
        let shapes: Vec<Shape> = triangles
            .par_iter()
            .map(|tri| {
                let w = tri.map(|v| original_to_welded[v as usize]);
                if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
                    return Shape::Degenerate;
                }
                let [a, b, c] = w.map(|v| welded[v as usize].as_dvec3());
                let cross: DVec3 = (b - a).cross(c - a);
                let area = 0.5 * cross.length();
                // NaN-safe: a NaN area is also dropped.
                if area.is_nan() || area <= area_eps {
                    return Shape::Flat(w);
                }
                Shape::Kept(w, area, (cross / (2.0 * area)).as_vec3())
            })
            .collect();
        // Same vertex sets side by side (input order within each): the first non-degenerate
        // one of a set is kept, the later ones are its duplicates.
        let mut by_vertices: Vec<([u32; 3], u32)> = shapes
            .iter()
            .enumerate()
            .filter_map(|(t, shape)| match shape {
                Shape::Degenerate => None,
                Shape::Flat(w) | Shape::Kept(w, ..) => {
                    let mut key = *w;
                    key.sort_unstable();
                    Some((key, t as u32))
                }
            })
            .collect();
        by_vertices.par_sort_unstable();
        let mut twin_of = vec![NONE; triangles.len()];
        for group in by_vertices
            .chunk_by(|x, y| x.0 == y.0)
            .filter(|g| g.len() > 1)
        {
            let first = group
                .iter()
                .position(|&(_, t)| matches!(shapes[t as usize], Shape::Kept(..)));
            if let Some(k) = first {
                for &(_, t) in &group[k + 1..] {
                    twin_of[t as usize] = group[k].1;
                }
            }
        }
        let mut tris = Vec::with_capacity(triangles.len());
        let mut triangle_to_original = Vec::with_capacity(triangles.len());
        let mut areas = Vec::with_capacity(triangles.len());
        let mut normals = Vec::with_capacity(triangles.len());
        let mut degenerate = 0usize;
        let mut kept_as = vec![NONE; triangles.len()];
        let mut duplicates: Vec<(u32, u32)> = Vec::new(); // (input triangle, kept triangle)
        for (t, shape) in shapes.iter().enumerate() {
            if twin_of[t] != NONE {
                duplicates.push((t as u32, kept_as[twin_of[t] as usize]));
                continue;
            }
            let &Shape::Kept(w, area, normal) = shape else {
                degenerate += 1;
                continue;
            };
            kept_as[t] = tris.len() as u32;
            tris.push(w);
            triangle_to_original.push(t as u32);
            areas.push(area);
            normals.push(normal);
        }
        if tris.is_empty() {
            return Err(Error::EmptyMesh { degenerate });
        }

        let total_area: f64 = areas.iter().sum();
        let nt = tris.len();

        // Edge table: one entry per (triangle, local edge), where local edge i is the edge
        // opposite vertex i. Sorting groups the triangles sharing an edge.
        let mut edges: Vec<(u64, u32, u8)> = Vec::with_capacity(3 * nt);
        for (t, tri) in tris.iter().enumerate() {
            for i in 0..3 {
                let (a, b) = (tri[(i + 1) % 3], tri[(i + 2) % 3]);
                let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
                edges.push((key, t as u32, i as u8));
            }
        }
        edges.par_sort_unstable();

        let mut adjacency = vec![[NONE; 3]; nt];
        let mut uf = sdf_core::DisjointSets::new(nt);
        let (mut edge_count, mut boundary_edges, mut non_manifold_edges) = (0, 0, 0);
        let mut rim_edges = Vec::new();
        for group in edges.chunk_by(|x, y| x.0 == y.0) {
            edge_count += 1;
            match group.len() {
                1 => {
                    boundary_edges += 1;
                    rim_edges.push((group[0].1, group[0].2));
                }
                2 => {
                    let ((_, t0, i0), (_, t1, i1)) = (group[0], group[1]);
                    adjacency[t0 as usize][i0 as usize] = t1;
                    adjacency[t1 as usize][i1 as usize] = t0;
                }
                // More than two faces: walking cannot choose a continuation, so the edge acts
                // as a boundary for walks, but the faces still belong to one component.
                _ => non_manifold_edges += 1,
            }
            for w in group.windows(2) {
                uf.join(w[0].1, w[1].1);
            }
        }

        // Consistent winding: models often come with some triangles wound against their
        // neighbours, which would turn their normals (and the surface graph's triangles)
        // inside out there. Each patch connected across manifold edges is oriented to agree
        // with the larger part of its own area.
        let (flipped, sheet) = orient(&mut tris, &mut adjacency, &areas);
        for (n, _) in normals.iter_mut().zip(&flipped).filter(|(_, f)| **f) {
            *n = -*n;
        }
        let flipped_triangles = flipped.iter().filter(|&&f| f).count();
        // A turned triangle's edges opposite corners 1 and 2 swapped places (see `orient`).
        for (t, i) in &mut rim_edges {
            if flipped[*t as usize] && *i != 0 {
                *i = 3 - *i;
            }
        }
        rim_edges.sort_unstable();
        // Where each input triangle went, with its corners' places there (after turning).
        let mut from_input = vec![(NONE, [0u8; 3]); triangles.len()];
        let place = |input: u32, kept: u32| {
            let w = triangles[input as usize].map(|v| original_to_welded[v as usize]);
            let k = tris[kept as usize];
            let at = |v: u32| k.iter().position(|&c| c == v).expect("same vertices") as u8;
            (kept, w.map(at))
        };
        for (kept, &input) in triangle_to_original.iter().enumerate() {
            from_input[input as usize] = place(input, kept as u32);
        }
        for &(input, twin) in &duplicates {
            from_input[input as usize] = place(input, twin);
        }

        // Component ids numbered in order of their first triangle.
        let mut root_to_id = HashMap::new();
        let mut component = Vec::with_capacity(nt);
        let mut component_areas: Vec<f64> = Vec::new();
        for (t, &area) in areas.iter().enumerate() {
            let root = uf.find(t as u32);
            let id = *root_to_id.entry(root).or_insert_with(|| {
                component_areas.push(0.0);
                (component_areas.len() - 1) as u32
            });
            component.push(id);
            component_areas[id as usize] += area;
        }

        // Vertex -> triangles in compressed rows.
        let nv = welded.len();
        let crate::rows::Rows {
            offsets: vertex_tri_offsets,
            items: vertex_tri_list,
        } = crate::rows::Rows::vertex_triangles(nv, &tris);
        // Area-weighted vertex normals (sum of the unnormalised face normals), for smooth
        // tangent planes across edges.
        let mut vertex_normals = vec![Vec3::ZERO; nv];
        for (t, tri) in tris.iter().enumerate() {
            let weighted = normals[t] * areas[t] as f32;
            for &v in tri {
                vertex_normals[v as usize] += weighted;
            }
        }
        for n in &mut vertex_normals {
            *n = n.normalize_or_zero();
        }
        let used_vertices = (0..nv)
            .filter(|&v| vertex_tri_offsets[v + 1] > vertex_tri_offsets[v])
            .count();

        let report = MeshReport {
            input_vertices: positions.len(),
            input_triangles: triangles.len(),
            vertices: nv,
            used_vertices,
            triangles: nt,
            degenerate_triangles: degenerate,
            duplicate_triangles: duplicates.len(),
            edges: edge_count,
            boundary_edges,
            non_manifold_edges,
            flipped_triangles,
            components: component_areas.len(),
            euler_characteristic: used_vertices as i64 - edge_count as i64 + nt as i64,
            total_area,
        };

        Ok(Self {
            positions: welded,
            triangles: tris,
            original_to_welded,
            triangle_to_original,
            from_input,
            flipped,
            areas: areas.iter().map(|&a| a as f32).collect(),
            normals,
            vertex_normals,
            total_area,
            component,
            component_areas,
            sheet,
            adjacency,
            rim_edges,
            vertex_tri_offsets,
            vertex_tri_list,
            bbox_min,
            bbox_max,
            report,
        })
    }

    /// Whether triangle `t` is wound against its input triangle (corners 1 and 2 swapped to
    /// agree with its neighbours).
    pub fn is_flipped(&self, t: u32) -> bool {
        self.flipped[t as usize]
    }

    /// The triangle and barycentrics standing for a point given on input triangle `input`
    /// (an index into the triangles given to [`TriMesh::new`], corners in that order): the
    /// input triangle itself, perhaps turned round, or the twin that a duplicate was dropped
    /// for. `None` for degenerate (dropped) triangles and indices out of range.
    pub fn from_input(&self, input: u32, bary: [f32; 3]) -> Option<(u32, [f32; 3])> {
        let &(t, place) = self.from_input.get(input as usize)?;
        if t == NONE {
            return None;
        }
        let mut out = [0.0; 3];
        for (b, &k) in bary.iter().zip(&place) {
            out[k as usize] = *b;
        }
        Some((t, out))
    }

    /// Welded vertex positions.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Kept triangles, as indices into [`positions`](Self::positions).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of kept triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// For every input vertex, the welded vertex it became.
    pub fn original_to_welded(&self) -> &[u32] {
        &self.original_to_welded
    }

    /// For every kept triangle, the index of the input triangle it came from.
    pub fn triangle_to_original(&self) -> &[u32] {
        &self.triangle_to_original
    }

    /// The three corner positions of triangle `t`.
    #[inline]
    pub fn corners(&self, t: u32) -> [Vec3; 3] {
        // Indexed one by one: `array::map` was left as a call in the walks' inner loop.
        let [a, b, c] = self.triangles[t as usize];
        let p = &self.positions;
        [p[a as usize], p[b as usize], p[c as usize]]
    }

    /// Area of every kept triangle.
    pub fn areas(&self) -> &[f32] {
        &self.areas
    }

    /// Unit normal of every kept triangle (right-handed with respect to its vertex order).
    pub fn normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// Unit area-weighted normal of every welded vertex (zero for unused vertices, or where
    /// the incident faces cancel out).
    pub fn vertex_normals(&self) -> &[Vec3] {
        &self.vertex_normals
    }

    /// Smooth unit normal at barycentric position `bary` of triangle `t`: the interpolated
    /// vertex normals, falling back to the face normal where they cancel out. `None` if `t`
    /// is not a triangle of the mesh.
    #[inline]
    pub fn smooth_normal(&self, t: u32, bary: [f32; 3]) -> Option<Vec3> {
        let tri = self.triangles.get(t as usize)?;
        let n = tri.iter().zip(bary).fold(Vec3::ZERO, |acc, (&v, b)| {
            acc + self.vertex_normals[v as usize] * b
        });
        Some(n.try_normalize().unwrap_or(self.normals[t as usize]))
    }

    /// Total surface area (accumulated in f64).
    pub fn total_area(&self) -> f64 {
        self.total_area
    }

    /// Component id of every triangle (edge connectivity, numbered by first triangle).
    pub fn components(&self) -> &[u32] {
        &self.component
    }

    /// Area of every component, indexed by component id.
    pub fn component_areas(&self) -> &[f64] {
        &self.component_areas
    }

    /// Sheet of every triangle: triangles connected across manifold edges (two triangles),
    /// numbered by first triangle. A component splits into several where non-manifold edges
    /// cut it through (panels meeting at a T); a fin is a sheet of its own.
    pub fn sheets(&self) -> &[u32] {
        &self.sheet
    }

    /// Neighbour across each edge of every triangle: entry `i` is the triangle across the
    /// edge opposite vertex `i`, or [`NONE`] for boundary and non-manifold edges.
    pub fn adjacency(&self) -> &[[u32; 3]] {
        &self.adjacency
    }

    /// The edges with exactly one triangle (not the non-manifold ones), as (triangle, local
    /// edge `i`, the edge opposite vertex `i`), in increasing order.
    pub fn rim_edges(&self) -> &[(u32, u8)] {
        &self.rim_edges
    }

    /// Triangles incident to welded vertex `v` (empty for unused or out-of-range vertices).
    pub fn vertex_triangles(&self, v: u32) -> &[u32] {
        let v = v as usize;
        if v >= self.positions.len() {
            return &[];
        }
        let (a, b) = (self.vertex_tri_offsets[v], self.vertex_tri_offsets[v + 1]);
        &self.vertex_tri_list[a as usize..b as usize]
    }

    /// Axis-aligned bounding box `(min, max)` of the welded vertices.
    pub fn bounding_box(&self) -> (Vec3, Vec3) {
        (self.bbox_min, self.bbox_max)
    }

    /// Length of the bounding-box diagonal.
    pub fn diagonal(&self) -> f32 {
        (self.bbox_max - self.bbox_min).length()
    }

    /// Welding and topology counts.
    pub fn report(&self) -> &MeshReport {
        &self.report
    }
}

/// An unwelded triangle soup, as produced by the generators in [`test_shapes`] or a loader.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawMesh {
    /// Vertex positions (may contain duplicates, e.g. at UV seams).
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

impl RawMesh {
    /// Welds and analyses the soup; see [`TriMesh::new`].
    pub fn weld(&self) -> Result<TriMesh> {
        TriMesh::new(&self.positions, &self.triangles)
    }

    /// Appends another soup (its indices are shifted), e.g. to build multi-component meshes.
    pub fn append(&mut self, other: &RawMesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
    }

    /// Returns the soup moved by `offset`.
    pub fn translated(mut self, offset: Vec3) -> Self {
        for p in &mut self.positions {
            *p += offset;
        }
        self
    }
}

/// Procedural meshes for tests, examples and benchmarks.
///
/// Every generator emits *split* vertices the way file loaders do (seam columns duplicated,
/// box faces with their own corners), so the results also exercise welding.
pub mod test_shapes {
    use std::f32::consts::{PI, TAU};

    use glam::Vec3;

    use super::RawMesh;

    /// Grid of `(cols + 1) × (rows + 1)` vertices from `f(u, v)` with `u, v ∈ [0, 1]`, two
    /// triangles per cell, counter-clockwise when `f` maps (u, v) right-handedly.
    fn grid(cols: u32, rows: u32, f: impl Fn(f32, f32) -> Vec3) -> RawMesh {
        let mut m = RawMesh::default();
        for j in 0..=rows {
            for i in 0..=cols {
                m.positions
                    .push(f(i as f32 / cols as f32, j as f32 / rows as f32));
            }
        }
        let idx = |i: u32, j: u32| j * (cols + 1) + i;
        for j in 0..rows {
            for i in 0..cols {
                let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
                m.triangles.push([a, b, c]);
                m.triangles.push([a, c, d]);
            }
        }
        m
    }

    /// UV sphere of `radius` with `segments` longitudes and `rings` latitude bands. The seam
    /// column and the pole rows are duplicated (as in a UV-mapped export); the pole rows give
    /// degenerate triangles that welding drops (`2 · segments` of them).
    pub fn uv_sphere(radius: f32, segments: u32, rings: u32) -> RawMesh {
        let segments = segments.max(3);
        let rings = rings.max(2);
        grid(segments, rings, |u, v| {
            let (theta, phi) = (u * TAU, v * PI);
            // Exact pole and seam coordinates so that duplicated vertices weld exactly.
            let (st, ct) = if u == 1.0 {
                (0.0, 1.0)
            } else {
                theta.sin_cos()
            };
            let (sp, cp) = if v == 0.0 {
                (0.0, 1.0)
            } else if v == 1.0 {
                (0.0, -1.0)
            } else {
                phi.sin_cos()
            };
            radius * Vec3::new(sp * ct, sp * st, -cp)
        })
    }

    /// Icosphere: an icosahedron subdivided `subdivisions` times and projected onto the
    /// sphere of `radius`. Each face is emitted with its own vertices (fully split).
    pub fn icosphere(radius: f32, subdivisions: u32) -> RawMesh {
        let t = (1.0 + 5f32.sqrt()) / 2.0;
        let v = [
            [-1.0, t, 0.0],
            [1.0, t, 0.0],
            [-1.0, -t, 0.0],
            [1.0, -t, 0.0],
            [0.0, -1.0, t],
            [0.0, 1.0, t],
            [0.0, -1.0, -t],
            [0.0, 1.0, -t],
            [t, 0.0, -1.0],
            [t, 0.0, 1.0],
            [-t, 0.0, -1.0],
            [-t, 0.0, 1.0],
        ]
        .map(|p| Vec3::from_array(p).normalize());
        let faces: [[usize; 3]; 20] = [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        let n = 1u32 << subdivisions.min(10);
        let mut m = RawMesh::default();
        for f in faces {
            // Lattice point (i, j) of the face as integer weights on its corner vertices.
            // Summing the weighted corners in order of vertex id (skipping zero weights)
            // makes points on an edge shared by two faces bit-identical, so they weld.
            let point = |i: u32, j: u32| {
                let mut terms = [(f[0], n - i - j), (f[1], i), (f[2], j)];
                terms.sort_unstable();
                let p = terms
                    .iter()
                    .filter(|&&(_, w)| w > 0)
                    .fold(Vec3::ZERO, |acc, &(k, w)| {
                        acc + v[k] * (w as f32 / n as f32)
                    });
                radius * p.normalize()
            };
            let base = m.positions.len() as u32;
            let mut index = std::collections::HashMap::new();
            for j in 0..=n {
                for i in 0..=n - j {
                    index.insert((i, j), base + index.len() as u32);
                    m.positions.push(point(i, j));
                }
            }
            for j in 0..n {
                for i in 0..n - j {
                    m.triangles
                        .push([index[&(i, j)], index[&(i + 1, j)], index[&(i, j + 1)]]);
                    if i + j + 1 < n {
                        m.triangles.push([
                            index[&(i + 1, j)],
                            index[&(i + 1, j + 1)],
                            index[&(i, j + 1)],
                        ]);
                    }
                }
            }
        }
        m
    }

    /// Torus around the z axis with tube centre radius `major` and tube radius `minor`; the
    /// seam rows and columns are duplicated.
    pub fn torus(major: f32, minor: f32, segments: u32, sides: u32) -> RawMesh {
        let (segments, sides) = (segments.max(3), sides.max(3));
        grid(segments, sides, |u, v| {
            let (su, cu) = if u == 1.0 {
                (0.0, 1.0)
            } else {
                (u * TAU).sin_cos()
            };
            let (sv, cv) = if v == 1.0 {
                (0.0, 1.0)
            } else {
                (v * TAU).sin_cos()
            };
            let r = major + minor * cv;
            Vec3::new(r * cu, r * su, minor * sv)
        })
    }

    /// Closed box `width × width × 0.01·width` centred at the origin, its large faces split
    /// into `cells × cells` squares and the thin sides into `cells × 1`. Each face has its own
    /// vertices. The two large faces are 1 % of the width apart: a test for not letting the
    /// two sides of thin parts interact.
    pub fn thin_slab(width: f32, cells: u32) -> RawMesh {
        let n = cells.max(1);
        let h = 0.5 * width;
        let t = 0.005 * width;
        // Lattice coordinate along a large side, computed identically on every face so that
        // shared vertices weld exactly.
        // The fraction is snapped to the lattice first, so that e.g. `1 − i/n` gives the
        // same bits as `(n − i)/n` computed by the grid.
        let s = move |k: f32| -h + width * ((k * n as f32).round() / n as f32);
        let mut m = RawMesh::default();
        // Top (+z) and bottom (−z), outward normals.
        m.append(&grid(n, n, |u, v| Vec3::new(s(u), s(v), t)));
        m.append(&grid(n, n, |u, v| Vec3::new(s(v), s(u), -t)));
        // Four thin sides: u along the long edge, v across the thickness.
        let z = move |v: f32| if v == 0.0 { -t } else { t };
        m.append(&grid(n, 1, |u, v| Vec3::new(s(u), -h, z(v))));
        m.append(&grid(n, 1, |u, v| Vec3::new(h, s(u), z(v))));
        m.append(&grid(n, 1, |u, v| Vec3::new(s(1.0 - u), h, z(v))));
        m.append(&grid(n, 1, |u, v| Vec3::new(-h, s(1.0 - u), z(v))));
        m
    }

    /// Open flat square `width × width` in the z = 0 plane centred at the origin, split into
    /// `cells × cells` squares (shared vertices, boundary all around).
    pub fn flat_grid(width: f32, cells: u32) -> RawMesh {
        let n = cells.max(1);
        let h = 0.5 * width;
        grid(n, n, |u, v| Vec3::new(-h + width * u, -h + width * v, 0.0))
    }

    /// Axis-aligned cube of edge `size` centred at the origin with 24 split vertices (four
    /// per face) and 12 triangles, as a textured-cube export would have.
    pub fn split_cube(size: f32) -> RawMesh {
        let h = 0.5 * size;
        let c = move |k: f32| if k == 0.0 { -h } else { h };
        let mut m = RawMesh::default();
        m.append(&grid(1, 1, |u, v| Vec3::new(c(u), c(v), h)));
        m.append(&grid(1, 1, |u, v| Vec3::new(c(v), c(u), -h)));
        m.append(&grid(1, 1, |u, v| Vec3::new(h, c(u), c(v))));
        m.append(&grid(1, 1, |u, v| Vec3::new(-h, c(v), c(u))));
        m.append(&grid(1, 1, |u, v| Vec3::new(c(v), h, c(u))));
        m.append(&grid(1, 1, |u, v| Vec3::new(c(u), -h, c(v))));
        m
    }
}
