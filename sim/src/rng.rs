//! floe's random numbers, all from one family in one place.
//!
//! - [`SplitMix64`] (`rand_xoshiro`'s, Vigna's reference algorithm) is the sequential
//!   stream of the trainers (exploration, minibatches, episode draws) and of the network
//!   initialisation, seeded with [`SeedableRng::seed_from_u64`] (which uses the seed as the
//!   state as is).
//! - [`hash`], one SplitMix64 step from a given state, is the counter-based hash behind
//!   [`crate::noise`] (LIDAR noise, wheel slip, people, starts: a pure function of seed,
//!   stream, tick and index) and [`hash_pair`] the trainers' seed derivation.
//! - [`Pcg64Mcg`] (`rand_pcg`) is the stream the random-world generator draws from with
//!   `rand`'s uniform ranges ([`crate::random_world`]).
//!
//! Floats come from the top bits of [`Rng::next_u64`] through [`unit()`], [`symmetric`] and
//! [`below`] (never through `rand`'s `next_u32`-based conversions, which SplitMix64 computes
//! with a different finaliser): every value is the same on every platform and the same as
//! the numbers the shipped policies were trained with. The tests below pin the first
//! outputs of each stream.
//!
//! ```
//! use sim::rng::{Rng, SeedableRng, SplitMix64, below, hash, unit};
//! let mut a = SplitMix64::seed_from_u64(7);
//! let mut b = SplitMix64::seed_from_u64(7);
//! assert_eq!(a.next_u64(), b.next_u64());
//! assert!((0.0..1.0).contains(&unit(&mut a)));
//! assert!(below(&mut a, 5) < 5);
//! assert_eq!(hash(7), SplitMix64::seed_from_u64(7).next_u64());
//! ```

pub use rand::{Rng, SeedableRng};
pub use rand_pcg::Pcg64Mcg;
pub use rand_xoshiro::SplitMix64;

/// SplitMix64's increment (the golden ratio in 64-bit fixed point).
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// A bijective, well-mixing hash of a 64-bit word: the first output of a SplitMix64
/// whose state is `z`.
pub fn hash(z: u64) -> u64 {
    SplitMix64::seed_from_u64(z).next_u64()
}

/// A well-mixed hash of two words, asymmetric in them: `hash(a ^ b * GOLDEN_GAMMA)`.
pub fn hash_pair(a: u64, b: u64) -> u64 {
    hash(a ^ b.wrapping_mul(GOLDEN_GAMMA))
}

/// Uniform in `[0, 1)` from the top 24 bits of one draw.
pub fn unit(rng: &mut impl Rng) -> f32 {
    (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32
}

/// Uniform in `[-a, a)` from one draw.
pub fn symmetric(rng: &mut impl Rng, a: f32) -> f32 {
    (2.0 * unit(rng) - 1.0) * a
}

/// Uniform integer in `0..n` from the top 53 bits of one draw (`n = 0` gives 0).
pub fn below(rng: &mut impl Rng, n: usize) -> usize {
    ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    // The values below were computed with the hand-written generators these functions
    // replaced; they must never change (the shipped policies and evaluations depend on them).

    #[test]
    fn splitmix64_stream_is_pinned() {
        let mut r = SplitMix64::seed_from_u64(1);
        assert_eq!(r.next_u64(), 0x910a_2dec_8902_5cc1);
        assert_eq!(r.next_u64(), 0xbeeb_8da1_658e_ec67);
        assert_eq!(r.next_u64(), 0xf893_a2ee_fb32_555e);
    }

    #[test]
    fn float_and_integer_draws_are_pinned() {
        let mut r = SplitMix64::seed_from_u64(3);
        assert_eq!(symmetric(&mut r, 0.1).to_bits(), 0xbd9e_54ad);
        assert_eq!(symmetric(&mut r, 0.5).to_bits(), 0x3e4d_19bc);
        let mut r = SplitMix64::seed_from_u64(5);
        assert_eq!(unit(&mut r).to_bits(), 0x3ec6_0676);
        assert_eq!(below(&mut r, 5), 3);
        assert_eq!(below(&mut r, 1000), 232);
        assert_eq!(unit(&mut r).to_bits(), 0x3dcb_7270);
    }

    #[test]
    fn hashes_are_pinned() {
        assert_eq!(hash_pair(1, 2), 0xf893_a2ee_fb32_555e);
        assert_eq!(hash_pair(3, 0x0E7), 0x2ff7_919d_857d_0777);
        assert_ne!(hash_pair(1, 2), hash_pair(2, 1));
    }

    #[test]
    fn draws_stay_in_range() {
        let mut r = SplitMix64::seed_from_u64(1);
        for _ in 0..10_000 {
            assert!(below(&mut r, 5) < 5);
            assert!((0.0..1.0).contains(&unit(&mut r)));
            assert!((-2.0..2.0).contains(&symmetric(&mut r, 2.0)));
        }
        assert_eq!(below(&mut r, 0), 0);
    }
}
