//! `⌊x⌋` for `f32`, inlined: `libm::floorf` is a call with bit
//! manipulation, and the ray walks take six floors per ray.

/// `⌊x⌋`, the same value as `libm::floorf` for every input except the sign
/// of a zero result (`+0.0` for `−0.0`); NaN and ±∞ pass through.
#[inline(always)]
pub fn floor_f32(x: f32) -> f32 {
    // From 2²³ on every f32 is an integer.
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm() {
        let mut values = [0.0f32; 64];
        let specials = [
            0.0,
            -0.5,
            0.5,
            -1.0,
            1.0,
            -1.5,
            2.999_999_8,
            -2.999_999_8,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            -8_388_609.0,
            1e30,
            -1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
        ];
        values[..specials.len()].copy_from_slice(&specials);
        let mut s = 0x1234_5678u32;
        for v in &mut values[specials.len()..] {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            *v = (s as i32) as f32 / 977.0;
        }
        for &x in &values {
            let (a, b) = (floor_f32(x), libm::floorf(x));
            assert!(a == b, "floor({x}) = {a}, libm {b}");
        }
        assert!(floor_f32(f32::NAN).is_nan());
    }
}
