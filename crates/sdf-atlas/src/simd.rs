//! Every SIMD intrinsic and `#[target_feature]` function of sdf-atlas, and the CPU level,
//! detected once per process.
//!
//! Today that is one kernel, the LSCM solver's matrix-vector product ([`mul_avx`]); its
//! portable form and the matrix stay in [`crate::lscm`].

use std::sync::OnceLock;

use glam::DVec2;

use crate::lscm::BlockMatrix;

/// What the CPU can run beyond the x86-64 baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Level {
    /// Baseline only.
    Portable,
    /// AVX: two matrix rows per 256-bit register.
    Avx,
}

/// This CPU's level, detected on first use.
pub(crate) fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            return Level::Avx;
        }
        Level::Portable
    })
}

/// [`BlockMatrix::mul`] two rows at a time, one in each half of a 256-bit register. Each row
/// still sums its entries in order with the same operations, so the result is the same
/// to the bit.
///
/// # Safety
/// [`level`] must be [`Level::Avx`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
pub(crate) unsafe fn mul_avx(m: &BlockMatrix, x: &[DVec2], y: &mut [DVec2]) {
    use std::arch::x86_64::*;
    let pair = |v: &[f64; 2], w: &[f64; 2]| {
        // SAFETY: both are two readable f64s; AVX is enabled for this function.
        unsafe {
            _mm256_insertf128_pd(
                _mm256_castpd128_pd256(_mm_loadu_pd(v.as_ptr())),
                _mm_loadu_pd(w.as_ptr()),
                1,
            )
        }
    };
    let n = y.len();
    for r in (0..n - n % 2).step_by(2) {
        let (a, b) = (m.start[r] as usize, m.start[r + 1] as usize);
        let c = m.start[r + 2] as usize;
        let both = (b - a).min(c - b);
        // Lanes: row r (u, v), row r + 1 (u, v).
        let mut acc = _mm256_setzero_pd();
        let first = m.col[a..a + both].iter().zip(&m.val[a..a + both]);
        let second = m.col[b..b + both].iter().zip(&m.val[b..b + both]);
        for ((&ca, ea), (&cb, eb)) in first.zip(second) {
            let v = pair(x[ca as usize].as_ref(), x[cb as usize].as_ref());
            let d = pair(&[ea[0], ea[1]], &[eb[0], eb[1]]);
            let s = pair(&[ea[2], ea[3]], &[eb[2], eb[3]]);
            let re = _mm256_mul_pd(d, v);
            let im = _mm256_mul_pd(s, _mm256_permute_pd(v, 0b0101));
            acc = _mm256_add_pd(acc, _mm256_add_pd(re, im));
        }
        let mut lanes = [0.0f64; 4];
        // SAFETY: four writable f64s; AVX is enabled for this function.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), acc) };
        y[r] = DVec2::from_array(m.row_tail(x, r, both, [lanes[0], lanes[1]]));
        y[r + 1] = DVec2::from_array(m.row_tail(x, r + 1, both, [lanes[2], lanes[3]]));
    }
    if n % 2 == 1 {
        y[n - 1] = DVec2::from_array(m.row_tail(x, n - 1, 0, [0.0; 2]));
    }
}
