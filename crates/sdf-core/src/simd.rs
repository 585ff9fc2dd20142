//! The processor-specific code of the crate in one place: the CPU level, detected once, the
//! `#[target_feature]` wrappers that compile the portable kernels for it, and the few
//! kernels written in intrinsics. Every path does the same operations in the same order
//! (multiply-adds are explicit `mul_add`), so every level gives the same bits.

use crate::field::{Batch, FieldParams, LANES, Segment};
use crate::geom::Position;
use crate::texture::{Entry, Sample, Texture};
#[cfg(target_arch = "x86_64")]
use glam::Vec2;
use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// What the processor offers beyond the baseline target (SSE2 on x86-64).
// Only x86-64 has levels above the baseline.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) enum Level {
    /// The baseline: portable code, plus SSE2 on x86-64.
    Baseline,
    /// AVX2 and FMA: the lane loops run 8 wide.
    Avx2,
    /// AVX2, FMA and AVX-512 F and VL: still 8 lanes, but 32 vector registers instead of
    /// 16, so that the kernel's and the finishing's accumulators and constants stay in
    /// registers (Valgrind does not offer AVX-512, so instruction counts show the AVX2 path).
    Avx512,
}

/// The processor's [`Level`], detected on the first call.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[inline]
pub(crate) fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(detect)
}

fn detect() -> Level {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        return if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512vl") {
            Level::Avx512
        } else {
            Level::Avx2
        };
    }
    Level::Baseline
}

/// [`crate::field::for_each_term_many`]'s kernel compiled for [`Level::Avx512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
pub(crate) fn for_each_term_avx512<'a, P: Position, T: Copy>(
    batches: &[Batch],
    primitives: impl IntoIterator<Item = (&'a Segment<P>, T)>,
    params: &FieldParams,
    windowed: bool,
    sink: impl FnMut(T, usize, &[f32; LANES]),
) {
    crate::field::for_each_term_portable::<P, T, true>(batches, primitives, params, windowed, sink)
}

/// [`crate::field::for_each_term_many`]'s kernel compiled for [`Level::Avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn for_each_term_avx2<'a, P: Position, T: Copy>(
    batches: &[Batch],
    primitives: impl IntoIterator<Item = (&'a Segment<P>, T)>,
    params: &FieldParams,
    windowed: bool,
    sink: impl FnMut(T, usize, &[f32; LANES]),
) {
    crate::field::for_each_term_portable::<P, T, true>(batches, primitives, params, windowed, sink)
}

/// The texture's fast evaluator compiled for [`Level::Avx512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
pub(crate) fn fast_many_avx512<P: Position>(
    texture: &Texture<P>,
    batches: &[Batch],
    face: u32,
    sink: impl FnMut(usize, usize, &Sample),
    sums: &mut Vec<[f32; LANES]>,
    entries: &mut Vec<Entry>,
) {
    texture.fast_many_in(batches, face, sink, sums, entries)
}

/// The texture's fast evaluator compiled for [`Level::Avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn fast_many_avx2<P: Position>(
    texture: &Texture<P>,
    batches: &[Batch],
    face: u32,
    sink: impl FnMut(usize, usize, &Sample),
    sums: &mut Vec<[f32; LANES]>,
    entries: &mut Vec<Entry>,
) {
    texture.fast_many_in(batches, face, sink, sums, entries)
}

/// The sign bits of `d² − (radius + r)²` for 8 bounding circles (`centre` coordinate-major,
/// `r` their radii) against a segment's window (centre `at`), in explicit 8-wide AVX (LLVM builds the
/// plain loop from 4-wide halves), with the same operations per lane as the portable
/// `Bounds::hits`, so the same bits. The first square is a plain product: `d·d + 0` is
/// `d·d` (never −0).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) fn window_hits_avx2<P: Position>(
    centre: &[[f32; LANES]; 3],
    r: &[f32; LANES],
    at: P,
    radius: f32,
) -> u32 {
    // SAFETY (loads): each row holds LANES = 8 values.
    let row = |k: usize| unsafe { _mm256_loadu_ps(centre[k].as_ptr()) };
    let d = _mm256_sub_ps(row(0), _mm256_set1_ps(at.coord(0)));
    let mut d2 = _mm256_mul_ps(d, d);
    for k in 1..P::DIM {
        let d = _mm256_sub_ps(row(k), _mm256_set1_ps(at.coord(k)));
        d2 = _mm256_fmadd_ps(d, d, d2);
    }
    // SAFETY: as above.
    let r = unsafe { _mm256_loadu_ps(r.as_ptr()) };
    let reach = _mm256_add_ps(_mm256_set1_ps(radius), r);
    _mm256_movemask_ps(_mm256_sub_ps(d2, _mm256_mul_ps(reach, reach))) as u32
}

/// The sign bits of 8 values as a mask: SSE's move-mask, two instructions (the portable
/// shift-and-or reduction compiles to a dozen).
#[inline(always)]
pub(crate) fn sign_bits(x: &[f32; 8]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE is part of x86_64; the loads read 4 + 4 values of the array.
        unsafe {
            let lo = _mm_movemask_ps(_mm_loadu_ps(x.as_ptr()));
            let hi = _mm_movemask_ps(_mm_loadu_ps(x.as_ptr().add(4)));
            (lo | hi << 4) as u32
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.iter()
            .enumerate()
            .fold(0, |a, (j, v)| a | (v.to_bits() >> 31) << j)
    }
}

/// The least and greatest of 8 values (pixel centres: finite and positive, so the order of
/// the comparisons is immaterial), as a tree of SSE steps: LLVM built the plain-Rust tree
/// from shuffled scalars.
#[inline(always)]
pub(crate) fn min_max8(c: &[f32; LANES]) -> (f32, f32) {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE is part of x86_64; the loads read 4 + 4 values of the array.
        unsafe {
            let (a, b) = (_mm_loadu_ps(c.as_ptr()), _mm_loadu_ps(c.as_ptr().add(4)));
            let (lo, hi) = (_mm_min_ps(a, b), _mm_max_ps(a, b));
            let (lo, hi) = (
                _mm_min_ps(lo, _mm_movehl_ps(lo, lo)),
                _mm_max_ps(hi, _mm_movehl_ps(hi, hi)),
            );
            let (lo, hi) = (
                _mm_min_ss(lo, _mm_shuffle_ps(lo, lo, 1)),
                _mm_max_ss(hi, _mm_shuffle_ps(hi, hi, 1)),
            );
            (_mm_cvtss_f32(lo), _mm_cvtss_f32(hi))
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let lo = c
            .iter()
            .fold(f32::INFINITY, |a, &b| if b < a { b } else { a });
        let hi = c
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
        (lo, hi)
    }
}

/// The spans `first[r]..=last[r]` of a strip's (up to) 4 rows, side by side in one vector:
/// which rows cover a column is one comparison of the column against all four.
pub(crate) struct Rows {
    #[cfg(target_arch = "x86_64")]
    first: __m128i,
    #[cfg(target_arch = "x86_64")]
    last: __m128i,
    #[cfg(not(target_arch = "x86_64"))]
    spans: ([i32; 4], [i32; 4]),
}

impl Rows {
    #[inline(always)]
    pub(crate) fn new(first: [i32; 4], last: [i32; 4]) -> Rows {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE2 is part of x86_64.
            let v = |a: [i32; 4]| unsafe { _mm_setr_epi32(a[0], a[1], a[2], a[3]) };
            Rows {
                first: v(first),
                last: v(last),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Rows {
            spans: (first, last),
        }
    }

    /// Bit `r` set: row `r` covers column `x` (`x` below 2³¹).
    #[inline(always)]
    pub(crate) fn at(&self, x: i32) -> u32 {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE2 is part of x86_64.
            let outside = unsafe {
                let x = _mm_set1_epi32(x);
                let out = _mm_or_si128(
                    _mm_cmpgt_epi32(self.first, x),
                    _mm_cmpgt_epi32(x, self.last),
                );
                _mm_movemask_ps(_mm_castsi128_ps(out)) as u32
            };
            !outside & 0xF
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let (first, last) = &self.spans;
            (0..4).fold(0, |m, r| m | ((first[r] <= x && x <= last[r]) as u32) << r)
        }
    }
}

/// `crate::flat`'s `edge_rows` with the three edges side by side in SSE2 lanes (and a
/// fourth that bounds nothing): per row a few vector operations instead of a branch, a
/// division and a rounding per edge, giving exactly the same spans (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
pub(crate) fn edge_rows_sse2(
    edges: &[(f32, f32, f32); 3],
    [ylo, yhi]: [u32; 2],
    [xlo, xhi]: [f32; 2],
    spans: &mut Vec<(u32, u32, u32)>,
) {
    let lanes =
        |f: fn(&(f32, f32, f32)) -> f32| _mm_setr_ps(f(&edges[0]), f(&edges[1]), f(&edges[2]), 0.0);
    let (a, c0, c1) = (lanes(|e| e.0), lanes(|e| e.1), lanes(|e| e.2));
    let (zero, one) = (_mm_setzero_ps(), _mm_set1_ps(1.0));
    let (left, right, flat) = (
        _mm_cmpgt_ps(a, zero),
        _mm_cmplt_ps(a, zero),
        _mm_cmpeq_ps(a, zero),
    );
    // Where A = 0 the quotient is not used; dividing by 1 keeps it finite.
    let div = _mm_or_ps(_mm_andnot_ps(flat, a), _mm_and_ps(flat, one));
    let (neg_inf, pos_inf) = (_mm_set1_ps(f32::NEG_INFINITY), _mm_set1_ps(f32::INFINITY));
    // Truncation turns values beyond i32 into i32::MIN where `as i32` saturates: clamped
    // first, they agree wherever it matters (beyond ±2³¹ the span is empty or unbounded on
    // that side either way, as in `ceil` and `floor`).
    let (vmin, vmax) = (_mm_set1_ps(-2_147_483_648.0), _mm_set1_ps(2_147_483_520.0));
    let (box_lo, box_hi) = (_mm_set_ss(xlo), _mm_set_ss(xhi));
    for y in ylo..=yhi {
        let py = _mm_set1_ps(y as f32 + 0.5);
        let b = _mm_add_ps(_mm_mul_ps(c1, py), c0);
        let v = _mm_sub_ps(
            _mm_div_ps(_mm_xor_ps(b, _mm_set1_ps(-0.0)), div),
            _mm_set1_ps(0.5),
        );
        let v = _mm_min_ps(_mm_max_ps(v, vmin), vmax);
        let t = _mm_cvtepi32_ps(_mm_cvttps_epi32(v));
        let up = _mm_add_ps(t, _mm_and_ps(_mm_cmplt_ps(t, v), one));
        let down = _mm_sub_ps(t, _mm_and_ps(_mm_cmpgt_ps(t, v), one));
        let lo = _mm_or_ps(_mm_and_ps(left, up), _mm_andnot_ps(left, neg_inf));
        let hi = _mm_or_ps(_mm_and_ps(right, down), _mm_andnot_ps(right, pos_inf));
        let cut = _mm_movemask_ps(_mm_and_ps(flat, _mm_cmplt_ps(b, zero)));
        // Maximum and minimum over the lanes and the box (no NaN or −0 occurs, so the order
        // is immaterial).
        let lo = _mm_max_ps(lo, _mm_movehl_ps(lo, lo));
        let lo = _mm_max_ss(_mm_max_ss(lo, _mm_shuffle_ps(lo, lo, 1)), box_lo);
        let hi = _mm_min_ps(hi, _mm_movehl_ps(hi, hi));
        let hi = _mm_min_ss(_mm_min_ss(hi, _mm_shuffle_ps(hi, hi, 1)), box_hi);
        let (x0, x1) = (_mm_cvtss_f32(lo), _mm_cvtss_f32(hi));
        if cut == 0 && x1 >= x0 {
            // Whole numbers within the box's columns (0 to width − 1), so the plain
            // truncation gives what the saturating `as u32` would, without its range checks.
            spans.push((y, _mm_cvttss_si32(lo) as u32, _mm_cvttss_si32(hi) as u32));
        }
    }
}

/// Bit `j` set when cell `i + j` (`j < 4`) of a Poisson grid holds a point nearer to `q`
/// than `√r2`, by the same arithmetic as `(q − p).length_squared() < r2`: `dx·dx + dy·dy`,
/// in that order.
///
/// # Safety
/// `i + 4 ≤ xs.len()` and `i + 4 ≤ ys.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn near4(q: Vec2, r2: f32, xs: &[f32], ys: &[f32], i: usize) -> u32 {
    // SAFETY: in bounds by the caller's promise; SSE2 is part of every x86_64 target.
    unsafe {
        let dx = _mm_sub_ps(_mm_set1_ps(q.x), _mm_loadu_ps(xs.as_ptr().add(i)));
        let dy = _mm_sub_ps(_mm_set1_ps(q.y), _mm_loadu_ps(ys.as_ptr().add(i)));
        let d2 = _mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy));
        _mm_movemask_ps(_mm_cmplt_ps(d2, _mm_set1_ps(r2))) as u32
    }
}

/// Bit `j` set when cell `i + j` (`j < 4`) holds a point (a finite x).
///
/// # Safety
/// `i + 4 ≤ xs.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn occupied4(xs: &[f32], i: usize) -> u32 {
    // SAFETY: in bounds by the caller's promise; SSE2 is part of every x86_64 target.
    unsafe {
        let x = _mm_loadu_ps(xs.as_ptr().add(i));
        let abs = _mm_andnot_ps(_mm_set1_ps(-0.0), x);
        _mm_movemask_ps(_mm_cmplt_ps(abs, _mm_set1_ps(f32::INFINITY))) as u32
    }
}

/// `h·(cos − sin, cos + sin)` turned by `q` quarter turns (`q < 4`; `crate::points`'
/// `unit_vector`), without a branch (on a random quadrant, mispredicted three times in
/// four): swapping x and y, as perp does, is negating sin (cos − (−sin) = cos + sin
/// exactly), and negating is flipping the sign bit, so the quadrant only picks sign masks.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn rotate_by_quadrant(h: f32, sin: f32, cos: f32, q: usize) -> Vec2 {
    #[repr(align(16))]
    struct Signs([[f32; 4]; 4]);
    // Per quadrant, the signs of sin in (x, y) = h·(cos + sin·sx, cos + sin·sy)…
    static SIN: Signs = Signs([
        [-0.0, 0.0, 0.0, 0.0],
        [0.0, -0.0, 0.0, 0.0],
        [-0.0, 0.0, 0.0, 0.0],
        [0.0, -0.0, 0.0, 0.0],
    ]);
    // … and of the result: v, perp(v) = (−y, x), −v, −perp(v) = (y, −x).
    static OUT: Signs = Signs([
        [0.0, 0.0, 0.0, 0.0],
        [-0.0, 0.0, 0.0, 0.0],
        [-0.0, -0.0, 0.0, 0.0],
        [0.0, -0.0, 0.0, 0.0],
    ]);
    // SAFETY: SSE is part of every x86_64 target; the tables are 16-byte aligned.
    unsafe {
        let sin = _mm_xor_ps(_mm_set1_ps(sin), _mm_load_ps(SIN.0[q].as_ptr()));
        let v = _mm_mul_ps(_mm_set1_ps(h), _mm_add_ps(_mm_set1_ps(cos), sin));
        let v = _mm_xor_ps(v, _mm_load_ps(OUT.0[q].as_ptr()));
        Vec2::new(_mm_cvtss_f32(v), _mm_cvtss_f32(_mm_shuffle_ps::<1>(v, v)))
    }
}

/// The Taylor series of `(sin a, cos a)` to a⁷ and a⁸ (`crate::points`' portable
/// `sin_cos_series`), both series side by side in one register: the same operations in the same order,
/// so the same bits (sin's series, a term shorter, starts with a²·0 + c = c exactly).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn sin_cos_series(a: f32) -> (f32, f32) {
    // SAFETY: SSE is part of every x86_64 target.
    unsafe {
        let a2 = _mm_set1_ps(a * a);
        let step = |s, c_sin: f32, c_cos: f32| {
            _mm_add_ps(_mm_setr_ps(c_sin, c_cos, 0.0, 0.0), _mm_mul_ps(a2, s))
        };
        let s = _mm_setr_ps(0.0, 1.0 / 40320.0, 0.0, 0.0);
        let s = step(s, -1.0 / 5040.0, -1.0 / 720.0);
        let s = step(s, 1.0 / 120.0, 1.0 / 24.0);
        let s = step(s, -1.0 / 6.0, -0.5);
        let s = step(s, 1.0, 1.0);
        let sin = a * _mm_cvtss_f32(s);
        (sin, _mm_cvtss_f32(_mm_shuffle_ps::<1>(s, s)))
    }
}

/// `t as i32` for `|t| < 2³¹`, without the saturation `as` adds for other values (there the
/// result is unspecified, but no undefined behaviour).
#[inline(always)]
pub(crate) fn trunc_small(t: f32) -> i32 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE is part of every x86_64 target.
        unsafe { _mm_cvttss_si32(_mm_set_ss(t)) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        t as i32
    }
}
