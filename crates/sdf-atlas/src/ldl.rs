//! Direct solve of the LSCM system: sparse `L D Lᴴ` factorisation (the up-looking algorithm
//! of Davis's LDL) of the complex Hermitian matrix, in a nested-dissection order found by
//! bisecting the chart's planar projection.
//!
//! On a chart of `n` vertices the factor costs about `n^1.5` operations with a small
//! constant, where Jacobi-preconditioned conjugate gradients need about `√n` sweeps of the
//! whole matrix to converge to 1e-6: at 2,000 vertices that is several times slower. The
//! factorisation has no tolerance: the answer is the exact minimiser (up to rounding).

use glam::DVec2;

use crate::lscm::BlockMatrix;
use crate::mesh::NONE;

/// Complex product, numbers as `(re, im)`.
#[inline(always)]
fn mul(a: DVec2, b: DVec2) -> DVec2 {
    DVec2::new(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x)
}

#[inline(always)]
fn conj(a: DVec2) -> DVec2 {
    DVec2::new(a.x, -a.y)
}

/// Entry `k` of the matrix as a complex number: the block `[[d, -s], [s, d]]` acts on
/// `u + iv` as `d + is`.
#[inline(always)]
fn entry(m: &BlockMatrix, k: usize) -> DVec2 {
    let [d, _, _, s] = m.val[k];
    DVec2::new(d, s)
}

/// Leaves of the dissection: ordered as they come.
const LEAF: usize = 32;

/// Nested dissection: the vertices of `verts` split at the median of the longer side of
/// their bounding box; the left ones with a neighbour on the right are the separator and go
/// last, after both halves (each ordered the same way).
fn dissect(
    verts: &mut [u32],
    m: &BlockMatrix,
    coords: &[DVec2],
    mark: &mut [u32],
    stamp: &mut u32,
    out: &mut Vec<u32>,
) {
    if verts.len() <= LEAF {
        out.extend_from_slice(verts);
        return;
    }
    let (lo, hi) = verts.iter().fold((DVec2::MAX, DVec2::MIN), |(lo, hi), &v| {
        let p = coords[v as usize];
        (lo.min(p), hi.max(p))
    });
    let axis = usize::from(hi.y - lo.y > hi.x - lo.x);
    let mid = verts.len() / 2;
    verts.select_nth_unstable_by(mid, |&a, &b| {
        let (pa, pb) = (coords[a as usize][axis], coords[b as usize][axis]);
        pa.total_cmp(&pb).then(a.cmp(&b))
    });
    *stamp += 1;
    let s = *stamp;
    let (left, right) = verts.split_at_mut(mid);
    for &v in right.iter() {
        mark[v as usize] = s;
    }
    let mut separator = Vec::new();
    let mut inner = 0;
    for i in 0..left.len() {
        let v = left[i] as usize;
        let row = m.start[v] as usize..m.start[v + 1] as usize;
        if m.col[row].iter().any(|&c| mark[c as usize] == s) {
            separator.push(v as u32);
        } else {
            left[inner] = v as u32;
            inner += 1;
        }
    }
    dissect(&mut left[..inner], m, coords, mark, stamp, out);
    dissect(right, m, coords, mark, stamp, out);
    out.extend_from_slice(&separator);
}

/// Minimises the LSCM energy with the `pinned` vertices fixed at their values in `x`;
/// the other entries of `x` (the planar projection) only steer the ordering. Returns false,
/// leaving `x` untouched, if the system is not positive definite (a part of the chart
/// without a pinned vertex), for the caller to fall back on.
pub(crate) fn solve(m: &BlockMatrix, x: &mut [DVec2], pinned: &[usize]) -> bool {
    let n = x.len();
    let mut free = vec![true; n];
    for &p in pinned {
        free[p] = false;
    }
    let mut verts: Vec<u32> = (0..n as u32).filter(|&v| free[v as usize]).collect();
    let nf = verts.len();
    let mut perm = Vec::with_capacity(nf);
    let mut mark = vec![0u32; n];
    dissect(&mut verts, m, x, &mut mark, &mut 0, &mut perm);
    let mut pinv = vec![NONE; n];
    for (k, &v) in perm.iter().enumerate() {
        pinv[v as usize] = k as u32;
    }
    // Upper triangle of the permuted matrix, column `k`: entries `(i, k)`, `i <= k`, of
    // original row `perm[k]` (Hermitian: `A(i, k) = conj(A(k, i))`).
    let (perm, pinv) = (&perm, &pinv);
    let column = |k: usize| {
        let v = perm[k] as usize;
        (m.start[v] as usize..m.start[v + 1] as usize).filter_map(move |p| {
            let i = pinv[m.col[p] as usize];
            (i != NONE && i as usize <= k).then_some((i as usize, p))
        })
    };

    // Symbolic: elimination tree and column counts of L.
    let mut parent = vec![NONE; nf];
    let mut flag = vec![NONE; nf];
    let mut count = vec![0u32; nf];
    for k in 0..nf {
        flag[k] = k as u32;
        for (mut i, _) in column(k) {
            while flag[i] != k as u32 {
                if parent[i] == NONE {
                    parent[i] = k as u32;
                }
                count[i] += 1;
                flag[i] = k as u32;
                i = parent[i] as usize;
            }
        }
    }
    let mut lp = vec![0usize; nf + 1];
    for k in 0..nf {
        lp[k + 1] = lp[k] + count[k] as usize;
    }

    // Numeric: row k of L from a sparse triangular solve along the tree.
    let mut li = vec![0u32; lp[nf]];
    let mut lx = vec![DVec2::ZERO; lp[nf]];
    let mut d = vec![0.0f64; nf];
    let mut y = vec![DVec2::ZERO; nf];
    let mut pattern = vec![0u32; nf];
    let mut filled = vec![0usize; nf];
    for k in 0..nf {
        let mut top = nf;
        flag[k] = k as u32;
        let mut diag = 0.0;
        for (i, p) in column(k) {
            if i == k {
                diag = m.val[p][0];
                continue;
            }
            y[i] += conj(entry(m, p));
            let mut len = 0;
            let mut i = i;
            while flag[i] != k as u32 {
                pattern[len] = i as u32;
                len += 1;
                flag[i] = k as u32;
                i = parent[i] as usize;
            }
            while len > 0 {
                len -= 1;
                top -= 1;
                pattern[top] = pattern[len];
            }
        }
        let mut dk = diag;
        for &i in &pattern[top..nf] {
            let i = i as usize;
            let yi = y[i];
            y[i] = DVec2::ZERO;
            let (a, b) = (lp[i], lp[i] + filled[i]);
            for (&r, &l) in li[a..b].iter().zip(&lx[a..b]) {
                y[r as usize] -= mul(l, yi);
            }
            let l = conj(yi) / d[i];
            dk -= l.x * yi.x - l.y * yi.y;
            li[b] = k as u32;
            lx[b] = l;
            filled[i] += 1;
        }
        // Not positive definite, or too close to singular to trust (NaN included).
        if dk.partial_cmp(&(1e-12 * diag)) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        d[k] = dk;
    }

    // Right-hand side: the pinned vertices' pull on the free ones.
    let mut b = vec![DVec2::ZERO; nf];
    for (k, bk) in b.iter_mut().enumerate() {
        let v = perm[k] as usize;
        for p in m.start[v] as usize..m.start[v + 1] as usize {
            let c = m.col[p] as usize;
            if !free[c] {
                *bk -= mul(entry(m, p), x[c]);
            }
        }
    }
    for j in 0..nf {
        let bj = b[j];
        for p in lp[j]..lp[j + 1] {
            b[li[p] as usize] -= mul(lx[p], bj);
        }
    }
    for (bj, dj) in b.iter_mut().zip(&d) {
        *bj /= *dj;
    }
    for j in (0..nf).rev() {
        let mut s = b[j];
        for p in lp[j]..lp[j + 1] {
            s -= mul(conj(lx[p]), b[li[p] as usize]);
        }
        b[j] = s;
    }
    if b.iter().any(|v| !v.is_finite()) {
        return false;
    }
    for (k, &v) in perm.iter().enumerate() {
        x[v as usize] = b[k];
    }
    true
}
