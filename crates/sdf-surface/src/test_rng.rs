//! The unit tests' small random numbers: Marsaglia's xorshift32, seeded, the same sequence
//! on every machine.

/// Successive xorshift32 states after `seed` (non-zero).
pub(crate) fn xorshift(seed: u32) -> impl FnMut() -> u32 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state
    }
}

/// [`xorshift`]'s states as fractions of `u32::MAX`, in [0, 1].
pub(crate) fn unit(seed: u32) -> impl FnMut() -> f32 {
    let mut next = xorshift(seed);
    move || next() as f32 / u32::MAX as f32
}
