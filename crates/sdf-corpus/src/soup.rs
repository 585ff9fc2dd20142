//! `Soup`: raw positions and triangles, as a loader returns them, and clean shapes.

use glam::Vec3;
use std::f32::consts::TAU;

/// A raw triangle soup: positions and triangles indexing them (nothing welded or checked).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Soup {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

impl Soup {
    /// Appends `other` (its indices shifted past this soup's vertices).
    pub fn append(&mut self, other: &Soup) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
    }

    /// The soup with `f` applied to every position.
    pub fn mapped(mut self, f: impl Fn(Vec3) -> Vec3) -> Soup {
        for p in &mut self.positions {
            *p = f(*p);
        }
        self
    }

    /// Corner positions of triangle `t`.
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|v| self.positions[v as usize])
    }

    /// Total area of the triangles.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * (b - a).cross(c - a).length() as f64
            })
            .sum()
    }

    /// Smallest and largest corner of the bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
    }

    /// The same surface with vertices of equal position merged (exact bits, `-0.0` as `0.0`)
    /// and triangles with a repeated corner dropped: what a loader's split seams look like
    /// once welded, so that the topology figures of [`crate::metrics`] are the surface's.
    pub fn welded(&self) -> Soup {
        let mut index = std::collections::HashMap::new();
        let mut out = Soup::default();
        let map: Vec<u32> = self
            .positions
            .iter()
            .map(|p| {
                let key = p.to_array().map(|x| if x == 0.0 { 0 } else { x.to_bits() });
                *index.entry(key).or_insert_with(|| {
                    out.positions.push(*p);
                    out.positions.len() as u32 - 1
                })
            })
            .collect();
        for t in &self.triangles {
            let w = t.map(|v| map[v as usize]);
            if w[0] != w[1] && w[1] != w[2] && w[0] != w[2] {
                out.triangles.push(w);
            }
        }
        out
    }
}

/// Icosphere of `radius`: an icosahedron subdivided `subdivisions` times (shared vertices,
/// closed, genus 0, outward winding).
pub fn icosphere(radius: f32, subdivisions: u32) -> Soup {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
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
    .iter()
    .map(|&p| Vec3::from_array(p).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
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
    for _ in 0..subdivisions.min(9) {
        let mut mid = std::collections::HashMap::new();
        let mut split = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let p = (positions[a as usize] + positions[b as usize]).normalize();
                positions.push(p);
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for &[a, b, c] in &triangles {
            let ab = split(a, b, &mut positions);
            let bc = split(b, c, &mut positions);
            let ca = split(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    Soup {
        positions: positions.into_iter().map(|p| p * radius).collect(),
        triangles,
    }
}

/// Torus around the z axis (tube centre radius `major`, tube radius `minor`) with shared
/// vertices: closed, genus 1, outward winding.
pub fn torus(major: f32, minor: f32, segments: u32, sides: u32) -> Soup {
    let (n, m) = (segments.max(3), sides.max(3));
    let mut s = Soup::default();
    for i in 0..n {
        for j in 0..m {
            let (su, cu) = (i as f32 / n as f32 * TAU).sin_cos();
            let (sv, cv) = (j as f32 / m as f32 * TAU).sin_cos();
            let r = major + minor * cv;
            s.positions.push(Vec3::new(r * cu, r * su, minor * sv));
        }
    }
    let idx = |i: u32, j: u32| (i % n) * m + (j % m);
    for i in 0..n {
        for j in 0..m {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            s.triangles.push([a, b, c]);
            s.triangles.push([a, c, d]);
        }
    }
    s
}

/// Open square `width × width` in the plane `z = 0`, centred at the origin, `cells × cells`
/// squares of two triangles.
pub fn sheet(width: f32, cells: u32) -> Soup {
    let n = cells.max(1);
    let mut s = Soup::default();
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
            s.positions
                .push(Vec3::new((u - 0.5) * width, (v - 0.5) * width, 0.0));
        }
    }
    let idx = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            s.triangles.push([a, b, c]);
            s.triangles.push([a, c, d]);
        }
    }
    s
}

/// Closed box `size` (full extents), every face split into `cells × cells` squares, shared
/// vertices, outward winding.
pub fn cuboid(size: Vec3, cells: u32) -> Soup {
    // A unit cube's faces from an icosphere-free construction: six sheets bent into place.
    let n = cells.max(1);
    let h = 0.5 * size;
    let mut s = Soup::default();
    // (origin, u axis, v axis) with u × v outward.
    let faces = [
        (Vec3::new(-1.0, -1.0, 1.0), Vec3::X, Vec3::Y),
        (Vec3::new(-1.0, 1.0, -1.0), Vec3::X, -Vec3::Y),
        (Vec3::new(1.0, -1.0, -1.0), Vec3::Y, Vec3::Z),
        (Vec3::new(-1.0, 1.0, -1.0), -Vec3::Y, Vec3::Z),
        (Vec3::new(-1.0, 1.0, -1.0), Vec3::Z, Vec3::X),
        (Vec3::new(-1.0, -1.0, -1.0), Vec3::X, Vec3::Z),
    ];
    for (o, u, v) in faces {
        let base = s.positions.len() as u32;
        for j in 0..=n {
            for i in 0..=n {
                let (a, b) = (2.0 * i as f32 / n as f32, 2.0 * j as f32 / n as f32);
                s.positions.push((o + u * a + v * b) * h);
            }
        }
        let idx = |i: u32, j: u32| base + j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
                s.triangles.push([a, b, c]);
                s.triangles.push([a, c, d]);
            }
        }
    }
    // The faces' shared edges: weld by position (the lattice values are exact multiples).
    s.welded()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn euler(s: &Soup) -> i64 {
        let mut edges: Vec<(u32, u32)> = s
            .triangles
            .iter()
            .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        s.positions.len() as i64 - edges.len() as i64 + s.triangles.len() as i64
    }

    #[test]
    fn clean_shapes_have_their_topology() {
        assert_eq!(euler(&icosphere(1.0, 3)), 2);
        assert_eq!(euler(&torus(1.0, 0.3, 24, 12)), 0);
        assert_eq!(euler(&cuboid(Vec3::new(1.0, 2.0, 0.1), 4)), 2);
        assert!((icosphere(1.0, 5).area() - 4.0 * std::f64::consts::PI).abs() < 0.01);
    }
}
