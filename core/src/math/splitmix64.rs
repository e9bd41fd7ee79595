//! SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number
//! generators", OOPSLA 2014): the workspace's one seeded stream of 64-bit
//! words for seeding, test data, fuzzing and fault injection.
//!
//! Its state is a single counter advanced by the golden-ratio increment
//! and passed through a 64-bit finaliser, so a seed is the state, every
//! seed (0 included) gives a stream of period 2⁶⁴, and the same seed gives
//! the same words on every target. It seeds the core's [`Rng`]
//! (xoshiro256++), which is the generator for long randomised algorithms
//! (RANSAC, simulation); neither is cryptographic.
//!
//! [`Rng`]: super::Rng

/// The SplitMix64 generator; see the module documentation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The counter's increment: 2⁶⁴ divided by the golden ratio, odd.
    const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

    /// A generator whose state is `seed`.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The current state: a generator made with [`SplitMix64::new`] from it
    /// continues this stream.
    pub const fn state(&self) -> u64 {
        self.state
    }

    /// The next 64 uniformly distributed bits (advances the state).
    pub const fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(Self::GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform `f64` in `[0, 1)`: the high 53 bits of a draw, spaced 2⁻⁵³.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_outputs() {
        // From 0 (the state after 0 steps), the published algorithm's first
        // outputs (prng.di.unimi.it/splitmix64.c).
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(g.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(g.next_u64(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn the_state_continues_the_stream() {
        let mut a = SplitMix64::new(0x5eed);
        a.next_u64();
        let mut b = SplitMix64::new(a.state());
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
    }

    #[test]
    fn f64_draws_lie_in_the_unit_interval() {
        let mut g = SplitMix64::new(7);
        let mut sum = 0.0;
        for _ in 0..10_000 {
            let x = g.next_f64();
            assert!((0.0..1.0).contains(&x));
            sum += x;
        }
        // Mean of 10⁴ uniform draws: 0.5 ± 0.0029 (1 σ).
        assert!((sum / 10_000.0 - 0.5).abs() < 0.015, "{sum}");
    }
}
