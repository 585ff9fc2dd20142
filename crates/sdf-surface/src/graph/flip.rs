//! Edge flips for chords through the air and overlong edges (step 5): the repair's fills
//! and the insertion's splits join points by the shortest diagonals of their holes, which
//! on a part thinner than the spacing can cut across it, and across a hole's narrow end
//! can run longer than the targets allow (a point inserted at its middle does not split
//! it). Such an edge, where the other diagonal of its two faces hugs the surface better
//! (or is shorter, and no stray chord), is flipped. A flip keeps the points, the face count
//! and every patch's Euler characteristic.

use glam::Vec3;
use rayon::prelude::*;

use crate::locate::TriangleLocator;
use crate::mesh::TriMesh;

#[cfg(doc)]
use super::LONG_EDGE;

/// An edge whose chord passes farther than this many median edges from the surface is
/// flipped where the other diagonal passes nearer (the targets allow half a median).
const FLIP_OFF: f32 = 0.4;
/// Most rounds of flips.
const FLIP_ROUNDS: usize = 4;
/// A chord is measured at its interior eighths.
const SAMPLES: usize = 7;

/// What the flips need of the input: the mesh, its locator and the manifold patch of every
/// graph point (a flip stays within one).
pub(super) struct Surface<'a> {
    pub(super) mesh: &'a TriMesh,
    pub(super) locator: &'a TriangleLocator,
    pub(super) point_patch: Vec<u32>,
}

impl Surface<'_> {
    /// How far the chord `p`–`q` passes from the input surface at most, over its interior
    /// eighths (the whole surface, as the targets measure it: a chord beside another sheet
    /// is not through the air).
    fn chord_off(&self, p: Vec3, q: Vec3) -> Option<f32> {
        (1..=SAMPLES)
            .map(|i| {
                let x = p.lerp(q, i as f32 / (SAMPLES + 1) as f32);
                let (t, b) = self.locator.closest(self.mesh, x)?;
                let [u, v, w] = self.mesh.corners(t);
                Some((u * b[0] + v * b[1] + w * b[2]).distance(x))
            })
            .try_fold(0.0f32, |m, d| Some(m.max(d?)))
    }

    /// Whether every sample of [`Surface::chord_off`] lies within `limit` of the surface
    /// (with a margin for rounding, so that `chord_off` would not pass `limit` either):
    /// threshold tests, far cheaper than the closest points where a chord leaves the
    /// surface by less than the limit (most of those not [`Surface::surely_within`] it).
    fn samples_within(&self, p: Vec3, q: Vec3, limit: f32) -> bool {
        let r = limit * (1.0 - 1e-4);
        (1..=SAMPLES).all(|i| {
            let x = p.lerp(q, i as f32 / (SAMPLES + 1) as f32);
            self.locator.within(self.mesh, x, r, |_| true)
        })
    }

    /// Whether the chord `p`–`q` surely stays within `limit` of the surface: a sample `s`
    /// along it is at most `s·l` from the ends (on the surface) and at most `|s − ½|·l`
    /// farther off than the middle, so a middle within `limit − l/8` and `l/4 ≤ limit`
    /// bound every eighth.
    fn surely_within(&self, p: Vec3, q: Vec3, limit: f32) -> bool {
        let l = p.distance(q);
        let r = limit - l / 8.0;
        l / 4.0 <= limit && r > 0.0 && self.locator.within(self.mesh, p.lerp(q, 0.5), r, |_| true)
    }
}

/// Flips, in `faces` (consistently oriented, each interior edge in exactly two), every edge
/// whose chord passes farther than [`FLIP_OFF`] median edges from the surface where the
/// other diagonal of its two faces passes nearer and is no longer than [`LONG_EDGE`]
/// medians, and every edge longer than [`LONG_EDGE`] medians where the other diagonal is
/// shorter, within that, and passes within [`FLIP_OFF`]; either way only where the new
/// faces fold neither against each other nor against the old ones, and neither end is left
/// with fewer than three faces.
/// Worst chords first, in rounds (a new diagonal can still be stray) until none flips or
/// [`FLIP_ROUNDS`]; the result depends only on the input. Returns the number of flips.
pub(super) fn flip_stray_chords(faces: &mut [[u32; 3]], pos: &[Vec3], surface: &Surface) -> usize {
    let Some((edges, median)) = super::edges_and_median(faces, pos) else {
        return 0;
    };
    let limit = FLIP_OFF * median;
    let same_patch = |a: u32, b: u32| {
        let k = surface.point_patch[a as usize];
        (k == surface.point_patch[b as usize]).then_some(k)
    };
    let longest = super::LONG_EDGE * median;
    // The edges among `edges` whose chord passes farther than `limit`, worst first, then
    // those longer than the targets allow (a fill's diagonal across a hole's narrow end,
    // which no point inserted at its middle splits).
    let stray_among = |edges: Vec<(u32, u32)>| {
        let mut stray: Vec<(f32, u32, u32)> = edges
            .into_par_iter()
            .filter_map(|(a, b)| {
                let (p, q) = (pos[a as usize], pos[b as usize]);
                same_patch(a, b)?;
                let long = p.distance(q) > longest;
                if !long
                    && (surface.surely_within(p, q, limit) || surface.samples_within(p, q, limit))
                {
                    return None;
                }
                let off = surface.chord_off(p, q)?;
                (off > limit || long).then_some((off, a, b))
            })
            .collect();
        worst_first(&mut stray);
        stray
    };
    // Most graphs have none: the edge table below is built only when needed.
    let mut stray = stray_among(edges);
    if stray.is_empty() {
        return 0;
    }
    // Directed edge → its face; an edge met twice in one direction is not flipped.
    let mut face_of = foldhash::HashMap::<(u32, u32), u32>::default();
    let mut tangled = foldhash::HashSet::<(u32, u32)>::default();
    let mut face_count = vec![0u32; pos.len()];
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let e = (t[k], t[(k + 1) % 3]);
            if face_of.insert(e, f as u32).is_some() {
                tangled.insert((e.0.min(e.1), e.0.max(e.1)));
            }
            face_count[t[k] as usize] += 1;
        }
    }
    let normal = |[x, y, z]: [u32; 3]| {
        let [x, y, z] = [x, y, z].map(|v| pos[v as usize]);
        (y - x).cross(z - x)
    };
    let mut flips = 0;
    // The diagonals a round made: with the stray edges it left, the only candidates of the
    // next (no other edge's chord changed).
    let mut made: Vec<(u32, u32)> = Vec::new();
    for round in 0..FLIP_ROUNDS {
        if round > 0 {
            let interior = |&(a, b): &(u32, u32)| {
                face_of.contains_key(&(a, b)) && face_of.contains_key(&(b, a))
            };
            stray.retain(|&(_, a, b)| interior(&(a, b)));
            let left: foldhash::HashSet<(u32, u32)> =
                stray.iter().map(|&(_, a, b)| (a, b)).collect();
            made.sort_unstable();
            made.dedup();
            made.retain(|e| interior(e) && !left.contains(e));
            stray.extend(stray_among(std::mem::take(&mut made)));
            worst_first(&mut stray);
        }
        let before = flips;
        for &(off, a, b) in &stray {
            let (Some(&f1), Some(&f2)) = (face_of.get(&(a, b)), face_of.get(&(b, a))) else {
                continue;
            };
            if tangled.contains(&(a, b)) {
                continue;
            }
            let third = |f: u32| {
                *faces[f as usize]
                    .iter()
                    .find(|&&v| v != a && v != b)
                    .expect("a face has three distinct points")
            };
            let (c, d) = (third(f1), third(f2));
            if c == d
                || face_of.contains_key(&(c, d))
                || face_of.contains_key(&(d, c))
                || face_count[a as usize] <= 3
                || face_count[b as usize] <= 3
            {
                continue;
            }
            if same_patch(c, d).is_none_or(|k| Some(k) != same_patch(a, c)) {
                continue;
            }
            let (new1, new2) = ([c, a, d], [d, b, c]);
            let old = normal(faces[f1 as usize]) + normal(faces[f2 as usize]);
            let (n1, n2) = (normal(new1), normal(new2));
            if n1.dot(n2) <= 0.0 || n1.dot(old) <= 0.0 || n2.dot(old) <= 0.0 {
                continue;
            }
            let (pc, pd) = (pos[c as usize], pos[d as usize]);
            // A chord nearer the surface but longer than the targets allow is no better; a
            // long edge takes a shorter diagonal that is no stray chord.
            let new_off = surface.chord_off(pc, pd);
            let better = if off > limit {
                new_off.is_some_and(|o| o < off)
            } else {
                pc.distance(pd) < pos[a as usize].distance(pos[b as usize])
                    && new_off.is_some_and(|o| o <= limit)
            };
            if pc.distance(pd) > longest || !better {
                continue;
            }
            for (x, y) in [(a, b), (b, c), (c, a), (b, a), (a, d), (d, b)] {
                face_of.remove(&(x, y));
            }
            for (f, t) in [(f1, new1), (f2, new2)] {
                faces[f as usize] = t;
                for k in 0..3 {
                    face_of.insert((t[k], t[(k + 1) % 3]), f);
                }
            }
            face_count[a as usize] -= 1;
            face_count[b as usize] -= 1;
            face_count[c as usize] += 1;
            face_count[d as usize] += 1;
            made.push((c.min(d), c.max(d)));
            flips += 1;
        }
        if flips == before {
            break;
        }
    }
    flips
}

/// Stray edges `(off, a, b)` farthest off first, then by their points: an order that
/// depends only on the set.
fn worst_first(stray: &mut [(f32, u32, u32)]) {
    stray.sort_unstable_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tent of two panels meeting at a ridge `height` above their feet (x = ±1), and a
    /// disk of graph faces on it whose edge a–b runs under the ridge between the panels
    /// while its quad's other diagonal c–d lies along the ridge.
    fn tent(height: f32) -> (TriMesh, Vec<Vec3>, Vec<[u32; 3]>) {
        let on = |x: f32, y: f32| Vec3::new(x, y, height * (1.0 - x.abs()));
        let input = [
            on(-1.0, -1.5),
            on(0.0, -1.5),
            on(0.0, 1.5),
            on(-1.0, 1.5),
            on(1.0, -1.5),
            on(1.0, 1.5),
        ];
        let triangles = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]];
        let mesh = TriMesh::new(&input, &triangles).expect("a tent");
        let pos = vec![
            on(-0.9, 0.0),  // a
            on(0.9, 0.0),   // b
            on(0.0, -0.6),  // c
            on(0.0, 0.6),   // d
            on(-1.0, -1.2), // left front
            on(-1.0, 1.2),
            on(1.0, -1.2),
            on(1.0, 1.2),
        ];
        let faces = vec![
            [0, 1, 3],
            [1, 0, 2],
            [0, 3, 5],
            [0, 5, 4],
            [0, 4, 2],
            [1, 2, 6],
            [1, 6, 7],
            [1, 7, 3],
        ];
        (mesh, pos, faces)
    }

    fn flipped(height: f32) -> (usize, Vec<[u32; 3]>) {
        let (mesh, pos, mut faces) = tent(height);
        let locator = TriangleLocator::new(&mesh);
        let surface = Surface {
            mesh: &mesh,
            locator: &locator,
            point_patch: vec![0; 8],
        };
        (flip_stray_chords(&mut faces, &pos, &surface), faces)
    }

    fn directed(faces: &[[u32; 3]]) -> Vec<(u32, u32)> {
        let mut e: Vec<_> = faces
            .iter()
            .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
            .collect();
        e.sort_unstable();
        e
    }

    #[test]
    fn a_chord_under_a_ridge_is_flipped_onto_it() {
        let (flips, faces) = flipped(0.8);
        assert_eq!(flips, 1);
        let e = directed(&faces);
        assert!(!e.contains(&(0, 1)) && !e.contains(&(1, 0)), "{faces:?}");
        assert!(e.contains(&(2, 3)) && e.contains(&(3, 2)), "{faces:?}");
        // Still one disk, consistently oriented: every directed edge once, as many faces.
        assert_eq!(faces.len(), 8);
        assert!(e.windows(2).all(|w| w[0] != w[1]));
        let undirected: std::collections::BTreeSet<_> =
            e.iter().map(|&(a, b)| (a.min(b), a.max(b))).collect();
        assert_eq!(
            8 - undirected.len() as i64 + 8,
            1,
            "Euler characteristic of a disk"
        );
    }

    #[test]
    fn a_chord_near_a_low_ridge_is_kept() {
        let (flips, faces) = flipped(0.2);
        assert_eq!(flips, 0);
        assert_eq!(faces, tent(0.2).2);
    }

    /// A flat grid of unit edges with a hole across three points of its middle row, filled
    /// by faces on one diagonal 4 units long: the flips trade it for the quad's other
    /// diagonal (2 units), within the targets' 3 median edges.
    #[test]
    fn an_edge_longer_than_the_targets_allow_is_flipped() {
        let flat =
            [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)].map(|(x, y)| Vec3::new(x, y, 0.0));
        let mesh = TriMesh::new(&flat, &[[0, 1, 2], [0, 2, 3]]).expect("a square");
        let mut pos = Vec::new();
        let mut index = std::collections::HashMap::new();
        for j in -3..=3 {
            for i in -4..=4 {
                if j == 0 && (-1..=1).contains(&i) {
                    continue;
                }
                index.insert((i, j), pos.len() as u32);
                pos.push(Vec3::new(i as f32, j as f32, 0.0));
            }
        }
        let v = |i: i32, j: i32| index[&(i, j)];
        let mut faces = Vec::new();
        for j in -3..3 {
            for i in -4..4 {
                if (-1..=0).contains(&j) && (-2..=1).contains(&i) {
                    continue;
                }
                faces.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
                faces.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
            }
        }
        faces.extend([
            [v(-2, -1), v(-1, -1), v(-2, 0)],
            [v(-1, -1), v(0, -1), v(-2, 0)],
            [v(0, -1), v(2, 0), v(-2, 0)],
            [v(0, -1), v(1, -1), v(2, 0)],
            [v(1, -1), v(2, -1), v(2, 0)],
            [v(-2, 0), v(2, 0), v(0, 1)],
            [v(2, 0), v(2, 1), v(1, 1)],
            [v(2, 0), v(1, 1), v(0, 1)],
            [v(-2, 0), v(0, 1), v(-1, 1)],
            [v(-2, 0), v(-1, 1), v(-2, 1)],
        ]);
        let count = faces.len();
        let locator = TriangleLocator::new(&mesh);
        let surface = Surface {
            mesh: &mesh,
            locator: &locator,
            point_patch: vec![0; pos.len()],
        };
        assert_eq!(flip_stray_chords(&mut faces, &pos, &surface), 1);
        let e = directed(&faces);
        let (long, short) = ((v(-2, 0), v(2, 0)), (v(0, -1), v(0, 1)));
        assert!(
            !e.contains(&long) && !e.contains(&(long.1, long.0)),
            "{faces:?}"
        );
        assert!(
            e.contains(&short) && e.contains(&(short.1, short.0)),
            "{faces:?}"
        );
        assert_eq!(faces.len(), count);
        assert!(
            e.windows(2).all(|w| w[0] != w[1]),
            "every directed edge once"
        );
    }
}
