//! Tangent frames for normal maps, glTF's way: MikkTSpace tangents where a file has none
//! (the glTF spec asks for exactly that), and the two directions between a height slope
//! and a tangent-space normal, which the bake (writing) and the viewer (reading) share.

use glam::{Vec2, Vec3};
use rayon::prelude::*;
use sdf_core::DisjointSets;

/// Per-vertex MikkTSpace tangents `[x, y, z, w]` (`w`: bitangent sign) for triangles with
/// `positions`, unit `normals` and `uvs` in glTF's orientation (v down). The tangent follows
/// +u and the bitangent `w·(N × T)` follows −v (up the image), as glTF's normal maps expect
/// (the UVs are flipped to OpenGL's v-up for MikkTSpace, as glTF tools do). Where MikkTSpace
/// fails (degenerate input) any unit vector perpendicular to the normal is used.
///
/// MikkTSpace is serial, so it runs on [`parts`] of the mesh in parallel: triangles joined
/// by a shared vertex or by vertices MikkTSpace itself would merge (equal position, normal
/// and UV). Each run ends in a sentinel triangle (see [`mikktspace_serial`]), which makes a
/// vertex's tangent depend only on the triangles around it, so the parts (and the thread
/// count) do not change the result, and it equals one run over the whole mesh with the
/// sentinel. Without it, a whole-mesh run can differ at the few vertices of its last edge run
/// (none on the 1.1 M-triangle bunny's generated atlas, whose tangents are bit-identical).
pub fn tangents(
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
) -> Vec<[f32; 4]> {
    tangents_in_parts(positions, normals, uvs, triangles, PART_TRIANGLES)
}

/// [`tangents`] with parts of about `part_triangles` triangles.
fn tangents_in_parts(
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
    part_triangles: usize,
) -> Vec<[f32; 4]> {
    let parts = parts(positions, normals, uvs, triangles, part_triangles);
    let solved: Vec<(Vec<u32>, Vec<[f32; 4]>)> = parts
        .par_iter()
        .map(|part| {
            // The part's vertices in first-use order, its triangles renumbered to them.
            let mut local = foldhash::HashMap::<u32, u32>::default();
            let mut vertices = Vec::new();
            let tris: Vec<[u32; 3]> = part
                .iter()
                .map(|&t| {
                    triangles[t as usize].map(|v| {
                        *local.entry(v).or_insert_with(|| {
                            vertices.push(v);
                            vertices.len() as u32 - 1
                        })
                    })
                })
                .collect();
            fn pick<T: Copy>(a: &[T], vertices: &[u32]) -> Vec<T> {
                vertices.iter().map(|&v| a[v as usize]).collect()
            }
            let t = mikktspace_serial(
                &pick(positions, &vertices),
                &pick(normals, &vertices),
                &pick(uvs, &vertices),
                &tris,
            );
            (vertices, t)
        })
        .collect();
    let mut out = vec![[0.0; 4]; positions.len()];
    for (vertices, t) in solved {
        for (v, t) in vertices.into_iter().zip(t) {
            out[v as usize] = t;
        }
    }
    out.into_iter()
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

/// Triangles per part, about: enough that MikkTSpace's set-up is small beside its work.
const PART_TRIANGLES: usize = 1 << 14;

/// The triangles (ascending) of the mesh's parts for [`tangents`]: connected components
/// under shared vertices and MikkTSpace's own merge (bit-equal position, normal and flipped
/// UV, −0 equal to 0), in order of their first triangle, runs of small ones joined until a
/// part has `part_triangles`.
fn parts(
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
    part_triangles: usize,
) -> Vec<Vec<u32>> {
    let mut sets = DisjointSets::new(positions.len());
    for t in triangles {
        sets.join(t[0], t[1]);
        sets.join(t[0], t[2]);
    }
    let bits = |x: f32| if x == 0.0 { 0 } else { x.to_bits() };
    let mut first = foldhash::HashMap::<[u32; 8], u32>::default();
    for t in triangles {
        for &v in t {
            let (p, n, uv) = (positions[v as usize], normals[v as usize], uvs[v as usize]);
            let key = [p.x, p.y, p.z, n.x, n.y, n.z, uv.x, 1.0 - uv.y].map(bits);
            let other = *first.entry(key).or_insert(v);
            sets.join(v, other);
        }
    }
    // Components numbered by first triangle, then joined into parts.
    let mut component = vec![u32::MAX; positions.len()];
    let mut sizes = Vec::new();
    let of: Vec<u32> = triangles
        .iter()
        .map(|t| {
            let root = sets.find(t[0]) as usize;
            if component[root] == u32::MAX {
                component[root] = sizes.len() as u32;
                sizes.push(0usize);
            }
            sizes[component[root] as usize] += 1;
            component[root]
        })
        .collect();
    let mut part_of = Vec::with_capacity(sizes.len());
    let (mut part, mut filled) = (0u32, 0);
    for size in sizes {
        if filled >= part_triangles {
            (part, filled) = (part + 1, 0);
        }
        part_of.push(part);
        filled += size;
    }
    let mut parts = vec![Vec::new(); part_of.last().map_or(0, |&p| p as usize + 1)];
    for (t, &c) in of.iter().enumerate() {
        // Triangles with two equal corners are left out: they add nothing to their
        // vertices' tangents, and MikkTSpace gives each a search over the whole of its
        // input (quadratic where a mesh has many).
        let [p0, p1, p2] = triangles[t].map(|v| positions[v as usize]);
        if p0 != p1 && p1 != p2 && p0 != p2 {
            parts[part_of[c as usize] as usize].push(t as u32);
        }
    }
    parts.retain(|p| !p.is_empty());
    parts
}

/// One MikkTSpace run over the whole of its input; the raw tangents, `[0; 4]` for vertices
/// it did not reach.
///
/// A sentinel triangle of its own goes last. MikkTSpace sorts the edges by their first
/// vertex and then each run of equal first vertices by the second, but never sorts the last
/// run (`BuildNeighborsFast`, as in the reference C), so the last vertices' edges can miss
/// their neighbours and tangents there depend on what else is in the run. With the sentinel
/// last, the unsorted run holds only its edge: every real edge is matched, and a vertex's
/// tangent depends only on the triangles around it, whichever part it is solved in.
fn mikktspace_serial(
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
    // The sentinel's normal is not a unit vector, so none of its corners merges with a real
    // one (MikkTSpace merges corners equal in position, normal and UV).
    const SENTINEL: [(Vec3, Vec2); 3] = [
        (Vec3::ZERO, Vec2::ZERO),
        (Vec3::X, Vec2::X),
        (Vec3::Y, Vec2::Y),
    ];
    const SENTINEL_NORMAL: Vec3 = Vec3::new(0.0, 0.0, -7.0);
    impl Geometry<'_> {
        fn corner(&self, f: usize, v: usize) -> Option<usize> {
            self.triangles.get(f).map(|t| t[v] as usize)
        }
    }
    impl mikktspace::Geometry for Geometry<'_> {
        fn num_faces(&self) -> usize {
            self.triangles.len() + 1
        }
        fn num_vertices_of_face(&self, _: usize) -> usize {
            3
        }
        fn position(&self, f: usize, v: usize) -> [f32; 3] {
            self.corner(f, v)
                .map_or(SENTINEL[v].0, |i| self.positions[i])
                .to_array()
        }
        fn normal(&self, f: usize, v: usize) -> [f32; 3] {
            self.corner(f, v)
                .map_or(SENTINEL_NORMAL, |i| self.normals[i])
                .to_array()
        }
        fn tex_coord(&self, f: usize, v: usize) -> [f32; 2] {
            let t = self.corner(f, v).map_or(SENTINEL[v].1, |i| self.uvs[i]);
            [t.x, 1.0 - t.y]
        }
        fn set_tangent_encoded(&mut self, tangent: [f32; 4], f: usize, v: usize) {
            // The first face's value: an indexed vertex has one tangent.
            if let Some(i) = self.corner(f, v) {
                if !self.set[i] {
                    self.out[i] = tangent;
                    self.set[i] = true;
                }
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

    /// A bumpy sheet of `n`×`n` quads offset by `at`, its UVs cut into `charts` strips with
    /// their own vertices (seams), the last strip unwelded (every triangle its own corners,
    /// equal in value where they meet, which MikkTSpace merges).
    fn sheet(n: u32, charts: u32, at: Vec3, mesh: &mut Mesh) {
        let height = |x: f32, y: f32| 0.3 * (2.1 * x).sin() * (1.7 * y).cos();
        let grad = |x: f32, y: f32| {
            Vec3::new(
                -0.63 * (2.1 * x).cos() * (1.7 * y).cos(),
                0.51 * (2.1 * x).sin() * (1.7 * y).sin(),
                1.0,
            )
            .normalize()
        };
        let vertex = |i: u32, j: u32, chart: u32, mesh: &mut Mesh| {
            let (x, y) = (i as f32 / n as f32 * 3.0, j as f32 / n as f32 * 3.0);
            mesh.0.push(at + Vec3::new(x, y, height(x, y)));
            mesh.1.push(grad(x, y));
            mesh.2
                .push(Vec2::new(x / 3.0 + 0.1 * chart as f32, 1.0 - y / 3.0));
            mesh.0.len() as u32 - 1
        };
        let strip = n / charts;
        for c in 0..charts {
            let cols = c * strip..if c + 1 == charts { n } else { (c + 1) * strip };
            let unwelded = c + 1 == charts;
            let base = mesh.0.len() as u32;
            let width = cols.len() as u32 + 1;
            if !unwelded {
                for j in 0..=n {
                    for i in cols.start..=cols.end {
                        vertex(i, j, c, mesh);
                    }
                }
            }
            for j in 0..n {
                for i in cols.clone() {
                    let quad = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                    let corner = |k: usize, mesh: &mut Mesh| {
                        let (a, b) = quad[k];
                        if unwelded {
                            vertex(a, b, c, mesh)
                        } else {
                            base + b * width + (a - cols.start)
                        }
                    };
                    for t in [[0, 1, 2], [0, 2, 3]] {
                        let tri = t.map(|k| corner(k, mesh));
                        mesh.3.push(tri);
                    }
                }
            }
        }
    }
    type Mesh = (Vec<Vec3>, Vec<Vec3>, Vec<Vec2>, Vec<[u32; 3]>);

    /// `mesh`'s triangles in a scrambled order, corners rotated (a fixed LCG).
    fn scrambled(mut mesh: Mesh, seed: u64) -> Mesh {
        let mut state = seed;
        for i in (1..mesh.3.len()).rev() {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            mesh.3.swap(i, (state >> 33) as usize % (i + 1));
            mesh.3[i].rotate_left((state >> 20) as usize % 3);
        }
        mesh
    }

    fn append(to: &mut Mesh, mesh: &Mesh) {
        let offset = to.0.len() as u32;
        to.0.extend(&mesh.0);
        to.1.extend(&mesh.1);
        to.2.extend(&mesh.2);
        to.3.extend(mesh.3.iter().map(|t| t.map(|v| v + offset)));
    }

    #[test]
    fn tangents_do_not_depend_on_the_parts_or_on_other_triangles() {
        // Scrambled sheets at which a bare MikkTSpace run's unsorted last edge run misses
        // neighbours (found by search: 6 and 1 vertices differ without the sentinel).
        for (n, charts, seed) in [(12, 1, 12357), (24, 5, 12369)] {
            let mut a = Mesh::default();
            sheet(n, charts, Vec3::ZERO, &mut a);
            let a = scrambled(a, seed);
            let alone = tangents_in_parts(&a.0, &a.1, &a.2, &a.3, usize::MAX);
            assert_eq!(tangents_in_parts(&a.0, &a.1, &a.2, &a.3, 1), alone);
            // Other sheets before and after it, in the same run.
            let mut both = Mesh::default();
            sheet(7, 2, Vec3::new(5.0, 0.0, 0.0), &mut both);
            let offset = both.0.len();
            append(&mut both, &a);
            sheet(5, 1, Vec3::new(-5.0, 0.0, 0.0), &mut both);
            let together = tangents_in_parts(&both.0, &both.1, &both.2, &both.3, usize::MAX);
            assert_eq!(&together[offset..offset + a.0.len()], &alone[..]);
            // And every tangent is sane: unit, perpendicular to the normal, along +u.
            for (t, n) in alone.iter().zip(&a.1) {
                let v = Vec3::new(t[0], t[1], t[2]);
                assert!((v.length() - 1.0).abs() < 1e-5 && v.dot(*n).abs() < 1e-5);
                assert!(v.x > 0.5, "{t:?}");
            }
        }
    }

    #[test]
    fn triangles_with_equal_corners_change_no_tangent() {
        // (MikkTSpace searches its whole input for each such triangle: 30 000 of them in
        // 210 000 took 13 s; they are left out.)
        let mut a = Mesh::default();
        sheet(16, 2, Vec3::ZERO, &mut a);
        let clean = tangents(&a.0, &a.1, &a.2, &a.3);
        let triangles = a.3.len() as u32;
        for k in 0..triangles {
            let t = a.3[(k * 7 % triangles) as usize];
            a.3.push([t[0], t[0], t[1]]);
        }
        assert_eq!(tangents(&a.0, &a.1, &a.2, &a.3), clean);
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
