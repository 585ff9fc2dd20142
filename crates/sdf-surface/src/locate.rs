//! Closest point on a mesh: which triangle, and where in it, a 3D point lies. This is how a
//! renderer's ray hit, given only as a position, finds its place on the textured surface.

use crate::mesh::TriMesh;
use glam::{IVec3, Vec3};

/// A uniform grid over a mesh's triangles for closest-point queries.
///
/// Each cell lists the triangles whose bounding box overlaps it, in increasing index, so
/// the answer (including ties, which go to the lowest triangle index) never depends on
/// threads or insertion order.
#[derive(Debug, Clone)]
pub struct TriangleLocator {
    origin: Vec3,
    cell: f32,
    dims: IVec3,
    starts: Vec<u32>,
    items: Vec<u32>,
}

/// Most cells along one axis: bounds memory on long thin models.
const MAX_DIM: i32 = 256;

impl TriangleLocator {
    /// Builds the grid over `mesh`'s triangles.
    pub fn new(mesh: &TriMesh) -> TriangleLocator {
        let (lo, hi) = mesh.bounding_box();
        let extent = (hi - lo).max(Vec3::splat(1e-12));
        let n = mesh.triangle_count().max(1) as f32;
        // About two triangles per occupied cell on a surface: cell ≈ 1.5 × mean edge.
        let mean_edge = (2.0 * mesh.total_area() as f32 / n).sqrt().max(1e-12);
        let cell = (1.5 * mean_edge).max(extent.max_element() / MAX_DIM as f32);
        let dims = ((extent / cell).floor().as_ivec3() + IVec3::ONE).min(IVec3::splat(MAX_DIM));
        let cells = (dims.x * dims.y * dims.z) as usize;
        let index = |c: IVec3| ((c.z * dims.y + c.y) * dims.x + c.x) as usize;
        let cell_of = |p: Vec3| {
            ((p - lo) / cell)
                .floor()
                .as_ivec3()
                .clamp(IVec3::ZERO, dims - 1)
        };
        let range = |t: u32| {
            let [a, b, c] = mesh.corners(t);
            (cell_of(a.min(b).min(c)), cell_of(a.max(b).max(c)))
        };
        let mut counts = vec![0u32; cells + 1];
        for t in 0..mesh.triangle_count() as u32 {
            let (c0, c1) = range(t);
            for z in c0.z..=c1.z {
                for y in c0.y..=c1.y {
                    for x in c0.x..=c1.x {
                        counts[index(IVec3::new(x, y, z)) + 1] += 1;
                    }
                }
            }
        }
        for i in 0..cells {
            counts[i + 1] += counts[i];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let mut items = vec![0u32; starts[cells] as usize];
        for t in 0..mesh.triangle_count() as u32 {
            let (c0, c1) = range(t);
            for z in c0.z..=c1.z {
                for y in c0.y..=c1.y {
                    for x in c0.x..=c1.x {
                        let i = index(IVec3::new(x, y, z));
                        items[fill[i] as usize] = t;
                        fill[i] += 1;
                    }
                }
            }
        }
        TriangleLocator {
            origin: lo,
            cell,
            dims,
            starts,
            items,
        }
    }

    /// The triangle of `mesh` closest to `p` and the barycentric coordinates of the closest
    /// point in it, or `None` if `p` is not finite. `mesh` must be the mesh the locator was
    /// built from.
    pub fn closest(&self, mesh: &TriMesh, p: Vec3) -> Option<(u32, [f32; 3])> {
        self.closest_among(mesh, p, |_| true)
    }

    /// [`TriangleLocator::closest`] among the triangles `accept` takes (one manifold patch,
    /// say); `None` also when it takes none.
    pub(crate) fn closest_among(
        &self,
        mesh: &TriMesh,
        p: Vec3,
        accept: impl Fn(u32) -> bool,
    ) -> Option<(u32, [f32; 3])> {
        if !p.is_finite() || self.items.is_empty() {
            return None;
        }
        let rel = (p - self.origin) / self.cell;
        let home = rel.floor().as_ivec3().clamp(IVec3::ZERO, self.dims - 1);
        // Every cell is at least this far: p's distance to the grid box.
        let outside = (rel - rel.clamp(Vec3::ZERO, self.dims.as_vec3())).length() * self.cell;
        let mut best: Option<(f32, u32, [f32; 3])> = None;
        let max_ring = self.dims.max_element();
        for ring in 0..=max_ring {
            // Cells not yet visited are `ring` or more cells from home: `(ring - 1) × cell` away.
            if let Some((d2, _, _)) = best
                && d2.sqrt() <= outside.max((ring - 1).max(0) as f32 * self.cell)
            {
                break;
            }
            self.visit_shell(home, ring, |t| {
                if !accept(t) {
                    return;
                }
                let [a, b, c] = mesh.corners(t);
                let (q, bary) = closest_on_triangle(p, a, b, c);
                let d2 = (q - p).length_squared();
                let better = match best {
                    None => true,
                    Some((bd, bt, _)) => d2 < bd || (d2 == bd && t < bt),
                };
                if better {
                    best = Some((d2, t, bary));
                }
            });
        }
        best.map(|(_, t, bary)| (t, bary))
    }

    /// Whether some triangle `accept` takes comes within `radius` of `p` (distance to its
    /// closest point, as [`TriangleLocator::closest_among`] measures it). Only the cells
    /// the ball overlaps are read, and the search stops at the first such triangle: a
    /// threshold test is far cheaper than the closest point when the surface is near.
    pub(crate) fn within(
        &self,
        mesh: &TriMesh,
        p: Vec3,
        radius: f32,
        accept: impl Fn(u32) -> bool,
    ) -> bool {
        if !p.is_finite() || radius.is_nan() || radius < 0.0 || self.items.is_empty() {
            return false;
        }
        let r2 = radius * radius;
        let cell_of = |q: Vec3| ((q - self.origin) / self.cell).floor().as_ivec3();
        let lo = cell_of(p - radius).max(IVec3::ZERO);
        let hi = cell_of(p + radius).min(self.dims - 1);
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    let i = ((z * self.dims.y + y) * self.dims.x + x) as usize;
                    for &t in &self.items[self.starts[i] as usize..self.starts[i + 1] as usize] {
                        if !accept(t) {
                            continue;
                        }
                        let [a, b, c] = mesh.corners(t);
                        let (q, _) = closest_on_triangle(p, a, b, c);
                        if (q - p).length_squared() <= r2 {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// Calls `f` for each triangle listed in the cells at Chebyshev distance `ring` from `home`.
    fn visit_shell(&self, home: IVec3, ring: i32, mut f: impl FnMut(u32)) {
        let lo = (home - ring).max(IVec3::ZERO);
        let hi = (home + ring).min(self.dims - 1);
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                let on_face = (z - home.z).abs() == ring || (y - home.y).abs() == ring;
                let mut cell = |x: i32| {
                    let i = ((z * self.dims.y + y) * self.dims.x + x) as usize;
                    for &t in &self.items[self.starts[i] as usize..self.starts[i + 1] as usize] {
                        f(t);
                    }
                };
                if on_face {
                    (lo.x..=hi.x).for_each(&mut cell);
                } else {
                    // Inside the shell's z and y range only the two x ends belong to it.
                    if home.x - ring >= 0 {
                        cell(home.x - ring);
                    }
                    if ring > 0 && home.x + ring < self.dims.x {
                        cell(home.x + ring);
                    }
                }
            }
        }
    }
}

/// Closest point to `p` on triangle `abc` and its barycentric coordinates (Ericson,
/// *Real-Time Collision Detection*, §5.1.5).
pub(crate) fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, [f32; 3]) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes;

    fn brute(mesh: &TriMesh, p: Vec3) -> f32 {
        (0..mesh.triangle_count() as u32)
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                (closest_on_triangle(p, a, b, c).0 - p).length()
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn matches_brute_force_near_and_far() {
        let mesh = test_shapes::torus(1.0, 0.3, 40, 16).weld().unwrap();
        let locator = TriangleLocator::new(&mesh);
        let mut s = 12345u32;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s as f32 / u32::MAX as f32 * 2.0 - 1.0
        };
        for i in 0..300 {
            let scale = if i < 200 { 1.5 } else { 6.0 };
            let p = Vec3::new(rnd(), rnd(), rnd()) * scale;
            let (t, bary) = locator.closest(&mesh, p).unwrap();
            let [a, b, c] = mesh.corners(t);
            let q = a * bary[0] + b * bary[1] + c * bary[2];
            let d = (q - p).length();
            assert!((d - brute(&mesh, p)).abs() < 1e-5, "point {p}: {d}");
        }
    }

    #[test]
    fn points_on_the_surface_find_their_own_triangle() {
        let mesh = test_shapes::icosphere(2.0, 3).weld().unwrap();
        let locator = TriangleLocator::new(&mesh);
        for t in (0..mesh.triangle_count() as u32).step_by(7) {
            let bary = [0.2, 0.3, 0.5];
            let [a, b, c] = mesh.corners(t);
            let p = a * 0.2 + b * 0.3 + c * 0.5;
            let (found, got) = locator.closest(&mesh, p).unwrap();
            assert_eq!(found, t);
            for k in 0..3 {
                assert!((got[k] - bary[k]).abs() < 1e-4);
            }
        }
        assert!(locator.closest(&mesh, Vec3::NAN).is_none());
    }
}
