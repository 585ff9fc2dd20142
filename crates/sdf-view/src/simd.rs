//! Every SIMD intrinsic and `#[target_feature]` function of sdf-view, and the CPU level,
//! detected once per process.
//!
//! The algorithms stay in their own modules (the CWBVH walk in [`crate::traverse`]) and are
//! `#[inline(always)]`, so the wrappers here compile them with the extra instruction sets.

use std::sync::OnceLock;

use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;

use crate::traverse::PackedTriangle;

/// What the CPU can run beyond the x86-64 baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Baseline only: obvhs' own traversal.
    Portable,
    /// AVX2 with FMA, POPCNT, LZCNT, BMI1 and BMI2: the 8-wide node test.
    Avx2,
}

/// This CPU's level, detected on first use.
pub fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(detect)
}

fn detect() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        // Every AVX2 CPU so far has the bit-manipulation sets too (Haswell, Zen), but each
        // is checked: the walk's popcount and leading-zero counts compile to single
        // instructions only with them.
        if is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && is_x86_feature_detected!("popcnt")
            && is_x86_feature_detected!("lzcnt")
            && is_x86_feature_detected!("bmi1")
            && is_x86_feature_detected!("bmi2")
        {
            return Level::Avx2;
        }
    }
    Level::Portable
}

/// Closest hit `(primitive in BVH order, t)` with `t <= ray.tmax`, or `None`.
///
/// # Safety
/// [`level`] must be [`Level::Avx2`]; `tris` is in BVH primitive order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,popcnt,lzcnt,bmi1,bmi2")]
pub unsafe fn closest_hit_avx2(
    bvh: &CwBvh,
    tris: &[PackedTriangle],
    ray: &Ray,
) -> Option<(u32, f32)> {
    // SAFETY: this function's features are the ones `node_hits` needs.
    unsafe { crate::traverse::closest_hit(bvh, tris, ray) }
}

/// Whether anything is hit at `t <= ray.tmax` (stops at the first hit found).
///
/// # Safety
/// As [`closest_hit_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,popcnt,lzcnt,bmi1,bmi2")]
pub unsafe fn any_hit_avx2(bvh: &CwBvh, tris: &[PackedTriangle], ray: &Ray) -> bool {
    // SAFETY: as in `closest_hit_avx2`.
    unsafe { crate::traverse::any_hit(bvh, tris, ray) }
}

/// Ask for the cache line at `p` (no architectural effect).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn prefetch<T>(p: &T) {
    // SAFETY: `_mm_prefetch` is SSE (x86-64 baseline) and only a hint; any address is fine.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            p as *const T as *const i8,
        )
    };
}

/// obvhs' node hit mask for eight children at once: internal children hit set bit
/// `24 + priority`, leaf children their unary primitive-count bits at the primitive offset.
/// `scale` and `offset` are the ray's per-axis plane transform, `planes` the byte offsets of
/// each axis' (near, far) plane arrays in the node.
///
/// # Safety
/// The CPU must have AVX2 and FMA (inlined only into [`closest_hit_avx2`] and
/// [`any_hit_avx2`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub unsafe fn node_hits(
    node: &obvhs::cwbvh::node::CwBvhNode,
    scale: [f32; 3],
    offset: [f32; 3],
    tmax: f32,
    oct_inv4: u32,
    planes: &[(usize, usize); 3],
) -> u32 {
    use std::arch::x86_64::*;
    let base = node as *const _ as *const u8;
    // SAFETY: the CPU has AVX2 and FMA (this function's contract); every load reads 8 bytes
    // at an offset the compile-time assertions in `traverse` keep inside the 80-byte node.
    unsafe {
        // Eight quantised planes (u8) to f32, at byte offset `at` of the node.
        let load = |at: usize| {
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
                base.add(at) as *const __m128i
            )))
        };
        let axis = |a: usize| {
            let (s, o) = (_mm256_set1_ps(scale[a]), _mm256_set1_ps(offset[a]));
            let (n, f) = planes[a];
            (
                _mm256_fmadd_ps(load(n), s, o),
                _mm256_fmadd_ps(load(f), s, o),
            )
        };
        let (nx, fx) = axis(0);
        let (ny, fy) = axis(1);
        let (nz, fz) = axis(2);
        let tmin = _mm256_max_ps(
            _mm256_max_ps(nx, ny),
            _mm256_max_ps(nz, _mm256_setzero_ps()),
        );
        let tfar = _mm256_min_ps(
            _mm256_min_ps(fx, fy),
            _mm256_min_ps(fz, _mm256_set1_ps(tmax)),
        );
        let hit = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(tmin, tfar));

        // obvhs' `get_child_and_index_bits`, eight children at once: `meta >> 5` is the
        // unary primitive count of a leaf (1 for an internal child), the low 5 bits its
        // primitive offset, or 24 + slot for an internal child, whose slot is XORed with the
        // octant so children come out in near-to-far order.
        let meta = _mm256_cvtepu8_epi32(_mm_loadl_epi64(base.add(24) as *const __m128i));
        let low = _mm256_and_si256(meta, _mm256_set1_epi32(0x1f));
        let inner = _mm256_cmpgt_epi32(low, _mm256_set1_epi32(23));
        let oct = _mm256_set1_epi32((oct_inv4 & 0x7) as i32);
        let index = _mm256_xor_si256(low, _mm256_and_si256(inner, oct));
        let bits = _mm256_srli_epi32::<5>(meta);
        let m = _mm256_and_si256(_mm256_sllv_epi32(bits, index), hit);
        let m = _mm_or_si128(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
        let m = _mm_or_si128(m, _mm_shuffle_epi32::<0b01_00_11_10>(m));
        let m = _mm_or_si128(m, _mm_shuffle_epi32::<0b10_11_00_01>(m));
        _mm_cvtsi128_si32(m) as u32
    }
}
