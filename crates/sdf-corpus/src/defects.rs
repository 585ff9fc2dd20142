//! Defects real assets have, applied to a clean soup deterministically from a seed.
//!
//! Every generator takes the point `spacing` the soup will be textured at, since what makes
//! a part "tiny" or a sheet "thin" is its size against the spacing.

use crate::soup::{self, Soup};
use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::collections::HashMap;

/// One kind of defect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Defect {
    /// Extra triangles sharing an existing edge (three or more faces per edge), standing out
    /// of the surface by about a spacing.
    Fins,
    /// Unwelded seams: the triangles on one side of a plane get their own copies of the
    /// vertices along the cut, moved by a hair (1e-5 of the size) so that welding by exact
    /// position does not mend them.
    Cracks,
    /// Slivers and T-junctions: triangles split at a point very close to a corner (aspect
    /// ratio in the hundreds) and fans of needles along one edge, the neighbour across the
    /// split edge left unsplit.
    Slivers,
    /// An exact copy of the whole soup with its own vertices (a doubled export).
    DuplicatedShell,
    /// A copy rotated and shifted so that it passes through the original.
    IntersectingShell,
    /// Faces removed: a few disks a couple of spacings wide and scattered single faces.
    Holes,
    /// Many small closed parts (smaller than half a spacing) on and near the surface.
    TinyParts,
    /// An open square sheet and a closed slab a fifth of a spacing thick, through the model.
    ThinSheets,
    /// A smaller copy touching the original at exactly one vertex (a pinched vertex).
    NonManifoldVertex,
}

impl Defect {
    /// Every defect, in a fixed order.
    pub const ALL: [Defect; 9] = [
        Defect::Fins,
        Defect::Cracks,
        Defect::Slivers,
        Defect::DuplicatedShell,
        Defect::IntersectingShell,
        Defect::Holes,
        Defect::TinyParts,
        Defect::ThinSheets,
        Defect::NonManifoldVertex,
    ];

    /// Short lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Defect::Fins => "fins",
            Defect::Cracks => "cracks",
            Defect::Slivers => "slivers",
            Defect::DuplicatedShell => "duplicated shell",
            Defect::IntersectingShell => "intersecting shell",
            Defect::Holes => "holes",
            Defect::TinyParts => "tiny parts",
            Defect::ThinSheets => "thin sheets",
            Defect::NonManifoldVertex => "non-manifold vertex",
        }
    }
}

/// `clean` with `defect` applied, from `seed`, for points `spacing` apart. The result
/// depends only on the arguments.
pub fn messy(clean: &Soup, defect: Defect, seed: u64, spacing: f32) -> Soup {
    let mut rng =
        Pcg64Mcg::seed_from_u64(seed ^ (defect as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let s = clean.clone();
    match defect {
        Defect::Fins => fins(s, &mut rng, spacing),
        Defect::Cracks => cracks(s, &mut rng),
        Defect::Slivers => slivers(s, &mut rng),
        Defect::DuplicatedShell => {
            let mut out = s.clone();
            out.append(&s);
            out
        }
        Defect::IntersectingShell => intersecting(s, &mut rng),
        Defect::Holes => holes(s, &mut rng, spacing),
        Defect::TinyParts => tiny_parts(s, &mut rng, spacing),
        Defect::ThinSheets => thin_sheets(s, &mut rng, spacing),
        Defect::NonManifoldVertex => pinched(s, &mut rng),
    }
}

/// Every defect at once, in [`Defect::ALL`] order (a worst-case asset).
pub fn everything(clean: &Soup, seed: u64, spacing: f32) -> Soup {
    Defect::ALL
        .iter()
        .fold(clean.clone(), |s, &d| messy(&s, d, seed, spacing))
}

/// Undirected edge → the triangles on it.
fn edge_faces(s: &Soup) -> HashMap<(u32, u32), Vec<u32>> {
    let mut m: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    for (f, t) in s.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            m.entry((a.min(b), a.max(b))).or_default().push(f as u32);
        }
    }
    m
}

fn normal(c: [Vec3; 3]) -> Vec3 {
    (c[1] - c[0]).cross(c[2] - c[0]).normalize_or_zero()
}

fn fins(mut s: Soup, rng: &mut Pcg64Mcg, spacing: f32) -> Soup {
    let ef = edge_faces(&s);
    let mut edges: Vec<((u32, u32), Vec<u32>)> = ef.into_iter().collect();
    edges.sort_unstable();
    let count = (edges.len() / 100).max(8);
    for _ in 0..count {
        let (e, faces) = &edges[rng.random_range(0..edges.len())];
        let n: Vec3 = faces.iter().map(|&f| normal(s.corners(f as usize))).sum();
        let n = n.normalize_or(Vec3::Z);
        let (a, b) = (s.positions[e.0 as usize], s.positions[e.1 as usize]);
        let h = spacing * rng.random_range(0.5..2.0);
        let apex = 0.5 * (a + b) + n * h;
        s.positions.push(apex);
        let v = s.positions.len() as u32 - 1;
        s.triangles.push([e.0, e.1, v]);
    }
    s
}

fn cracks(mut s: Soup, rng: &mut Pcg64Mcg) -> Soup {
    let (lo, hi) = s.bounds();
    let hair = 1e-5 * (hi - lo).length();
    for _ in 0..2 {
        let dir = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize_or(Vec3::X);
        let centre = lo + (hi - lo) * rng.random_range(0.3..0.7);
        let side = |p: Vec3| (p - centre).dot(dir) > 0.0;
        // Triangles whose centroid is on the positive side get their own copies of the
        // vertices they share with the other side.
        let pos_side: Vec<bool> = (0..s.triangles.len())
            .map(|t| side(s.corners(t).iter().sum::<Vec3>() / 3.0))
            .collect();
        let mut on_neg = vec![false; s.positions.len()];
        for (t, tri) in s.triangles.iter().enumerate() {
            if !pos_side[t] {
                for &v in tri {
                    on_neg[v as usize] = true;
                }
            }
        }
        let mut copy: HashMap<u32, u32> = HashMap::new();
        for (t, &positive) in pos_side.iter().enumerate() {
            if !positive {
                continue;
            }
            for k in 0..3 {
                let v = s.triangles[t][k];
                if on_neg[v as usize] {
                    let c = *copy.entry(v).or_insert_with(|| {
                        s.positions.push(s.positions[v as usize] + dir * hair);
                        s.positions.len() as u32 - 1
                    });
                    s.triangles[t][k] = c;
                }
            }
        }
    }
    s
}

fn slivers(mut s: Soup, rng: &mut Pcg64Mcg) -> Soup {
    let nt = s.triangles.len();
    let count = (nt / 20).max(4);
    let mut chosen: Vec<usize> = (0..count).map(|_| rng.random_range(0..nt)).collect();
    chosen.sort_unstable();
    chosen.dedup();
    let mut out = Vec::with_capacity(nt + 20 * count);
    let mut next = chosen.iter().peekable();
    for t in 0..nt {
        let tri = s.triangles[t];
        if next.peek() != Some(&&t) {
            out.push(tri);
            continue;
        }
        next.next();
        let k = rng.random_range(0..3usize);
        let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
        let (pb, pc) = (s.positions[b as usize], s.positions[c as usize]);
        if rng.random_bool(0.5) {
            // One split very near corner b: a needle (a, b, p) and its neighbour.
            let p = pb + (pc - pb) * 0.004;
            s.positions.push(p);
            let v = s.positions.len() as u32 - 1;
            out.push([a, b, v]);
            out.push([a, v, c]);
        } else {
            // A fan of needles from a to points along bc.
            let m = rng.random_range(8..24);
            let mut prev = b;
            for i in 1..m {
                let p = pb + (pc - pb) * (i as f32 / m as f32);
                s.positions.push(p);
                let v = s.positions.len() as u32 - 1;
                out.push([a, prev, v]);
                prev = v;
            }
            out.push([a, prev, c]);
        }
    }
    s.triangles = out;
    s
}

fn intersecting(s: Soup, rng: &mut Pcg64Mcg) -> Soup {
    let (lo, hi) = s.bounds();
    let centre = 0.5 * (lo + hi);
    let axis = Vec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize_or(Vec3::Z);
    let rot = Quat::from_axis_angle(axis, rng.random_range(0.3..1.2));
    let shift = (hi - lo) * Vec3::new(0.25, 0.1, 0.05);
    let copy = s
        .clone()
        .mapped(|p| centre + rot * (p - centre) * 0.9 + shift);
    let mut out = s;
    out.append(&copy);
    out
}

fn holes(mut s: Soup, rng: &mut Pcg64Mcg, spacing: f32) -> Soup {
    let nt = s.triangles.len();
    let centroid = |s: &Soup, t: usize| s.corners(t).iter().sum::<Vec3>() / 3.0;
    let mut remove = vec![false; nt];
    for _ in 0..4 {
        let c = centroid(&s, rng.random_range(0..nt));
        let r = spacing * rng.random_range(1.0..3.0);
        for (t, x) in remove.iter_mut().enumerate() {
            if centroid(&s, t).distance(c) < r {
                *x = true;
            }
        }
    }
    for _ in 0..(nt / 200).max(3) {
        remove[rng.random_range(0..nt)] = true;
    }
    let mut t = 0;
    s.triangles.retain(|_| {
        t += 1;
        !remove[t - 1]
    });
    s
}

fn tiny_parts(mut s: Soup, rng: &mut Pcg64Mcg, spacing: f32) -> Soup {
    let nt = s.triangles.len();
    let blob = soup::icosphere(1.0, 1);
    for i in 0..40 {
        let t = rng.random_range(0..nt);
        let c = s.corners(t);
        let n = normal(c);
        let (u, v) = (rng.random_range(0.0..1.0f32), rng.random_range(0.0..1.0f32));
        let (u, v) = if u + v > 1.0 {
            (1.0 - u, 1.0 - v)
        } else {
            (u, v)
        };
        let p = c[0] + (c[1] - c[0]) * u + (c[2] - c[0]) * v;
        let r = spacing * rng.random_range(0.05..0.25);
        // Half touch the surface (sunk halfway in), half float just above it.
        let at = if i % 2 == 0 { p } else { p + n * spacing };
        s.append(&blob.clone().mapped(|q| at + q * r));
    }
    s
}

fn thin_sheets(mut s: Soup, rng: &mut Pcg64Mcg, spacing: f32) -> Soup {
    let (lo, hi) = s.bounds();
    let (centre, size) = (0.5 * (lo + hi), (hi - lo).max_element());
    let rot = Quat::from_axis_angle(Vec3::X, rng.random_range(0.2..1.3));
    // An open sheet through the middle, half the model wide.
    let sheet = soup::sheet(0.5 * size, 12).mapped(|p| centre + rot * p);
    s.append(&sheet);
    // A slab a fifth of a spacing thick through it, off to one side.
    let thick = 0.2 * spacing;
    let slab = soup::cuboid(Vec3::new(0.4 * size, 0.3 * size, thick), 8)
        .mapped(|p| centre + Vec3::new(0.2 * size, 0.0, 0.0) + rot.inverse() * p);
    s.append(&slab);
    s
}

fn pinched(mut s: Soup, rng: &mut Pcg64Mcg) -> Soup {
    // A copy at a third of the size standing on one vertex of the original, outside it.
    let v = rng.random_range(0..s.positions.len());
    let (lo, hi) = s.bounds();
    let centre = 0.5 * (lo + hi);
    let at = s.positions[v];
    let out = (at - centre).normalize_or(Vec3::Z);
    // The copy's vertex farthest against `out` goes onto `at`.
    let w = (0..s.positions.len())
        .min_by(|&i, &j| {
            let (a, b) = (s.positions[i].dot(out), s.positions[j].dot(out));
            a.total_cmp(&b).then(i.cmp(&j))
        })
        .unwrap_or(0);
    let anchor = s.positions[w];
    let small = s.clone().mapped(|p| (p - anchor) * 0.33);
    let base = s.positions.len() as u32;
    s.append(&small.mapped(|p| at + p));
    // Exactly the same position (bit for bit), so that welding makes it one vertex.
    s.positions[base as usize + w] = at;
    s
}
