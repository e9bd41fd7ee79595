//! A small seeded pseudo-random generator, owned by its caller.
//!
//! RANSAC and every other randomised algorithm of the core draw from an
//! [`Rng`] that the caller creates from a seed and lends by `&mut`, so the
//! same seed and input give the same output on every target. The generator
//! is xoshiro256++ (Blackman & Vigna, 2019; 256-bit state, period 2²⁵⁶ − 1)
//! seeded through SplitMix64, as its authors recommend: fast on 32- and
//! 64-bit cores, statistically solid, and not cryptographic.

/// Deterministic pseudo-random generator (xoshiro256++ seeded by SplitMix64).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

use super::SplitMix64;

impl Rng {
    /// A generator from a 64-bit seed; every seed (0 included) gives a
    /// valid, distinct stream.
    pub fn new(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        let s = [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()];
        // SplitMix64 is a bijection of its counter, so four consecutive
        // outputs are never all zero: the xoshiro state is valid.
        Self { s }
    }

    /// The next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// The next 32 uniformly distributed bits (the high half of a 64-bit
    /// draw, the better-mixed one).
    pub fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    /// A uniform integer in `0 .. n` without modulo bias (Lemire's
    /// multiply-and-reject, 2019). `n = 0` has no such integer and gives 0.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let mut m = u128::from(self.next_u64()) * u128::from(n);
        let mut low = m as u64;
        if low < n {
            // Reject the 2⁶⁴ mod n lowest products: they would over-weight
            // some results.
            let threshold = n.wrapping_neg() % n;
            while low < threshold {
                m = u128::from(self.next_u64()) * u128::from(n);
                low = m as u64;
            }
        }
        (m >> 64) as u64
    }

    /// A uniform index in `0 .. n` ([`Rng::below`] for `usize`); 0 when `n = 0`.
    pub fn index(&mut self, n: usize) -> usize {
        self.below(n as u64) as usize
    }

    /// A uniform `f64` in `[0, 1)`: 53 random bits, spaced 2⁻⁵³.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform `f64` in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// A standard normal draw (mean 0, variance 1), by the Box–Muller
    /// transform: for synthetic noise in tests and simulations.
    pub fn normal(&mut self) -> f64 {
        // 1 − u ∈ (0, 1]: the logarithm is finite.
        let u = 1.0 - self.f64();
        let v = self.f64();
        libm::sqrt(-2.0 * libm::log(u)) * libm::cos(2.0 * core::f64::consts::PI * v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_different_seeds_differ() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        let mut c = Rng::new(43);
        let mut differ = 0;
        for _ in 0..1000 {
            let x = a.next_u64();
            assert_eq!(x, b.next_u64());
            if x != c.next_u64() {
                differ += 1;
            }
        }
        assert_eq!(differ, 1000);
        // Seed 0 is a valid stream, not a stuck one.
        let mut z = Rng::new(0);
        let first = z.next_u64();
        assert!((0..10).any(|_| z.next_u64() != first));
    }

    #[test]
    fn matches_the_reference_implementation() {
        // xoshiro256++ from the state {1, 2, 3, 4}: the first outputs of the
        // published algorithm (prng.di.unimi.it/xoshiro256plusplus.c), as an
        // independent transcription of it computes them.
        let mut r = Rng { s: [1, 2, 3, 4] };
        let expect = [
            41943041u64,
            58720359,
            3588806011781223,
            3591011842654386,
            9228616714210784205,
        ];
        for e in expect {
            assert_eq!(r.next_u64(), e);
        }
        // Seeded through SplitMix64: the state is its first four outputs.
        let mut sm = SplitMix64::new(42);
        let first = [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()];
        assert_eq!(Rng::new(42).s, first);
    }

    #[test]
    fn below_is_in_range_and_roughly_uniform() {
        let mut r = Rng::new(7);
        let n = 7u64;
        let draws = 70_000;
        let mut hist = [0u32; 7];
        for _ in 0..draws {
            let k = r.below(n);
            assert!(k < n);
            hist[k as usize] += 1;
        }
        // Chi² with 6 degrees of freedom: 99.9 % quantile is 22.46.
        let expect = draws as f64 / n as f64;
        let chi2: f64 = hist
            .iter()
            .map(|&h| (h as f64 - expect) * (h as f64 - expect) / expect)
            .sum();
        assert!(chi2 < 22.46, "chi² = {chi2}, histogram {hist:?}");
        assert_eq!(r.below(0), 0);
        assert_eq!(r.below(1), 0);
        // A bound near 2⁶⁴ (where modulo bias would be worst) stays in range.
        let big = u64::MAX / 3 * 2;
        for _ in 0..1000 {
            assert!(r.below(big) < big);
        }
    }

    #[test]
    fn f64_is_in_the_unit_interval_with_the_right_moments() {
        let mut r = Rng::new(123);
        let n = 100_000;
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        let mut deciles = [0u32; 10];
        for _ in 0..n {
            let x = r.f64();
            assert!((0.0..1.0).contains(&x));
            sum += x;
            sum2 += x * x;
            deciles[(x * 10.0) as usize] += 1;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // Standard error of the mean: sqrt(1/12 / n) ≈ 0.0009.
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "variance {var}");
        for d in deciles {
            assert!((d as f64 - 10_000.0).abs() < 500.0, "deciles {deciles:?}");
        }
    }

    #[test]
    fn normal_has_zero_mean_and_unit_variance() {
        let mut r = Rng::new(5);
        let n = 100_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n {
            let x = r.normal();
            assert!(x.is_finite());
            sum += x;
            sum2 += x * x;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "variance {var}");
    }
}
