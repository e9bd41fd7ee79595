//! Deterministic, portable random numbers for scene generation and noise.
//!
//! SplitMix64 (Steele et al.): a tiny generator whose output depends only on
//! the seed, on every platform and in every crate version, so that the same
//! `--seed` gives byte-identical datasets. [`hash3`] gives stateless per-pixel
//! values (sensor noise) that do not depend on the order threads run in.

/// A SplitMix64 generator.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

/// The SplitMix64 output function (a 64-bit finaliser).
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A stateless hash of three integers to 64 bits.
pub fn hash3(a: u64, b: u64, c: u64) -> u64 {
    mix64(mix64(mix64(a ^ 0x9e37_79b9_7f4a_7c15) ^ b) ^ c)
}

/// The part of [`hash3`]`(a, b, c)` that depends on `a` and `b` only:
/// `hash3(a, b, c) == hash3_last(hash3_prefix(a, b), c)` (the renderer
/// hashes a row's pixels from one prefix).
#[inline]
pub fn hash3_prefix(a: u64, b: u64) -> u64 {
    mix64(mix64(a ^ 0x9e37_79b9_7f4a_7c15) ^ b)
}

/// [`hash3`] from its [`hash3_prefix`] and the last integer.
#[inline]
pub fn hash3_last(prefix: u64, c: u64) -> u64 {
    mix64(prefix ^ c)
}

/// A stateless hash mapped to `[0, 1)`.
pub fn hash3_unit(a: u64, b: u64, c: u64) -> f32 {
    (hash3(a, b, c) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

impl SplitMix64 {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// A generator for a named sub-stream of `seed` (scene parts draw from
    /// their own stream so that adding one part does not shift the others).
    pub fn stream(seed: u64, name: &str) -> Self {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for b in name.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        Self::new(mix64(seed ^ h))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.state)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in `[0, n)` (`n > 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash3_splits_into_prefix_and_last() {
        for (a, b, c) in [(0, 0, 0), (1, 2, 3), (u64::MAX, 77, 1 << 40)] {
            assert_eq!(hash3(a, b, c), hash3_last(hash3_prefix(a, b), c));
        }
    }

    #[test]
    fn same_seed_same_stream() {
        let mut a = SplitMix64::stream(7, "urban");
        let mut b = SplitMix64::stream(7, "urban");
        let mut c = SplitMix64::stream(7, "things");
        let va: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let vb: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        let vc: Vec<u64> = (0..8).map(|_| c.next_u64()).collect();
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        let u = a.unit();
        assert!((0.0..1.0).contains(&u));
    }
}
