//! Tangent frames for normal maps, glTF's way: MikkTSpace tangents where a file has none
//! (the glTF spec asks for exactly that), and the two directions between a height slope
//! and a tangent-space normal, which the bake (writing) and the viewer (reading) share.

use glam::{Vec2, Vec3};

/// Per-vertex MikkTSpace tangents `[x, y, z, w]` (`w`: bitangent sign) for triangles with
/// `positions`, unit `normals` and `uvs` in glTF's orientation (v down). The tangent follows
/// +u and the bitangent `w·(N × T)` follows −v (up the image), as glTF's normal maps expect
/// (the UVs are flipped to OpenGL's v-up for MikkTSpace, as glTF tools do). Where MikkTSpace
/// fails (degenerate input) any unit vector perpendicular to the normal is used.
pub fn tangents(
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
) -> Vec<[f32; 4]> {
    struct Geometry<'a> {
        positions: &'a [Vec3],
        normals: &'a [Vec3],
        uvs: &'a [Vec2],
        triangles: &'a [[u32; 3]],
        out: Vec<[f32; 4]>,
        set: Vec<bool>,
    }
    impl mikktspace::Geometry for Geometry<'_> {
        fn num_faces(&self) -> usize {
            self.triangles.len()
        }
        fn num_vertices_of_face(&self, _: usize) -> usize {
            3
        }
        fn position(&self, f: usize, v: usize) -> [f32; 3] {
            self.positions[self.triangles[f][v] as usize].to_array()
        }
        fn normal(&self, f: usize, v: usize) -> [f32; 3] {
            self.normals[self.triangles[f][v] as usize].to_array()
        }
        fn tex_coord(&self, f: usize, v: usize) -> [f32; 2] {
            let t = self.uvs[self.triangles[f][v] as usize];
            [t.x, 1.0 - t.y]
        }
        fn set_tangent_encoded(&mut self, tangent: [f32; 4], f: usize, v: usize) {
            let i = self.triangles[f][v] as usize;
            // The first face's value: an indexed vertex has one tangent.
            if !self.set[i] {
                self.out[i] = tangent;
                self.set[i] = true;
            }
        }
    }
    let mut g = Geometry {
        positions,
        normals,
        uvs,
        triangles,
        out: vec![[0.0; 4]; positions.len()],
        set: vec![false; positions.len()],
    };
    mikktspace::generate_tangents(&mut g);
    g.out
        .into_iter()
        .zip(normals)
        .map(|(t, &n)| {
            let v = Vec3::new(t[0], t[1], t[2]);
            let v = (v - n * v.dot(n)).normalize_or_zero();
            if v.is_finite() && v != Vec3::ZERO {
                let w = if t[3] < 0.0 { -1.0 } else { 1.0 };
                [v.x, v.y, v.z, w]
            } else {
                let any = n.any_orthonormal_vector();
                [any.x, any.y, any.z, 1.0]
            }
        })
        .collect()
}

/// The tangent-space normal of a height field with surface gradient `slope` (depth ×
/// gradient of the height, a vector in the tangent plane) in the frame of unit normal `n`
/// and tangent `t` (`w` the bitangent sign): `normalize(−slope·T, −slope·B, 1)`, with `T`
/// made perpendicular to `n` and `B = w·(n × T)`.
pub fn tangent_space_normal(slope: Vec3, n: Vec3, t: Vec3, w: f32) -> Vec3 {
    let n = n.normalize_or_zero();
    let (t, b) = frame(n, t, w);
    let s = slope - n * slope.dot(n);
    Vec3::new(-s.dot(t), -s.dot(b), 1.0).normalize()
}

/// The world-space normal of a height field with surface gradient `slope` on a surface of
/// unit normal `n`: `n` minus the slope's tangential part, normalised (`n` where that is
/// degenerate). What [`perturbed_normal`] gives back from [`tangent_space_normal`]'s
/// encoding, without the texture in between.
pub fn tilted_normal(n: Vec3, slope: Vec3) -> Vec3 {
    let v = (n - (slope - n * slope.dot(n))).normalize_or_zero();
    if v == Vec3::ZERO || !v.is_finite() {
        n
    } else {
        v
    }
}

/// The tangent made perpendicular to unit `n` (any perpendicular where `t` is degenerate)
/// and the bitangent `w·(n × t)`.
fn frame(n: Vec3, t: Vec3, w: f32) -> (Vec3, Vec3) {
    let mut t = (t - n * t.dot(n)).normalize_or_zero();
    if t == Vec3::ZERO || !t.is_finite() {
        t = n.any_orthonormal_vector();
    }
    (t, n.cross(t) * w)
}

/// The world-space shading normal for tangent-space normal `m` (decoded from the texture,
/// in `[−1, 1]³`, `scale` applied to x and y as glTF's `normalTexture.scale` says) in the
/// frame of unit normal `n` and tangent `t` (`w` the bitangent sign); `n` itself where the
/// result is degenerate. The inverse of [`tangent_space_normal`].
pub fn perturbed_normal(m: Vec3, scale: f32, n: Vec3, t: Vec3, w: f32) -> Vec3 {
    let (t, b) = frame(n, t, w);
    let v = (t * (m.x * scale) + b * (m.y * scale) + n * m.z).normalize_or_zero();
    if v == Vec3::ZERO || !v.is_finite() {
        n
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_height_gives_the_up_normal_and_slopes_tilt_it() {
        let (n, t) = (Vec3::Z, Vec3::X);
        assert_eq!(tangent_space_normal(Vec3::ZERO, n, t, 1.0), Vec3::Z);
        // Rising toward +T: the normal leans toward −T.
        let m = tangent_space_normal(Vec3::X * 0.5, n, t, 1.0);
        assert!(m.x < 0.0 && m.y.abs() < 1e-6 && (m.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn tangents_follow_u_and_bitangents_up_the_image() {
        // A quad in the xy plane, u along +x, v (down the image) along −y.
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let uv = [
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let t = tangents(&p, &[Vec3::Z; 4], &uv, &tris);
        for t in t {
            assert!(
                (Vec3::new(t[0], t[1], t[2]) - Vec3::X).length() < 1e-5,
                "{t:?}"
            );
            // B = w (N × T) = w·Y: up the image is +y here.
            assert_eq!(t[3], 1.0);
        }
    }

    #[test]
    fn decoding_inverts_encoding() {
        let (n, t) = (Vec3::new(0.0, 0.6, 0.8), Vec3::X);
        let slope = Vec3::new(0.3, -0.2, 0.1);
        let m = tangent_space_normal(slope, n, t, -1.0);
        let world = perturbed_normal(m, 1.0, n, t, -1.0);
        // The perturbed normal is n minus the slope's tangential part, normalised.
        let expected = (n - (slope - n * slope.dot(n))).normalize();
        assert!((world - expected).length() < 1e-5, "{world} {expected}");
        assert!((tilted_normal(n, slope) - expected).length() < 1e-6);
    }
}
