//! Figures of a surface graph against the surface it was built on, from plain arrays (graph
//! vertex positions and faces, input positions and triangles), written apart from the graph
//! code so that they cannot share its mistakes.

use crate::soup::Soup;
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::collections::HashMap;
use std::fmt;

/// `n` points spread uniformly by area over `surface`: triangles drawn in proportion to their
/// area, barycentrics uniform in the triangle. Deterministic in `seed`.
pub fn area_uniform_samples(surface: &Soup, n: usize, seed: u64) -> Vec<(u32, [f32; 3])> {
    let mut cumulative = Vec::with_capacity(surface.triangles.len());
    let mut total = 0.0f64;
    for t in 0..surface.triangles.len() {
        let [a, b, c] = surface.corners(t);
        total += 0.5 * (b - a).cross(c - a).length() as f64;
        cumulative.push(total);
    }
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let x = rng.random_range(0.0..total);
            let t = cumulative
                .partition_point(|&c| c <= x)
                .min(cumulative.len() - 1);
            let (u, v) = (rng.random_range(0.0..1.0f32), rng.random_range(0.0..1.0f32));
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            (t as u32, [1.0 - u - v, u, v])
        })
        .collect()
}

/// Points of `0..points` in no face.
pub fn isolated_points(points: usize, faces: &[[u32; 3]]) -> usize {
    let mut used = vec![false; points];
    for f in faces {
        for &v in f {
            if let Some(u) = used.get_mut(v as usize) {
                *u = true;
            }
        }
    }
    used.iter().filter(|&&u| !u).count()
}

/// Closest point of triangle `[a, b, c]` to `p` (Ericson, *Real-Time Collision Detection*
/// 5.1.5).
pub fn closest_on_triangle(p: Vec3, [a, b, c]: [Vec3; 3]) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    a + ab * v + ac * w
}

/// Distance to a triangle soup: a uniform grid of cells holding the triangles whose bounding
/// boxes overlap them, searched ring by ring.
pub struct SurfaceDistance {
    corners: Vec<[Vec3; 3]>,
    lo: Vec3,
    cell: f32,
    dims: [i32; 3],
    cells: HashMap<[i32; 3], Vec<u32>>,
}

impl SurfaceDistance {
    /// The grid over `surface`'s triangles, cells about `cell` wide (a point spacing is good).
    pub fn new(surface: &Soup, cell: f32) -> SurfaceDistance {
        let (lo, hi) = surface.bounds();
        let cell = cell
            .max((hi - lo).max_element() / 512.0)
            .max(f32::MIN_POSITIVE);
        let dims = ((hi - lo) / cell)
            .ceil()
            .as_ivec3()
            .max(glam::IVec3::ONE)
            .to_array();
        let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
        let corners: Vec<[Vec3; 3]> = (0..surface.triangles.len())
            .map(|t| surface.corners(t))
            .collect();
        let at = |p: Vec3| ((p - lo) / cell).floor().as_ivec3();
        for (t, c) in corners.iter().enumerate() {
            let a = at(c[0].min(c[1]).min(c[2]));
            let b = at(c[0].max(c[1]).max(c[2]));
            for x in a.x..=b.x {
                for y in a.y..=b.y {
                    for z in a.z..=b.z {
                        cells.entry([x, y, z]).or_default().push(t as u32);
                    }
                }
            }
        }
        SurfaceDistance {
            corners,
            lo,
            cell,
            dims,
            cells,
        }
    }

    /// Distance from `p` to the nearest triangle.
    pub fn distance(&self, p: Vec3) -> f32 {
        let c = ((p - self.lo) / self.cell).floor().as_ivec3();
        let mut best = f32::INFINITY;
        let reach = self.dims.iter().copied().max().unwrap_or(1) + 2;
        for r in 0..=reach {
            // Every triangle not yet seen is at least (r − 1) cells away.
            if best <= (r as f32 - 1.0).max(0.0) * self.cell {
                break;
            }
            for x in -r..=r {
                for y in -r..=r {
                    for z in -r..=r {
                        if x.abs().max(y.abs()).max(z.abs()) != r {
                            continue;
                        }
                        if let Some(list) = self.cells.get(&[c.x + x, c.y + y, c.z + z]) {
                            for &t in list {
                                let q = closest_on_triangle(p, self.corners[t as usize]);
                                best = best.min(q.distance(p));
                            }
                        }
                    }
                }
            }
        }
        best
    }
}

/// Edge lengths and chord deviation of a graph.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EdgeFigures {
    /// Distinct graph edges.
    pub edges: usize,
    /// Median edge length.
    pub median: f32,
    /// Longest edge over the median.
    pub max_ratio: f32,
    /// Edges longer than three medians.
    pub over_3x: usize,
    /// Largest distance of a chord (sampled) from the surface, over the median edge.
    pub max_chord: f32,
    /// Edges whose chord leaves the surface by more than half a median edge.
    pub chords_over_half: usize,
}

impl fmt::Display for EdgeFigures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} edges, longest {:.2}× median ({} over 3×), chord off the surface up to {:.2} \
             median edges ({} over 0.5)",
            self.edges, self.max_ratio, self.over_3x, self.max_chord, self.chords_over_half
        )
    }
}

/// The distinct undirected edges of `faces`, sorted.
pub fn edges(faces: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let mut e: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
        .collect();
    e.sort_unstable();
    e.dedup();
    e
}

/// Edge lengths of the graph (`vertices`, `faces`) and how far its chords leave `surface`,
/// each chord sampled at `samples` interior points.
pub fn edge_figures(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    surface: &SurfaceDistance,
    samples: usize,
) -> EdgeFigures {
    let e = edges(faces);
    if e.is_empty() {
        return EdgeFigures::default();
    }
    let len: Vec<f32> = e
        .iter()
        .map(|&(a, b)| vertices[a as usize].distance(vertices[b as usize]))
        .collect();
    let mut sorted = len.clone();
    sorted.sort_unstable_by(f32::total_cmp);
    let median = sorted[sorted.len() / 2].max(f32::MIN_POSITIVE);
    let mut out = EdgeFigures {
        edges: e.len(),
        median,
        max_ratio: sorted[sorted.len() - 1] / median,
        over_3x: len.iter().filter(|&&l| l > 3.0 * median).count(),
        ..Default::default()
    };
    for &(a, b) in &e {
        let (p, q) = (vertices[a as usize], vertices[b as usize]);
        let dev = (1..=samples)
            .map(|i| surface.distance(p.lerp(q, i as f32 / (samples + 1) as f32)))
            .fold(0.0f32, f32::max)
            / median;
        out.max_chord = out.max_chord.max(dev);
        out.chords_over_half += (dev > 0.5) as usize;
    }
    out
}

/// Edge-connected components of `surface` (triangles sharing an edge), numbered in order of
/// their first triangle.
pub fn components(surface: &Soup) -> Vec<u32> {
    let nt = surface.triangles.len();
    let mut parent: Vec<u32> = (0..nt as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    let mut by_edge: HashMap<(u32, u32), u32> = HashMap::new();
    for (t, tri) in surface.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if let Some(&u) = by_edge.get(&(a.min(b), a.max(b))) {
                let (x, y) = (find(&mut parent, u), find(&mut parent, t as u32));
                parent[x.max(y) as usize] = x.min(y);
            } else {
                by_edge.insert((a.min(b), a.max(b)), t as u32);
            }
        }
    }
    let mut id = HashMap::new();
    (0..nt as u32)
        .map(|t| {
            let r = find(&mut parent, t);
            let next = id.len() as u32;
            *id.entry(r).or_insert(next)
        })
        .collect()
}

/// Topology of one closed manifold component of the input and of the graph over its points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ComponentTopology {
    /// Component number (see [`components`]).
    pub component: u32,
    /// Points on it.
    pub points: usize,
    /// `V − E + F` of the input component.
    pub input_euler: i64,
    /// `V − E + F` of the graph faces whose corners all lie on it (its points as vertices).
    pub graph_euler: i64,
    /// Graph edges there with other than two faces.
    pub graph_open_edges: usize,
    /// Edge-connected pieces of the graph there.
    pub graph_pieces: usize,
}

impl ComponentTopology {
    /// The graph is one closed surface with the input's Euler characteristic (so its genus).
    pub fn matches(&self) -> bool {
        self.input_euler == self.graph_euler && self.graph_open_edges == 0 && self.graph_pieces == 1
    }
}

/// For every closed manifold component of `surface` (a welded soup: every edge on exactly
/// two triangles, every vertex's triangles one fan) holding at least `min_points` points:
/// its topology and the graph's. `point_triangle[i]` is the triangle of `surface` point `i`
/// (graph vertex `i`) lies on.
pub fn closed_topology(
    surface: &Soup,
    point_triangle: &[u32],
    faces: &[[u32; 3]],
    min_points: usize,
) -> Vec<ComponentTopology> {
    let comp = components(surface);
    let nc = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    // Input: manifold edges and vertices, V − E + F.
    let mut closed = vec![true; nc];
    let mut euler = vec![0i64; nc];
    let mut edge_count: HashMap<(u32, u32), u32> = HashMap::new();
    for (t, tri) in surface.triangles.iter().enumerate() {
        euler[comp[t] as usize] += 1;
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            *edge_count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut edge_comp: HashMap<(u32, u32), u32> = HashMap::new();
    for (t, tri) in surface.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edge_comp.insert((a.min(b), a.max(b)), comp[t]);
        }
    }
    for (e, &n) in &edge_count {
        let c = edge_comp[e] as usize;
        euler[c] -= 1;
        if n != 2 {
            closed[c] = false;
        }
    }
    // Vertices: per component that uses them; a vertex in two components, or whose
    // triangles in one component form several fans, is not manifold there.
    let mut vertex_tris: HashMap<u32, Vec<u32>> = HashMap::new();
    for (t, tri) in surface.triangles.iter().enumerate() {
        for &v in tri {
            vertex_tris.entry(v).or_default().push(t as u32);
        }
    }
    for (&v, tris) in &vertex_tris {
        let mut by_comp: HashMap<u32, Vec<u32>> = HashMap::new();
        for &t in tris {
            by_comp.entry(comp[t as usize]).or_default().push(t);
        }
        for (c, ts) in by_comp {
            euler[c as usize] += 1;
            if fans(surface, v, &ts) != 1 {
                closed[c as usize] = false;
            }
        }
    }
    // Graph.
    let pc = |v: u32| comp[point_triangle[v as usize] as usize];
    let mut points = vec![0usize; nc];
    for i in 0..point_triangle.len() as u32 {
        points[pc(i) as usize] += 1;
    }
    let mut out = Vec::new();
    for c in 0..nc as u32 {
        if !closed[c as usize] || points[c as usize] < min_points {
            continue;
        }
        let local: Vec<[u32; 3]> = faces
            .iter()
            .copied()
            .filter(|f| f.iter().all(|&v| pc(v) == c))
            .collect();
        let mut ec: HashMap<(u32, u32), u32> = HashMap::new();
        for f in &local {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                *ec.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let pieces = pieces(&local);
        out.push(ComponentTopology {
            component: c,
            points: points[c as usize],
            input_euler: euler[c as usize],
            graph_euler: points[c as usize] as i64 - ec.len() as i64 + local.len() as i64,
            graph_open_edges: ec.values().filter(|&&n| n != 2).count(),
            graph_pieces: pieces,
        });
    }
    out
}

/// Fans of triangles `ts` around vertex `v` (triangles joined by an edge through `v`).
fn fans(surface: &Soup, v: u32, ts: &[u32]) -> usize {
    let others = |t: u32| {
        let tri = surface.triangles[t as usize];
        tri.into_iter().filter(move |&x| x != v)
    };
    let mut fan = vec![usize::MAX; ts.len()];
    let mut count = 0;
    for s in 0..ts.len() {
        if fan[s] != usize::MAX {
            continue;
        }
        fan[s] = count;
        let mut stack = vec![s];
        while let Some(i) = stack.pop() {
            for j in 0..ts.len() {
                if fan[j] == usize::MAX && others(ts[i]).any(|x| others(ts[j]).any(|y| x == y)) {
                    fan[j] = count;
                    stack.push(j);
                }
            }
        }
        count += 1;
    }
    count
}

/// Edge-connected pieces of a face list.
fn pieces(faces: &[[u32; 3]]) -> usize {
    let mut parent: Vec<usize> = (0..faces.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut by_edge: HashMap<(u32, u32), usize> = HashMap::new();
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if let Some(&g) = by_edge.get(&(a.min(b), a.max(b))) {
                let (x, y) = (find(&mut parent, g), find(&mut parent, f));
                parent[x.max(y)] = x.min(y);
            } else {
                by_edge.insert((a.min(b), a.max(b)), f);
            }
        }
    }
    (0..faces.len())
        .filter(|&f| find(&mut parent, f) == f)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soup;

    #[test]
    fn closest_point_and_distance() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let q = closest_on_triangle(Vec3::new(0.2, 0.2, 1.0), tri);
        assert!(q.distance(Vec3::new(0.2, 0.2, 0.0)) < 1e-6, "{q}");
        assert_eq!(
            closest_on_triangle(Vec3::new(-1.0, -1.0, 0.0), tri),
            Vec3::ZERO
        );
        let s = soup::icosphere(1.0, 4);
        let d = SurfaceDistance::new(&s, 0.1);
        assert!(d.distance(Vec3::ZERO) > 0.98 && d.distance(Vec3::ZERO) <= 1.0);
        assert!((d.distance(Vec3::new(3.0, 0.0, 0.0)) - 2.0).abs() < 0.01);
    }

    #[test]
    fn samples_are_spread_by_area() {
        // Two triangles, one twice the other's area.
        let s = Soup {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(3.0, 0.0, 0.0)],
            triangles: vec![[0, 1, 2], [1, 3, 2]],
        };
        let samples = area_uniform_samples(&s, 40_000, 1);
        let first = samples.iter().filter(|s| s.0 == 0).count() as f64 / 40_000.0;
        assert!((first - 1.0 / 3.0).abs() < 0.01, "{first}");
    }

    #[test]
    fn topology_of_a_tetrahedron_graph() {
        let s = soup::icosphere(1.0, 0);
        // Four points on four triangles joined as a tetrahedron: a sphere.
        let faces = [[0, 1, 2], [0, 3, 1], [1, 3, 2], [0, 2, 3]];
        let t = closed_topology(&s, &[0, 5, 10, 15], &faces, 1);
        assert_eq!(t.len(), 1);
        assert!(t[0].matches(), "{t:?}");
        let t = closed_topology(&s, &[0, 5, 10, 15], &faces[..3], 1);
        assert!(!t[0].matches(), "{t:?}");
    }
}
