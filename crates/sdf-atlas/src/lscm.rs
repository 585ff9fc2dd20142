//! Least-squares conformal maps (Lévy et al. 2002), solved by [`crate::ldl`] or, where that
//! fails, a Jacobi-preconditioned conjugate gradient solver, and the checks that decide
//! whether a chart's layout is usable.

use glam::{DVec2, DVec3};

use crate::charts::Patch;
use crate::mesh::{Mesh, NONE};

/// A chart laid out flat, scaled so its UV area equals its 3D area.
pub(crate) struct ChartUv {
    /// Global triangle ids (sorted).
    pub tris: Vec<u32>,
    /// Chart-local vertex of each triangle corner.
    pub corners: Vec<[u32; 3]>,
    pub uv: Vec<DVec2>,
}

/// Why a chart was rejected, which decides how it is split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reject {
    /// Flipped or collapsed triangles, or the boundary crosses itself.
    Invalid,
    /// Valid but too much area distortion.
    Stretch,
    /// Not tried: more triangles than one solve takes (the chart is cut geometrically).
    TooLarge,
}

/// Chart-local vertices: corners are the same vertex only if joined through chart-internal
/// edges, so bow-ties and charts that touch themselves at a vertex are split there.
fn local_vertices(mesh: &Mesh, patch: &Patch) -> (Vec<[u32; 3]>, Vec<DVec3>) {
    let m = patch.tris.len();
    let mut parent = sdf_core::DisjointSets::new(3 * m);
    for i in 0..m {
        let g = patch.tris[i] as usize;
        for e in 0..3 {
            let j = patch.adj[i][e];
            if j == NONE || (j as usize) < i {
                continue;
            }
            let je = mesh.adj_edge[g][e] as usize;
            let j = j as usize;
            let pairs = [
                (3 * i + e, 3 * j + (je + 1) % 3),
                (3 * i + (e + 1) % 3, 3 * j + je),
            ];
            for (a, b) in pairs {
                parent.join(a as u32, b as u32);
            }
        }
    }
    let mut id = vec![NONE; 3 * m];
    let mut pos = Vec::new();
    let mut corners = vec![[0u32; 3]; m];
    for (i, corner) in corners.iter_mut().enumerate() {
        let welded = mesh.tris[patch.tris[i] as usize];
        for (c, slot) in corner.iter_mut().enumerate() {
            let r = parent.find((3 * i + c) as u32) as usize;
            if id[r] == NONE {
                id[r] = pos.len() as u32;
                pos.push(mesh.pos[welded[c] as usize]);
            }
            *slot = id[r];
        }
    }
    (corners, pos)
}

/// Symmetric matrix in 2x2 blocks of the form `[[d, -s], [s, d]]` (a complex number acting
/// on `u + iv`), stored as CSR over vertices.
pub(crate) struct BlockMatrix {
    pub(crate) start: Vec<u32>,
    pub(crate) col: Vec<u32>,
    /// `[d, d, -s, s]` per entry.
    pub(crate) val: Vec<[f64; 4]>,
    diag: Vec<f64>,
}

impl BlockMatrix {
    fn lscm(patch_tris: &[u32], mesh: &Mesh, corners: &[[u32; 3]], pos: &[DVec3]) -> Self {
        let n = pos.len();
        let mut trip: Vec<(u32, u32, f64, f64)> = Vec::with_capacity(9 * corners.len());
        for (i, c) in corners.iter().enumerate() {
            let g = patch_tris[i] as usize;
            let p = c.map(|v| pos[v as usize]);
            // Edge opposite each corner, counter-clockwise.
            let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]];
            let w = 1.0 / (4.0 * mesh.area[g]);
            for a in 0..3 {
                for b in 0..3 {
                    let d = w * e[a].dot(e[b]);
                    // Imaginary part is cross(e_a, e_b) / 4A = +/- 1/2: it only survives on
                    // the boundary, where it is LSCM's signed-area term.
                    let s = if a == b {
                        0.0
                    } else if b == (a + 1) % 3 {
                        0.5
                    } else {
                        -0.5
                    };
                    trip.push((c[a], c[b], d, s));
                }
            }
        }
        // By row (a counting sort), then by column within each short row; stable, so that
        // equal entries are summed in triangle order.
        let mut first = vec![0usize; n + 1];
        for t in &trip {
            first[t.0 as usize + 1] += 1;
        }
        for r in 0..n {
            first[r + 1] += first[r];
        }
        let mut by_row = vec![(0, 0, 0.0, 0.0); trip.len()];
        let mut fill = first.clone();
        for t in &trip {
            by_row[fill[t.0 as usize]] = *t;
            fill[t.0 as usize] += 1;
        }
        for r in 0..n {
            by_row[first[r]..first[r + 1]].sort_by_key(|t| t.1);
        }
        let trip = by_row;
        let mut start = vec![0u32; n + 1];
        let mut col = Vec::with_capacity(trip.len() / 2);
        let mut val: Vec<[f64; 4]> = Vec::with_capacity(trip.len() / 2);
        let mut diag = vec![0.0; n];
        let mut k = 0;
        for row in 0..n as u32 {
            while k < trip.len() && trip[k].0 == row {
                let c = trip[k].1;
                let (mut d, mut s) = (0.0, 0.0);
                while k < trip.len() && trip[k].0 == row && trip[k].1 == c {
                    d += trip[k].2;
                    s += trip[k].3;
                    k += 1;
                }
                if c == row {
                    diag[row as usize] = d;
                }
                col.push(c);
                val.push([d, d, -s, s]);
            }
            start[row as usize + 1] = col.len() as u32;
        }
        BlockMatrix {
            start,
            col,
            val,
            diag,
        }
    }

    fn mul(&self, x: &[DVec2], y: &mut [DVec2]) {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::level() == crate::simd::Level::Avx {
            // SAFETY: the level says the processor has AVX.
            unsafe { crate::simd::mul_avx(self, x, y) };
            return;
        }
        for (r, out) in y.iter_mut().enumerate() {
            *out = DVec2::from_array(self.row_tail(x, r, 0, [0.0; 2]));
        }
    }

    /// Row `r` of the product from its entry `skip` on, added to `acc`.
    ///
    /// `(d + i s)(x + i y)` written lane-wise with `[d, d]` and `[-s, s]` stored, so that
    /// the compiler keeps both lanes in one register: two multiplications and two additions
    /// per entry (the same roundings as `d x - s y`, `s x + d y`).
    #[inline(always)]
    pub(crate) fn row_tail(
        &self,
        x: &[DVec2],
        r: usize,
        skip: usize,
        mut acc: [f64; 2],
    ) -> [f64; 2] {
        let (a, b) = (self.start[r] as usize + skip, self.start[r + 1] as usize);
        for (&c, &[d0, d1, neg_s, s]) in self.col[a..b].iter().zip(&self.val[a..b]) {
            let v = x[c as usize];
            let re = [d0 * v.x, d1 * v.y];
            let im = [neg_s * v.y, s * v.x];
            acc = [acc[0] + (re[0] + im[0]), acc[1] + (re[1] + im[1])];
        }
        acc
    }
}

fn dot(a: &[DVec2], b: &[DVec2]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum()
}

/// Minimises the LSCM energy with the `pinned` vertices fixed at their values in `x`,
/// starting from `x`. Returns the iteration count.
fn solve(m: &BlockMatrix, x: &mut [DVec2], pinned: &[usize]) -> usize {
    let n = x.len();
    let mut free = vec![true; n];
    for &p in pinned {
        free[p] = false;
    }
    let mut r = vec![DVec2::ZERO; n];
    m.mul(x, &mut r);
    for i in 0..n {
        r[i] = if free[i] { -r[i] } else { DVec2::ZERO };
    }
    let inv: Vec<f64> = m
        .diag
        .iter()
        .map(|&d| if d > 0.0 { 1.0 / d } else { 1.0 })
        .collect();
    let mut z: Vec<DVec2> = r.iter().zip(&inv).map(|(r, i)| *r * *i).collect();
    let mut p = z.clone();
    let mut q = vec![DVec2::ZERO; n];
    let mut rz = dot(&r, &z);
    let r0 = dot(&r, &r).sqrt();
    if r0 == 0.0 {
        return 0;
    }
    let max_iter = (10 * n).clamp(200, 20_000);
    for it in 0..max_iter {
        m.mul(&p, &mut q);
        for &i in pinned {
            q[i] = DVec2::ZERO;
        }
        let pq = dot(&p, &q);
        if pq <= 0.0 {
            return it;
        }
        let alpha = rz / pq;
        // One pass for the step, the residual, the preconditioned residual and their dot
        // products (summed in the same order as `dot`).
        let (mut rr, mut rz_new) = (0.0, 0.0);
        for ((((x, r), z), p), (q, inv)) in x
            .iter_mut()
            .zip(&mut r)
            .zip(&mut z)
            .zip(&p)
            .zip(q.iter().zip(&inv))
        {
            *x += alpha * *p;
            *r -= alpha * *q;
            *z = *r * *inv;
            rr += r.dot(*r);
            rz_new += r.dot(*z);
        }
        if rr.sqrt() <= 1e-6 * r0 {
            return it + 1;
        }
        let beta = rz_new / rz;
        rz = rz_new;
        for (p, z) in p.iter_mut().zip(&z) {
            *p = *z + beta * *p;
        }
    }
    max_iter
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

fn segments_cross(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let d1 = cross(d - c, a - c);
    let d2 = cross(d - c, b - c);
    let d3 = cross(b - a, c - a);
    let d4 = cross(b - a, d - a);
    if d1 * d2 > 0.0 || d3 * d4 > 0.0 {
        return false;
    }
    if d1 == 0.0 && d2 == 0.0 {
        // Collinear: overlap of the projections.
        let (lo1, hi1) = (a.min(b), a.max(b));
        let (lo2, hi2) = (c.min(d), c.max(d));
        return lo1.x <= hi2.x && lo2.x <= hi1.x && lo1.y <= hi2.y && lo2.y <= hi1.y;
    }
    true
}

/// True if two boundary edges that share no vertex touch or cross. With no flipped triangle,
/// that is the only way a chart can overlap itself.
fn boundary_self_intersects(segs: &[(u32, u32)], uv: &[DVec2]) -> bool {
    if segs.len() < 4 {
        return false;
    }
    let (mut lo, mut hi) = (DVec2::MAX, DVec2::MIN);
    let mut total = 0.0;
    for &(a, b) in segs {
        let (pa, pb) = (uv[a as usize], uv[b as usize]);
        lo = lo.min(pa).min(pb);
        hi = hi.max(pa).max(pb);
        total += pa.distance(pb);
    }
    let cell = (2.0 * total / segs.len() as f64).max(1e-300);
    let dims = ((hi - lo) / cell).ceil().max(DVec2::ONE);
    // Keep the grid about as large as the segment count.
    let scale = ((dims.x * dims.y) / (4.0 * segs.len() as f64))
        .sqrt()
        .max(1.0);
    let cell = cell * scale;
    let nx = (((hi.x - lo.x) / cell).floor() as usize + 1).max(1);
    let ny = (((hi.y - lo.y) / cell).floor() as usize + 1).max(1);
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
    let to_cell = |p: DVec2| {
        let q = (p - lo) / cell;
        (
            (q.x.floor() as usize).min(nx - 1),
            (q.y.floor() as usize).min(ny - 1),
        )
    };
    for (i, &(a, b)) in segs.iter().enumerate() {
        let (pa, pb) = (uv[a as usize], uv[b as usize]);
        let (x0, y0) = to_cell(pa.min(pb));
        let (x1, y1) = to_cell(pa.max(pb));
        for y in y0..=y1 {
            for x in x0..=x1 {
                cells[y * nx + x].push(i as u32);
            }
        }
    }
    for list in &cells {
        for (k, &i) in list.iter().enumerate() {
            let (a, b) = segs[i as usize];
            for &j in &list[k + 1..] {
                let (c, d) = segs[j as usize];
                if a == c || a == d || b == c || b == d {
                    continue;
                }
                if segments_cross(
                    uv[a as usize],
                    uv[b as usize],
                    uv[c as usize],
                    uv[d as usize],
                ) {
                    return true;
                }
            }
        }
    }
    false
}

/// Area-weighted mean of `max(a, 1/a)` within the chart, `a` being the triangle's UV area
/// over its 3D area relative to the chart's ratio. `None` if a triangle is flipped or
/// squashed to (almost) nothing.
fn chart_stretch(mesh: &Mesh, tris: &[u32], corners: &[[u32; 3]], uv: &[DVec2]) -> Option<f64> {
    let mut uv_area = Vec::with_capacity(tris.len());
    let (mut su, mut s3) = (0.0, 0.0);
    for (i, c) in corners.iter().enumerate() {
        let [a, b, d] = c.map(|v| uv[v as usize]);
        let au = 0.5 * cross(b - a, d - a);
        uv_area.push(au);
        su += au;
        s3 += mesh.area[tris[i] as usize];
    }
    if su <= 0.0 {
        return None;
    }
    let ratio = s3 / su;
    let mut acc = 0.0;
    for (i, &au) in uv_area.iter().enumerate() {
        let a3 = mesh.area[tris[i] as usize];
        let a = au * ratio / a3;
        // Also catches NaN.
        if a.is_nan() || a <= 1e-4 {
            return None;
        }
        acc += a3 * a.max(1.0 / a);
    }
    Some(acc / s3)
}

/// Lays one chart out flat, or says why it cannot be used as it is.
pub(crate) fn parameterise(mesh: &Mesh, tris: &[u32], max_stretch: f64) -> Result<ChartUv, Reject> {
    let patch = Patch::new(mesh, tris.to_vec());
    let (corners, pos) = local_vertices(mesh, &patch);

    // The projection onto the chart's mean plane orders the direct solve; it is also where
    // CG starts (close to the answer for the near-flat charts the segmentation produces).
    let normal = patch.mean_normal(mesh, &mesh.normal);
    let (bx, by) = normal.any_orthonormal_pair();
    let mut uv: Vec<DVec2> = pos
        .iter()
        .map(|p| DVec2::new(p.dot(bx), p.dot(by)))
        .collect();

    if patch.tris.len() > 1 {
        // Pin the two extremes along the longer side of the projection.
        let (lo, hi) = uv.iter().fold((DVec2::MAX, DVec2::MIN), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
        let axis = if hi.x - lo.x >= hi.y - lo.y {
            DVec2::X
        } else {
            DVec2::Y
        };
        let (mut pmin, mut pmax) = (0, 0);
        for (i, p) in uv.iter().enumerate() {
            if p.dot(axis) < uv[pmin].dot(axis) {
                pmin = i;
            }
            if p.dot(axis) > uv[pmax].dot(axis) {
                pmax = i;
            }
        }
        let m = BlockMatrix::lscm(&patch.tris, mesh, &corners, &pos);
        if !crate::ldl::solve(&m, &mut uv, &[pmin, pmax]) {
            solve(&m, &mut uv, &[pmin, pmax]);
        }
    } else {
        // A single triangle: the projection onto its own plane is exact.
    }

    if uv.iter().any(|p| !p.is_finite()) {
        return Err(Reject::Invalid);
    }
    let stretch = chart_stretch(mesh, &patch.tris, &corners, &uv).ok_or(Reject::Invalid)?;

    let mut segs = Vec::new();
    for (i, c) in corners.iter().enumerate() {
        for e in 0..3 {
            if patch.adj[i][e] == NONE {
                segs.push((c[e], c[(e + 1) % 3]));
            }
        }
    }
    if boundary_self_intersects(&segs, &uv) {
        return Err(Reject::Invalid);
    }
    if stretch > max_stretch {
        return Err(Reject::Stretch);
    }

    // Scale to true size so that one global texel density fits every chart.
    let (mut su, mut s3) = (0.0, 0.0);
    for (i, c) in corners.iter().enumerate() {
        let [a, b, d] = c.map(|v| uv[v as usize]);
        su += 0.5 * cross(b - a, d - a);
        s3 += mesh.area[patch.tris[i] as usize];
    }
    let k = (s3 / su).sqrt();
    let origin = uv[0];
    for p in &mut uv {
        *p = (*p - origin) * k;
    }
    Ok(ChartUv {
        tris: patch.tris,
        corners,
        uv,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn direct_solve_matches_conjugate_gradients() {
        // A warped 24² grid (1,152 triangles, irregular triangle shapes), as one chart.
        let n = 24;
        let mut pos = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
                let x = x + 0.3 * (y * 5.0).sin() / n as f32;
                pos.push(glam::Vec3::new(
                    x,
                    y,
                    0.3 * (3.0 * x).sin() * (2.0 * y).cos(),
                ));
            }
        }
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let mesh = Mesh::build(&pos, &tris).unwrap();
        let patch = Patch::new(&mesh, (0..tris.len() as u32).collect());
        let (corners, vpos) = local_vertices(&mesh, &patch);
        let m = BlockMatrix::lscm(&patch.tris, &mesh, &corners, &vpos);
        let start: Vec<DVec2> = vpos.iter().map(|p| DVec2::new(p.x, p.y)).collect();
        let pins = [0, vpos.len() - 1];
        let mut direct = start.clone();
        assert!(crate::ldl::solve(&m, &mut direct, &pins));
        let mut cg = start.clone();
        solve(&m, &mut cg, &pins);
        let worst = direct
            .iter()
            .zip(&cg)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        assert!(worst < 1e-5, "largest difference {worst}");
        // And it moved: the warped grid is not conformal as projected.
        let moved = direct
            .iter()
            .zip(&start)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        assert!(moved > 1e-3, "moved {moved}");
        assert_eq!(direct[0], start[0]);
    }

    #[test]
    fn two_row_product_matches_one_row_at_a_time_to_the_bit() {
        // Rows of 0 to 9 entries (odd row count), values of mixed sign and magnitude.
        let n = 57;
        let mut seed = 11u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            seed >> 11
        };
        let mut m = BlockMatrix {
            start: vec![0],
            col: Vec::new(),
            val: Vec::new(),
            diag: vec![1.0; n],
        };
        for _ in 0..n {
            for _ in 0..next() % 10 {
                m.col.push((next() % n as u64) as u32);
                let d = (next() % 2001) as f64 / 7.0 - 140.0;
                let s = (next() % 3) as f64 * 0.5 - 0.5;
                m.val.push([d, d, -s, s]);
            }
            m.start.push(m.col.len() as u32);
        }
        let x: Vec<DVec2> = (0..n)
            .map(|_| DVec2::new(next() as f64 / 3e12 - 1e3, 1.0 / (1 + next() % 97) as f64))
            .collect();
        let mut y = vec![DVec2::ZERO; n];
        m.mul(&x, &mut y);
        for (r, y) in y.iter().enumerate() {
            let one = m.row_tail(&x, r, 0, [0.0; 2]);
            assert_eq!(
                y.to_array().map(f64::to_bits),
                one.map(f64::to_bits),
                "row {r}"
            );
        }
    }
}
