//! Counter-based random numbers: every value is a hash of (seed, pixel, sample, dimension).
//!
//! Why not a stateful stream: a path that ends early (or takes another branch) would shift every
//! later random number. With explicit dimensions each bounce reads fixed slots
//! ([`DIMS_PER_BOUNCE`]), so two renders with the same seed make the same sampling decisions
//! wherever their textures agree, and the image does not depend on how rows are scheduled.

/// Dimensions used by the camera (pixel jitter).
pub const CAMERA_DIMS: u32 = 2;
/// Dimensions reserved per bounce: lobe choice, 2 for the direction, Russian roulette, spare.
pub const DIMS_PER_BOUNCE: u32 = 6;

/// SplitMix64 finaliser: a good 64-bit mixer, cheap enough to call per random number.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A pbrt-style sampler handing out `[0, 1)` values for one (pixel, sample) at a time.
#[derive(Clone, Debug)]
pub struct Sampler {
    seed: u64,
    key: u64,
    dim: u32,
}

impl Sampler {
    /// A sampler whose every sequence depends only on `seed` and the (pixel, sample, dimension) it
    /// is asked for.
    pub fn new(seed: u64) -> Self {
        Sampler {
            seed: mix64(seed ^ 0x5DF_5EED),
            key: 0,
            dim: 0,
        }
    }

    /// Start the sequence of sample `index` of pixel `pixel` (row-major pixel index).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: u64, index: u64) {
        self.key = mix64(self.seed ^ mix64(pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index));
        self.dim = 0;
    }

    /// Jump to a fixed dimension (e.g. the first slot of a bounce).
    #[inline]
    pub fn set_dimension(&mut self, dim: u32) {
        self.dim = dim;
    }

    /// Next value in `[0, 1)`, 24 bits so it is exactly representable as `f32` and never 1.0.
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let z = mix64(
            self.key
                .wrapping_add((self.dim as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03)),
        );
        self.dim += 1;
        (z >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Two values of [`Sampler::get_1d`].
    #[inline]
    pub fn get_2d(&mut self) -> [f32; 2] {
        [self.get_1d(), self.get_1d()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_and_repeatable() {
        let mut s = Sampler::new(7);
        let mut sum = 0.0f64;
        let n = 100_000;
        for i in 0..n {
            s.start_pixel_sample(i, 0);
            let u = s.get_1d();
            assert!((0.0..1.0).contains(&u));
            sum += u as f64;
        }
        assert!((sum / n as f64 - 0.5).abs() < 0.005);
        let mut a = Sampler::new(3);
        let mut b = Sampler::new(3);
        a.start_pixel_sample(11, 5);
        b.start_pixel_sample(11, 5);
        b.get_1d();
        b.set_dimension(0);
        assert_eq!(a.get_1d(), b.get_1d());
    }
}
