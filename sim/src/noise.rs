//! Counter-based random numbers: every random draw of an episode is a pure function
//! of (seed, stream, tick, index).
//!
//! Why not one sequential RNG: the in-process `Env` casts only the 24 policy beams while
//! `floe-sim` casts all 360; with a counter-based generator, beam 15's noise at tick 100 is
//! the same number in both, so a policy trained in-process sees exactly the deployed scan.
//!
//! The hash is SplitMix64's ([`crate::rng::hash`]), floe's one family of random numbers.
//!
//! ```
//! use sim::noise::{Noise, Stream};
//! let n = Noise::new(42);
//! assert_eq!(n.gaussian(Stream::Lidar, 7, 3), n.gaussian(Stream::Lidar, 7, 3));
//! assert_ne!(n.gaussian(Stream::Lidar, 7, 3), n.gaussian(Stream::Lidar, 7, 4));
//! let u = n.uniform(Stream::People, 0, 0);
//! assert!((0.0..1.0).contains(&u));
//! ```

use crate::rng::hash;

/// Independent streams of randomness within one episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    Lidar = 1,
    Slip = 2,
    People = 3,
    Start = 4,
}

/// The random source of one episode, fixed by its seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Noise {
    seed: u64,
}

impl Noise {
    pub const fn new(seed: u64) -> Self {
        Self { seed }
    }

    pub const fn seed(&self) -> u64 {
        self.seed
    }

    /// 64 random bits for (stream, tick, index).
    pub fn bits(&self, stream: Stream, tick: u64, index: u64) -> u64 {
        self.tick(stream, tick).bits(index)
    }

    /// A uniform number in [0, 1).
    pub fn uniform(&self, stream: Stream, tick: u64, index: u64) -> f32 {
        (self.bits(stream, tick, index) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// A standard normal number (Box-Muller on two independent uniforms).
    pub fn gaussian(&self, stream: Stream, tick: u64, index: u64) -> f32 {
        self.tick(stream, tick).gaussian(index)
    }

    /// The random source of one (stream, tick): [`Noise::bits`] and [`Noise::gaussian`] of
    /// every index, with the hash rounds they share done once (the same numbers).
    pub fn tick(&self, stream: Stream, tick: u64) -> TickNoise {
        TickNoise(hash(hash(self.seed ^ ((stream as u64) << 56)) ^ tick))
    }
}

/// The random numbers of one (stream, tick) of an episode ([`Noise::tick`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickNoise(u64);

impl TickNoise {
    /// 64 random bits for `index`: [`Noise::bits`]`(stream, tick, index)`.
    #[inline]
    pub fn bits(&self, index: u64) -> u64 {
        hash(self.0 ^ index)
    }

    /// A standard normal number for `index`: [`Noise::gaussian`]`(stream, tick, index)`.
    pub fn gaussian(&self, index: u64) -> f32 {
        let b = self.bits(index);
        // Two 32-bit halves; u1 in (0, 1] so ln(u1) is finite.
        let u1 = ((b >> 32) as f64 + 1.0) / 4_294_967_296.0;
        let u2 = (b & 0xFFFF_FFFF) as f64 / 4_294_967_296.0;
        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_moments() {
        let n = Noise::new(7);
        let k = 20_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..k {
            let g = n.gaussian(Stream::Lidar, i / 360, i % 360) as f64;
            s += g;
            s2 += g * g;
        }
        let mean = s / k as f64;
        let var = s2 / k as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
    }

    /// Computed with the hand-written hash this module used before `rng::hash`: the
    /// simulator's noise must never change (the shipped evaluation depends on it).
    #[test]
    fn every_stream_is_pinned() {
        let n = Noise::new(42);
        let pinned = [
            (
                Stream::Lidar,
                0xb6c6_34f6_bc71_aa3f,
                0x3f32_2dc5,
                0x3f28_c0e2,
            ),
            (
                Stream::Slip,
                0x53ff_bfa0_32cf_7931,
                0x3e55_9b68,
                0xbf92_fe22,
            ),
            (
                Stream::People,
                0x4c52_fa8b_bb0d_6681,
                0x3f10_267d,
                0x3fe6_3a4b,
            ),
            (
                Stream::Start,
                0xd0b9_9418_ef82_5694,
                0x3ed8_dd2a,
                0xbea1_978e,
            ),
        ];
        for (stream, bits, uniform, gaussian) in pinned {
            assert_eq!(n.bits(stream, 7, 3), bits, "{stream:?}");
            assert_eq!(n.uniform(stream, 0, 1).to_bits(), uniform, "{stream:?}");
            assert_eq!(
                n.gaussian(stream, 100, 15).to_bits(),
                gaussian,
                "{stream:?}"
            );
        }
    }

    #[test]
    fn seeds_and_streams_differ() {
        let a = Noise::new(1);
        let b = Noise::new(2);
        assert_ne!(a.bits(Stream::Lidar, 0, 0), b.bits(Stream::Lidar, 0, 0));
        assert_ne!(a.bits(Stream::Lidar, 0, 0), a.bits(Stream::Slip, 0, 0));
    }
}
