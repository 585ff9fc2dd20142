//! Layout quality figures, computed from the final (f32) output.

use glam::{DVec2, DVec3, Vec2, Vec3};

/// Quality of a layout; see the crate documentation for the definitions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// Fraction of `[0,1]^2` covered by triangles (sum of UV areas; charts do not overlap).
    pub utilisation: f64,
    /// Mean area stretch, >= 1.
    pub stretch: f64,
    /// Sander et al.'s L2 stretch, normalised so that 1 is ideal.
    pub l2_stretch: f64,
}

/// Measures a layout. `positions` are the input positions, `vertex_source` maps each UV
/// vertex to one of them. Triangles with zero area in 3D or in UV (degenerate triangles the
/// atlas collapsed to a point) are ignored.
pub fn measure(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    uvs: &[Vec2],
    vertex_source: &[u32],
) -> Metrics {
    let mut rows = Vec::with_capacity(triangles.len());
    let (mut t3, mut tu) = (0.0, 0.0);
    for tri in triangles {
        let p = tri.map(|v| positions[vertex_source[v as usize] as usize].as_dvec3());
        let q = tri.map(|v| uvs[v as usize].as_dvec2());
        let a3 = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
        let au = 0.5 * ((q[1] - q[0]).perp_dot(q[2] - q[0])).abs();
        tu += au;
        if a3 > 0.0 && au > 0.0 {
            t3 += a3;
            rows.push((p, q, a3, au));
        }
    }
    if rows.is_empty() {
        return Metrics {
            utilisation: tu,
            stretch: 1.0,
            l2_stretch: 1.0,
        };
    }
    let tu_used: f64 = rows.iter().map(|r| r.3).sum();
    let (mut s, mut l2) = (0.0, 0.0);
    for (p, q, a3, au) in &rows {
        let a = (au / tu_used) / (a3 / t3);
        s += a3 * a.max(1.0 / a);
        l2 += a3 * l2_term(p, q, *au);
    }
    Metrics {
        utilisation: tu,
        stretch: s / t3,
        l2_stretch: (l2 / t3).sqrt() * (tu_used / t3).sqrt(),
    }
}

/// (Gamma^2 + gamma^2) / 2 of the map from UV to 3D (Sander et al. 2001).
fn l2_term(p: &[DVec3; 3], q: &[DVec2; 3], au: f64) -> f64 {
    let (s, t) = (q.map(|v| v.x), q.map(|v| v.y));
    let ss = (p[0] * (t[1] - t[2]) + p[1] * (t[2] - t[0]) + p[2] * (t[0] - t[1])) / (2.0 * au);
    let st = (p[0] * (s[2] - s[1]) + p[1] * (s[0] - s[2]) + p[2] * (s[1] - s[0])) / (2.0 * au);
    0.5 * (ss.length_squared() + st.length_squared())
}
