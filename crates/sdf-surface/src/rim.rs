//! Rims (boundary edges) of a mesh in the point relaxation.
//!
//! Relaxation alone presses points against a rim unevenly: a point there only feels
//! neighbours on the inner side, and the rim ends up with close pairs and gaps just behind
//! them. So every boundary loop gets a fixed row of points spaced evenly along it
//! ([`rim_points`]), the free points relax against that row, and a short-range push from the
//! nearest rim ([`Walls`]) keeps free points from squeezing into it. A rim pushes only the
//! points of its own sheet: the rims of a fin standing on a surface (its sides, and its base,
//! a non-manifold edge) would otherwise pull the surface's points towards the fin, where they
//! rock back and forth across its base.

use glam::Vec3;
use rayon::prelude::*;

use crate::grid::PointGrid;
use crate::mesh::{NONE, TriMesh};
use crate::surface::{SurfacePoint, position};

/// One boundary edge.
struct Wall {
    a: Vec3,
    b: Vec3,
    /// Unit direction in the edge's triangle plane, perpendicular to the edge, pointing out
    /// of the surface.
    out: Vec3,
    /// Normal of the edge's triangle.
    normal: Vec3,
    /// Sheet of the edge's triangle ([`TriMesh::sheets`]).
    sheet: u32,
}

/// The boundary edges of a mesh (edges with one triangle, and non-manifold edges, where the
/// relaxation's walk stops) with a spatial hash over points along them.
pub(crate) struct Walls {
    walls: Vec<Wall>,
    /// Wall of every sample point in `grid`.
    sample_wall: Vec<u32>,
    grid: PointGrid,
    /// Every point of a wall lies within this distance of one of its samples.
    slack: f32,
}

/// The nearest boundary point to a query.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallHit {
    /// Closest point on the boundary edge.
    pub point: Vec3,
    /// Outward unit direction there (see [`Wall::out`]).
    pub out: Vec3,
}

impl Walls {
    /// Boundary edges of `mesh`, or `None` when it is closed. `spacing` is the scale of the
    /// queries: long edges are sampled at that step for the spatial hash.
    pub(crate) fn new(mesh: &TriMesh, spacing: f32) -> Option<Self> {
        let sheets = mesh.sheets();
        let mut walls = Vec::new();
        for (t, adj) in mesh.adjacency().iter().enumerate() {
            let [a, b, c] = mesh.corners(t as u32);
            let corners = [a, b, c];
            let normal = mesh.normals()[t];
            for (e, &other) in adj.iter().enumerate() {
                if other != NONE {
                    continue;
                }
                // Edge opposite corner e.
                let (p, q, opposite) = (corners[(e + 1) % 3], corners[(e + 2) % 3], corners[e]);
                let along = q - p;
                let mut out = along.cross(normal).normalize_or_zero();
                if out.dot(opposite - p) > 0.0 {
                    out = -out;
                }
                if out == Vec3::ZERO {
                    continue;
                }
                walls.push(Wall {
                    a: p,
                    b: q,
                    out,
                    normal,
                    sheet: sheets[t],
                });
            }
        }
        let step = spacing.max(f32::MIN_POSITIVE);
        let walls = without_slits(walls, step);
        if walls.is_empty() {
            return None;
        }
        let (mut samples, mut sample_wall) = (Vec::new(), Vec::new());
        let mut slack = 0.0f32;
        for (w, wall) in walls.iter().enumerate() {
            let length = wall.a.distance(wall.b);
            let pieces = ((length / step).ceil() as usize).clamp(1, 1 << 16);
            for k in 0..pieces {
                let s = (k as f32 + 0.5) / pieces as f32;
                samples.push(wall.a.lerp(wall.b, s));
                sample_wall.push(w as u32);
            }
            // Every point of the wall is within half a piece of a sample.
            slack = slack.max(0.5 * length / pieces as f32);
        }
        Some(Self {
            // Cells of three steps: a query (half a repulsion radius, about a spacing, plus
            // the slack) then spans 2³ cells instead of 4³, which cost more to visit than
            // the few more samples in each ("torus, everything": the queries' share of the
            // build 8.9 → 4.6 %).
            grid: PointGrid::new(&samples, 3.0 * step),
            walls,
            sample_wall,
            slack,
        })
    }

    /// For every triangle of `mesh`: whether some place in it may lie within `radius` of a
    /// boundary edge (conservative: `false` means [`nearest`](Self::nearest) finds nothing
    /// within `radius` from anywhere in the triangle), so that queries can skip the interior.
    pub(crate) fn near_triangles(&self, mesh: &TriMesh, radius: f32) -> Vec<bool> {
        let cell = self.grid.cell();
        (0..mesh.triangle_count() as u32)
            .into_par_iter()
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                let centre = (a + b + c) / 3.0;
                let extent = centre
                    .distance(a)
                    .max(centre.distance(b))
                    .max(centre.distance(c));
                let reach = radius + self.slack + extent;
                // A search this wide would visit too many cells: assume the worst.
                if reach.is_nan() || reach > 4.0 * cell {
                    return true;
                }
                self.grid.any_candidate_at(centre, reach, |_, s| {
                    s.distance_squared(centre) <= reach * reach
                })
            })
            .collect()
    }

    /// Nearest point within `radius` of `p` on a boundary edge of `sheet` whose triangle
    /// faces like `normal` (`accept_facing` of the two normals' cosine), if any. Ties go to
    /// the lower edge index, so the result does not depend on visiting order.
    pub(crate) fn nearest(
        &self,
        p: Vec3,
        radius: f32,
        sheet: u32,
        accept_facing: impl Fn(f32) -> bool,
        normal: Vec3,
    ) -> Option<WallHit> {
        let mut best: Option<(f32, u32, Vec3)> = None;
        self.grid.for_each_candidate(p, radius + self.slack, |s| {
            let w = self.sample_wall[s as usize];
            let wall = &self.walls[w as usize];
            if wall.sheet != sheet || !accept_facing(wall.normal.dot(normal)) {
                return;
            }
            let c = closest_on_segment(p, wall.a, wall.b);
            let d = c.distance_squared(p);
            if d < radius * radius && best.is_none_or(|(bd, bw, _)| d < bd || (d == bd && w < bw)) {
                best = Some((d, w, c));
            }
        });
        best.map(|(_, w, point)| {
            let wall = &self.walls[w as usize];
            WallHit {
                point,
                out: wall.out,
            }
        })
    }
}

/// Boundary edges closer than this fraction of the spacing to an opposite one form a slit.
const SLIT: f32 = 1e-3;

/// `walls` without the slits: boundary edges lying on other boundary edges whose outward
/// directions oppose theirs (a T-junction, whose long edge runs along the two halves of the
/// split one, or an unwelded seam). The surface goes on across a slit, so nothing should
/// push points off it; and every point beside one would otherwise be pushed back and forth
/// by the walls on both sides, the relaxation never settling. An edge counts as a slit where
/// its ends and middle all lie on such edges. Meshes without slits keep all their walls.
fn without_slits(walls: Vec<Wall>, spacing: f32) -> Vec<Wall> {
    if walls.is_empty() {
        return walls;
    }
    let eps = SLIT * spacing;
    // Edges by the cells their bounding boxes touch (cells of a spacing, or larger for the
    // long edges of a coarse mesh).
    let longest = walls
        .iter()
        .map(|w| w.a.distance(w.b))
        .fold(0.0f32, f32::max);
    let cell = spacing.max(longest).max(f32::MIN_POSITIVE);
    let key = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut grid: std::collections::HashMap<glam::IVec3, Vec<u32>> =
        std::collections::HashMap::new();
    for (w, wall) in walls.iter().enumerate() {
        let (lo, hi) = (key(wall.a.min(wall.b) - eps), key(wall.a.max(wall.b) + eps));
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    grid.entry(glam::IVec3::new(x, y, z))
                        .or_default()
                        .push(w as u32);
                }
            }
        }
    }
    let on_opposite = |w: usize, p: Vec3| {
        grid.get(&key(p)).is_some_and(|list| {
            list.iter().any(|&o| {
                let other = &walls[o as usize];
                o as usize != w
                    && other.out.dot(walls[w].out) < -0.9
                    && closest_on_segment(p, other.a, other.b).distance(p) <= eps
            })
        })
    };
    let slit: Vec<bool> = (0..walls.len())
        .map(|w| {
            let wall = &walls[w];
            [wall.a, wall.a.lerp(wall.b, 0.5), wall.b]
                .into_iter()
                .all(|p| on_opposite(w, p))
        })
        .collect();
    if !slit.contains(&true) {
        return walls;
    }
    walls
        .into_iter()
        .zip(slit)
        .filter_map(|(w, s)| (!s).then_some(w))
        .collect()
}

/// Stops along the polyline `segments` (consecutive, `end == next start`), each `step(x)` in a
/// straight line from the previous one, starting at the first vertex: `(segment, parameter,
/// position)`. A stop is only made where the whole step fits before the polyline ends.
fn chord_walk(segments: &[(Vec3, Vec3)], step: impl Fn(Vec3) -> f32) -> Vec<(usize, f32, Vec3)> {
    let mut stops = vec![(0, 0.0, segments[0].0)];
    let (mut seg, mut t, mut from) = (0usize, 0.0f32, segments[0].0);
    let mut radius = step(from);
    while seg < segments.len() {
        let (a, b) = segments[seg];
        // Leaves the sphere of `radius` around `from` on this segment beyond `t`?
        let ab = b - a;
        let len2 = ab.length_squared();
        if b.distance_squared(from) < radius * radius || len2 == 0.0 {
            seg += 1;
            t = 0.0;
            continue;
        }
        // |a + u·ab − from|² = radius², larger root (the exit), not before t.
        let af = a - from;
        let (qb, qc) = (
            af.dot(ab) / len2,
            (af.length_squared() - radius * radius) / len2,
        );
        let u = (-qb + (qb * qb - qc).max(0.0).sqrt()).clamp(t, 1.0);
        let q = a + ab * u;
        if u <= t || q == from {
            // No progress (a step below the precision of coordinates far from the origin):
            // on to the next segment, so that the walk always ends.
            seg += 1;
            t = 0.0;
            continue;
        }
        stops.push((seg, u, q));
        (t, from) = (u, q);
        radius = step(from);
    }
    stops
}

/// Closest point to `p` on the segment `a..b`.
#[inline]
fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return a;
    }
    let s = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    a + ab * s
}

/// Distance between rim points as a fraction of the spacing: the typical nearest-neighbour
/// distance of relaxed points (about 0.9 of the hexagonal spacing, which assumes a perfect
/// packing), so that the rim row is as dense as the rows behind it.
const RIM_STEP: f32 = 0.9;

/// Points placed evenly along the boundary loops of `mesh`, [`RIM_STEP`]`·local(x)` apart in
/// straight lines at position `x`, for every loop of a component `component_wanted` accepts.
/// Loops shorter than three spacings are left to the free points. Deterministic: loops
/// start at their lowest-index edge.
///
/// A row of points on the rim covers it (the farthest rim point is half a spacing from one)
/// and keeps the free points' rows parallel to it, which relaxation alone does not achieve:
/// it presses points against a rim unevenly, leaving close pairs and gaps.
pub(crate) fn rim_points(
    mesh: &TriMesh,
    local: impl Fn(Vec3) -> f32,
    component_wanted: impl Fn(u32) -> bool,
) -> Vec<SurfacePoint> {
    use std::collections::HashMap;

    let tris = mesh.triangles();
    // Edges with exactly one triangle, oriented as in it: (triangle, corner opposite).
    let edges = mesh.rim_edges();
    let ends = |&(t, e): &(u32, u8)| {
        let tri = tris[t as usize];
        (tri[(e as usize + 1) % 3], tri[(e as usize + 2) % 3])
    };
    let mut outgoing: HashMap<u32, Vec<usize>> = HashMap::new();
    for (k, edge) in edges.iter().enumerate() {
        outgoing.entry(ends(edge).0).or_default().push(k);
    }
    let mut used = vec![false; edges.len()];
    let mut points = Vec::new();
    for start in 0..edges.len() {
        if used[start] {
            continue;
        }
        // Follow the chain while the way on is unique (pinched rims split into chains).
        let mut chain = vec![start];
        used[start] = true;
        loop {
            let (_, end) = ends(&edges[*chain.last().expect("non-empty")]);
            match outgoing.get(&end).map(Vec::as_slice) {
                Some(&[next]) if !used[next] => {
                    used[next] = true;
                    chain.push(next);
                }
                _ => break,
            }
        }
        let t0 = edges[start].0;
        if !component_wanted(mesh.components()[t0 as usize]) {
            continue;
        }
        let segments: Vec<(Vec3, Vec3)> = chain
            .iter()
            .map(|&k| {
                let (a, b) = ends(&edges[k]);
                (mesh.positions()[a as usize], mesh.positions()[b as usize])
            })
            .collect();
        let closed = ends(&edges[start]).0 == ends(&edges[*chain.last().expect("non-empty")]).1;
        let length: f32 = segments.iter().map(|(a, b)| a.distance(*b)).sum();
        if length.is_nan() || length < 3.0 * local(segments[0].0) {
            continue;
        }
        // Points a chord (not an arc) apart: scanned rims zigzag, and arc steps would put
        // points closer than the spacing across the zigzags. A closed loop takes the scale
        // whose last gap, back to the first point, comes closest to one step.
        let place = |scale: f32| chord_walk(&segments, |x| RIM_STEP * scale * local(x));
        let stops = if closed {
            (0..=40)
                .map(|k| 0.95 + 0.17 * k as f32 / 40.0)
                .map(|scale| {
                    let stops = place(scale);
                    let first = stops.first().map_or(segments[0].0, |s| s.2);
                    let last = stops.last().map_or(first, |s| s.2);
                    let step = RIM_STEP * scale * local(last);
                    ((last.distance(first) - step).abs() / step, stops)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, mut stops)| {
                    // A short loop may not close well at any scale: rather a wider last gap
                    // than two fixed points too close, which nothing could part.
                    if let (Some(first), Some(last)) = (stops.first(), stops.last())
                        && stops.len() > 1
                        && first.2.distance(last.2) < 0.8 * RIM_STEP * local(last.2)
                    {
                        stops.pop();
                    }
                    stops
                })
                .unwrap_or_default()
        } else {
            place(1.0)
        };
        for (seg, s, _) in stops {
            let (t, e) = edges[chain[seg]];
            let mut bary = [0.0; 3];
            bary[(e as usize + 1) % 3] = 1.0 - s;
            bary[(e as usize + 2) % 3] = s;
            points.push(SurfacePoint { triangle: t, bary });
        }
    }
    without_doubles(mesh, points, local)
}

/// `points` without those closer than half a step to an earlier one: chains that meet at a
/// pinch vertex, or where the winding of the triangles flips, both start (or end) there.
fn without_doubles(
    mesh: &TriMesh,
    points: Vec<SurfacePoint>,
    local: impl Fn(Vec3) -> f32,
) -> Vec<SurfacePoint> {
    let pos: Vec<Vec3> = points
        .iter()
        .map(|p| position(mesh, p.triangle, p.bary))
        .collect();
    let reach: Vec<f32> = pos.iter().map(|&p| 0.5 * RIM_STEP * local(p)).collect();
    let Some(cell) = reach.iter().copied().reduce(f32::max).filter(|&c| c > 0.0) else {
        return points;
    };
    let grid = PointGrid::new(&pos, cell);
    let mut kept = vec![true; points.len()];
    for i in 0..points.len() {
        let mut double = false;
        grid.for_each_candidate(pos[i], reach[i], |j| {
            let j = j as usize;
            double |= j < i && kept[j] && pos[j].distance(pos[i]) < reach[i];
        });
        kept[i] = !double;
    }
    points
        .into_iter()
        .zip(kept)
        .filter_map(|(p, k)| k.then_some(p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::test_shapes;

    #[test]
    fn a_flat_grid_has_walls_on_its_rim_pointing_out() {
        let mesh = test_shapes::flat_grid(1.0, 8).weld().unwrap();
        let walls = Walls::new(&mesh, 0.1).expect("an open grid has a boundary");
        let (lo, hi) = mesh.bounding_box();
        let centre = (lo + hi) * 0.5;
        for w in &walls.walls {
            let mid = (w.a + w.b) * 0.5;
            assert!(
                w.out.dot(mid - centre) > 0.0,
                "outward direction points out"
            );
        }
        let n = mesh.normals()[0];
        let near_rim = lo + Vec3::new(0.05, 0.5 * (hi.y - lo.y), 0.0);
        let hit = walls
            .nearest(near_rim, 0.2, 0, |c| c > 0.0, n)
            .expect("rim within reach");
        assert!((hit.point.x - lo.x).abs() < 1e-6);
        assert!((hit.out - Vec3::NEG_X).length() < 1e-6);
        assert!(walls.nearest(centre, 0.2, 0, |c| c > 0.0, n).is_none());
    }

    #[test]
    fn rim_points_line_a_square_a_chord_step_apart() {
        let mesh = test_shapes::flat_grid(1.0, 10).weld().unwrap();
        let spacing = 0.05;
        let points = rim_points(&mesh, |_| spacing, |_| true);
        // Perimeter 4 over steps of 0.9 spacing.
        let expected = 4.0 / (RIM_STEP * spacing);
        assert!((points.len() as f32 - expected).abs() <= 0.1 * expected);
        let pos: Vec<Vec3> = points.iter().map(|p| p.position(&mesh).unwrap()).collect();
        for &p in &pos {
            let to_rim = (0.5 - p.x.abs()).min(0.5 - p.y.abs());
            assert!(to_rim.abs() < 1e-5, "{p} lies on the rim");
        }
        // Every point's nearest neighbour is about one step away, none closer.
        for (i, &p) in pos.iter().enumerate() {
            let nearest = pos
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| p.distance(*q))
                .fold(f32::INFINITY, f32::min);
            assert!(nearest > 0.75 * RIM_STEP * spacing, "{p}: {nearest}");
            assert!(nearest < 1.2 * RIM_STEP * spacing, "{p}: {nearest}");
        }
    }

    #[test]
    fn rims_that_meet_at_a_vertex_put_one_point_there() {
        // Two unit squares folded along a shared edge, wound oppositely: the rim splits into
        // two chains that both start at (1, 0, 0) and both end at the origin.
        let positions = [
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 0.0, 1.0),
        ];
        let triangles = [[0, 1, 2], [0, 2, 3], [0, 1, 5], [0, 5, 4]];
        let mesh = TriMesh::new(&positions, &triangles).unwrap();
        let spacing = 0.15;
        let pos: Vec<Vec3> = rim_points(&mesh, |_| spacing, |_| true)
            .iter()
            .map(|p| p.position(&mesh).unwrap())
            .collect();
        assert!(pos.len() > 20);
        for (i, p) in pos.iter().enumerate() {
            for q in &pos[..i] {
                assert!(p.distance(*q) > 0.5 * RIM_STEP * spacing, "{p} and {q}");
            }
        }
    }

    #[test]
    fn a_closed_mesh_has_no_walls() {
        let mesh = test_shapes::icosphere(1.0, 2).weld().unwrap();
        assert!(Walls::new(&mesh, 0.1).is_none());
    }
}
