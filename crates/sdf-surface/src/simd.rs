//! The processor-specific code of the crate in one place: the CPU level, detected once, and
//! the kernels written in intrinsics. Each does the same IEEE operations in the same order
//! as the portable code beside its caller, so every level gives the same bits (tested).

use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
use glam::Vec3;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

#[cfg(target_arch = "x86_64")]
use crate::refine::LEAF;

/// Lanes of the graph's plane blocks.
#[cfg(target_arch = "x86_64")]
const LANES: usize = 8;

/// What the processor offers beyond the baseline target (SSE2 on x86-64).
// Only x86-64 has levels above the baseline.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) enum Level {
    /// The baseline: portable code, plus SSE2 on x86-64.
    Baseline,
    /// AVX2: eight bisection-tree descents side by side.
    Avx2,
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
    if is_x86_feature_detected!("avx2") {
        return Level::Avx2;
    }
    Level::Baseline
}

/// Descends the eight lanes from the tree entries `node` (leaves stay as they are) to
/// their leaves; `bary` follows, as `refine::step` computes it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn descend8(tree: &[u32], node: &mut [u32; 8], bary: &mut [[f32; 3]; 8]) {
    // SAFETY (all intrinsics): AVX2 is enabled for this function; loads and stores go
    // through arrays of exactly eight lanes; the gather reads `tree` only at entry 0
    // (for lanes at a leaf) or at children of inner entries, which lie inside `tree`.
    unsafe {
        let column = |k: usize| {
            _mm256_setr_ps(
                bary[0][k], bary[1][k], bary[2][k], bary[3][k], bary[4][k], bary[5][k], bary[6][k],
                bary[7][k],
            )
        };
        let (mut b0, mut b1, mut b2) = (column(0), column(1), column(2));
        let mut n = _mm256_loadu_si256(node.as_ptr().cast());
        let leaf = _mm256_set1_epi32(LEAF as i32);
        let zero = _mm256_setzero_si256();
        let one = _mm256_set1_epi32(1);
        let three = _mm256_set1_epi32(3);
        loop {
            let inner = _mm256_cmpeq_epi32(_mm256_and_si256(n, leaf), zero);
            if _mm256_movemask_epi8(inner) == 0 {
                break;
            }
            let k = _mm256_and_si256(n, three);
            let is0 = _mm256_castsi256_ps(_mm256_cmpeq_epi32(k, zero));
            let is1 = _mm256_castsi256_ps(_mm256_cmpeq_epi32(k, one));
            let pick = |on0: __m256, on1: __m256, on2: __m256| {
                _mm256_blendv_ps(_mm256_blendv_ps(on2, on1, is1), on0, is0)
            };
            let (x, y) = (pick(b1, b2, b0), pick(b2, b0, b1));
            let first = _mm256_cmp_ps::<_CMP_GE_OQ>(x, y);
            let (hi, lo) = (_mm256_max_ps(x, y), _mm256_min_ps(x, y));
            let (diff, twice) = (
                _mm256_sub_ps(hi, lo),
                _mm256_mul_ps(_mm256_set1_ps(2.0), lo),
            );
            let at_k1 = _mm256_blendv_ps(twice, diff, first);
            let at_k2 = _mm256_blendv_ps(diff, twice, first);
            let nb0 = pick(b0, at_k2, at_k1);
            let nb1 = pick(at_k1, b1, at_k2);
            let nb2 = pick(at_k2, at_k1, b2);
            // Child 1 where the first test failed; leaves read entry 0 and keep their own.
            let second = _mm256_andnot_si256(_mm256_castps_si256(first), one);
            let child = _mm256_add_epi32(_mm256_srli_epi32::<2>(n), second);
            let index = _mm256_and_si256(child, inner);
            let next = _mm256_i32gather_epi32::<4>(tree.as_ptr().cast(), index);
            n = _mm256_blendv_epi8(n, next, inner);
            let inner_ps = _mm256_castsi256_ps(inner);
            b0 = _mm256_blendv_ps(b0, nb0, inner_ps);
            b1 = _mm256_blendv_ps(b1, nb1, inner_ps);
            b2 = _mm256_blendv_ps(b2, nb2, inner_ps);
        }
        _mm256_storeu_si256(node.as_mut_ptr().cast(), n);
        let mut cols = [[0.0f32; 8]; 3];
        _mm256_storeu_ps(cols[0].as_mut_ptr(), b0);
        _mm256_storeu_ps(cols[1].as_mut_ptr(), b1);
        _mm256_storeu_ps(cols[2].as_mut_ptr(), b2);
        for (l, b) in bary.iter_mut().enumerate() {
            *b = [cols[0][l], cols[1][l], cols[2][l]];
        }
    }
}

/// The graph's `PlaneBlock::ranks` (`locate_rank` of `p` against 8 face planes given
/// component by component, `eps` its `LOCATE_EPS`) four lanes at a time with SSE2 (always
/// there on x86-64): the same operations in the same order, so the same bits. (`f32::min` returns the other
/// operand where one is NaN; `minps` returns the second, hence the blend.)
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn locate_ranks_sse2(
    [origin, gv, gw, n]: [&[[f32; LANES]; 3]; 4],
    p: Vec3,
    eps: f32,
) -> [u32; LANES] {
    let mut rank = [0u32; LANES];
    // SAFETY: SSE2 is part of x86-64, and every load and store below addresses four
    // lanes `at..at + 4 <= LANES` of an array.
    unsafe {
        let min = |a: __m128, b: __m128| {
            let b_nan = _mm_cmpunord_ps(b, b);
            _mm_or_ps(_mm_and_ps(b_nan, a), _mm_andnot_ps(b_nan, _mm_min_ps(a, b)))
        };
        for at in (0..LANES).step_by(4) {
            let load = |a: &[f32; LANES]| _mm_loadu_ps(a[at..at + 4].as_ptr());
            let d = [0, 1, 2].map(|c| _mm_sub_ps(_mm_set1_ps(p[c]), load(&origin[c])));
            let dot = |g: &[[f32; LANES]; 3]| {
                let xy = _mm_add_ps(_mm_mul_ps(d[0], load(&g[0])), _mm_mul_ps(d[1], load(&g[1])));
                _mm_add_ps(xy, _mm_mul_ps(d[2], load(&g[2])))
            };
            let (v, w, h) = (dot(gv), dot(gw), dot(n));
            let m = min(min(_mm_sub_ps(_mm_sub_ps(_mm_set1_ps(1.0), v), w), v), w);
            let eps = _mm_set1_ps(-eps);
            let (inside, outside) = (_mm_cmpge_ps(m, eps), _mm_cmplt_ps(m, eps));
            let h_abs = _mm_andnot_ps(_mm_set1_ps(-0.0), h);
            let all = _mm_castsi128_ps(_mm_set1_epi32(-1));
            let neither = _mm_andnot_ps(_mm_or_ps(inside, outside), all);
            let r = _mm_or_ps(
                _mm_or_ps(_mm_and_ps(inside, h_abs), _mm_and_ps(outside, m)),
                neither,
            );
            _mm_storeu_si128(rank[at..at + 4].as_mut_ptr().cast(), _mm_castps_si128(r));
        }
    }
    rank
}
