//! The 256 point pairs of the rotated-BRIEF test, generated at compile
//! time from a fixed seed.
//!
//! OpenCV's learned ORB pattern is not used (we may not copy it). This is
//! BRIEF's "G II" sampling instead (Calonder et al., 2010): both points of
//! every pair drawn independently from an isotropic Gaussian of
//! σ = S/5 = 6.2 px for the patch side S = 31, rounded to integers, and
//! redrawn while they fall outside the disc of radius 15 inscribed in the
//! patch (so a rotated pattern never leaves the disc) or the two points
//! coincide. The Gaussian is the sum of 12 uniform 16-bit draws
//! (Irwin–Hall, variance 1) of a SplitMix64 generator seeded with
//! [`PATTERN_SEED`]; integer arithmetic only, so the table is the same on
//! every target.

use crate::math::SplitMix64;

/// Seed of the SplitMix64 generator the pattern is drawn from.
pub const PATTERN_SEED: u64 = 0x4f52_425f_5041_5454; // "ORB_PATT"

/// Number of tests (bits).
pub const PATTERN_BITS: usize = 256;

/// Radius of the disc the points lie in (pixels).
pub const PATTERN_RADIUS: i32 = 15;

/// σ of the sampling Gaussian, in tenths of a pixel (6.2 px).
const SIGMA_TENTHS: i64 = 62;

/// One SplitMix64 step: the new state and the output.
const fn splitmix64(state: u64) -> (u64, u64) {
    let mut g = SplitMix64::new(state);
    let z = g.next_u64();
    (g.state(), z)
}

/// A Gaussian integer coordinate of σ = 6.2 px: the state and the value.
const fn gaussian_coordinate(state: u64) -> (u64, i32) {
    let mut s = state;
    let mut sum: i64 = 0;
    let mut i = 0;
    while i < 3 {
        let (ns, z) = splitmix64(s);
        s = ns;
        sum += (z & 0xffff) as i64
            + ((z >> 16) & 0xffff) as i64
            + ((z >> 32) & 0xffff) as i64
            + ((z >> 48) & 0xffff) as i64;
        i += 1;
    }
    // Twelve U[0, 65536): mean 6·65536, σ 65536 (to within 1/65536).
    let centred = sum - 6 * 65536;
    let num = centred * SIGMA_TENTHS;
    let den = 10 * 65536;
    // Round to nearest, halves away from zero.
    let v = if num >= 0 {
        (num + den / 2) / den
    } else {
        -((-num + den / 2) / den)
    };
    (s, v as i32)
}

/// A point of the disc: the state and `(dx, dy)`.
const fn disc_point(state: u64) -> (u64, i8, i8) {
    let mut s = state;
    loop {
        let (s1, x) = gaussian_coordinate(s);
        let (s2, y) = gaussian_coordinate(s1);
        s = s2;
        if x * x + y * y <= PATTERN_RADIUS * PATTERN_RADIUS {
            return (s, x as i8, y as i8);
        }
    }
}

/// The pattern: entry `i` is `[x1, y1, x2, y2]` (pixels from the feature,
/// x right, y down, before rotation by the feature's angle); bit `i` of a
/// descriptor compares point 1 with point 2.
pub const PATTERN: [[i8; 4]; PATTERN_BITS] = {
    let mut t = [[0i8; 4]; PATTERN_BITS];
    let mut s = PATTERN_SEED;
    let mut i = 0;
    while i < PATTERN_BITS {
        let (s1, x1, y1) = disc_point(s);
        let (s2, x2, y2) = disc_point(s1);
        s = s2;
        if x1 == x2 && y1 == y2 {
            continue;
        }
        t[i] = [x1, y1, x2, y2];
        i += 1;
    }
    t
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_is_gaussian_inside_the_disc_and_without_degenerate_pairs() {
        let mut sum = [0f64; 2];
        let mut sq = 0f64;
        for p in PATTERN.iter() {
            assert!(p[0] != p[2] || p[1] != p[3]);
            for k in [0, 2] {
                let (x, y) = (i32::from(p[k]), i32::from(p[k + 1]));
                assert!(x * x + y * y <= 225);
                sum[0] += f64::from(x);
                sum[1] += f64::from(y);
                sq += f64::from(x * x + y * y);
            }
        }
        let n = (2 * PATTERN_BITS) as f64;
        // Mean near 0 (σ/√512 ≈ 0.27 px) and per-axis σ near 6.2 px, a bit
        // less for the truncation at radius 15 (2.4 σ).
        assert!((sum[0] / n).abs() < 1.0 && (sum[1] / n).abs() < 1.0);
        let sigma = libm::sqrt(sq / (2.0 * n));
        assert!((5.4..6.6).contains(&sigma), "σ = {sigma}");
        // Not all pairs alike: many distinct first points.
        let distinct = PATTERN
            .iter()
            .enumerate()
            .filter(|(i, p)| PATTERN[..*i].iter().all(|q| q[..2] != p[..2]))
            .count();
        assert!(distinct > 150, "{distinct}");
    }

    #[test]
    fn the_pattern_is_the_one_every_descriptor_was_computed_with() {
        // FNV-1a of the table's bytes and its first and last pairs, taken
        // from the generator this module had before it used the core's
        // SplitMix64: descriptors, vocabularies and test expectations made
        // with the earlier table stay valid only while this holds.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in PATTERN.iter().flatten() {
            h ^= u64::from(*b as u8);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        assert_eq!(h, 0x8e63_9c50_6590_aec8);
        assert_eq!(PATTERN[0], [-9, -1, -11, 6]);
        assert_eq!(PATTERN[PATTERN_BITS - 1], [8, -7, 5, 8]);
    }
}
