//! A baked, tileable multi-octave value-noise texture.
//!
//! Procedural noise evaluated per sample is too slow for ~40 M samples/s, so
//! the scene bakes one periodic fractal (fBm) noise image at build time and
//! every material samples it bilinearly at its own scale and offset. The
//! bake depends only on the seed, so lookups are deterministic and a "direct
//! texture lookup" in the tests is exactly what the renderer computes.

use super::rng::hash3;

/// A square, periodic noise image with values in about `[0, 1]` (mean 0.5).
///
/// The texels are stored in 4×4 tiles of one 64-byte cache line each
/// (tiles row-major, texels row-major within a tile), so that a bilinear
/// lookup's 2×2 footprint usually lies in one line (9 of 16 positions;
/// two lines in 6, four in 1) instead of always two as in a row-major
/// image: the renderer's noise lookups jump by several texels from pixel
/// to pixel, and this halves their cache misses. The values are those of
/// the row-major bake, so lookups are unchanged.
#[derive(Clone, Debug)]
pub struct NoiseTexture {
    size: usize,
    mask: usize,
    tiles: Vec<Tile>,
}

/// 4×4 texels in one cache line.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Tile([f32; 16]);

impl NoiseTexture {
    /// Offset of texel `(x, y)` (both in `0..size`) in the tiled storage:
    /// tile `(x / 4, y / 4)` of `size / 4` per row, texel `(x % 4, y % 4)`
    /// in it.
    #[inline(always)]
    fn offset(&self, x: usize, y: usize) -> usize {
        (y & !3) * self.size + ((x & !3) + (y & 3)) * 4 + (x & 3)
    }
}

/// `x.floor()` as an integer, without a libm call (x86-64's baseline has
/// no rounding instruction, so `f32::floor` is a function call in the hot
/// path) and without the range checks of a saturating `as i32`: exact for
/// `|x| < 2³¹`; beyond that (and for NaN) some value, never undefined
/// behaviour.
#[inline(always)]
pub fn floor_i32(x: f32) -> i32 {
    #[cfg(target_arch = "x86_64")]
    let i = {
        use std::arch::x86_64::{_mm_cvttss_si32, _mm_set_ss};
        // cvttss2si: truncation; out of range (and NaN) gives i32::MIN.
        // SAFETY: SSE is part of the x86-64 baseline.
        unsafe { _mm_cvttss_si32(_mm_set_ss(x)) }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let i = x as i32;
    i.wrapping_sub(i32::from(i as f32 > x))
}

/// `x.floor()` without a libm call (see [`floor_i32`]); exact for
/// `|x| < 2³¹`.
#[inline(always)]
pub fn floor_fast(x: f32) -> f32 {
    floor_i32(x) as f32
}

/// Smoothstep fade for value noise.
fn fade(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

impl NoiseTexture {
    /// Bakes a `size × size` (a power of two) fBm of `octaves` octaves: the
    /// coarsest has a lattice period of `size / base_cells` texels, each next
    /// octave doubles the frequency and multiplies the amplitude by `gain`.
    pub fn bake(seed: u64, size: usize, base_cells: usize, octaves: usize, gain: f32) -> Self {
        assert!(
            size.is_power_of_two()
                && size >= 4
                && base_cells.is_power_of_two()
                && base_cells <= size
        );
        let mut data = vec![0.0f32; size * size];
        let mut amp = 1.0f32;
        let mut total = 0.0f32;
        let mut cells = base_cells;
        for octave in 0..octaves {
            if cells > size {
                break;
            }
            let lattice: Vec<f32> = (0..cells * cells)
                .map(|i| (hash3(seed, octave as u64, i as u64) >> 40) as f32 / (1u64 << 24) as f32)
                .collect();
            let texels_per_cell = (size / cells) as f32;
            for y in 0..size {
                let gy = y as f32 / texels_per_cell;
                let (iy, fy) = (gy.floor() as usize, fade(gy.fract()));
                let (y0, y1) = (iy % cells, (iy + 1) % cells);
                for x in 0..size {
                    let gx = x as f32 / texels_per_cell;
                    let (ix, fx) = (gx.floor() as usize, fade(gx.fract()));
                    let (x0, x1) = (ix % cells, (ix + 1) % cells);
                    let a = lattice[y0 * cells + x0];
                    let b = lattice[y0 * cells + x1];
                    let c = lattice[y1 * cells + x0];
                    let d = lattice[y1 * cells + x1];
                    let v = (a + (b - a) * fx) * (1.0 - fy) + (c + (d - c) * fx) * fy;
                    data[y * size + x] += amp * v;
                }
            }
            total += amp;
            amp *= gain;
            cells *= 2;
        }
        // Normalise to mean 0.5 and a standard deviation of about 0.18.
        let n = data.len() as f32;
        let mean = data.iter().sum::<f32>() / n;
        let var = data.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
        let k = 0.18 / var.sqrt().max(1e-6);
        let _ = total;
        let mut tex = Self {
            size,
            mask: size - 1,
            tiles: vec![Tile([0.0; 16]); size * size / 16],
        };
        for y in 0..size {
            for x in 0..size {
                let o = tex.offset(x, y);
                tex.tiles[o / 16].0[o % 16] =
                    ((data[y * size + x] - mean) * k + 0.5).clamp(0.0, 1.0);
            }
        }
        tex
    }

    /// Side length in texels.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Hints the CPU to fetch the cache lines of [`NoiseTexture::sample`]'s
    /// footprint at `(u, v)` (the texels `(⌊u⌋, ⌊v⌋)` and `(⌊u⌋+1, ⌊v⌋+1)`,
    /// which lie in the one to four lines it reads, usually one): the
    /// renderer asks for a pixel's lookups while it casts later pixels, so
    /// the noise rarely waits for memory. No effect on any value.
    #[inline(always)]
    pub fn prefetch(&self, u: f32, v: f32) {
        let (iu, iv) = (floor_i32(u), floor_i32(v));
        let x0 = iu as usize & self.mask;
        let y0 = iv as usize & self.mask;
        let x1 = (x0 + 1) & self.mask;
        let y1 = (y0 + 1) & self.mask;
        let data = self.tiles.as_ptr().cast::<f32>();
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            // SAFETY: the offsets lie in `0..size²` (see `sample`); a
            // prefetch never faults anyway. SSE is part of the x86-64
            // baseline.
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(data.add(self.offset(x0, y0)).cast());
                _mm_prefetch::<_MM_HINT_T0>(data.add(self.offset(x1, y1)).cast());
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (data, x1, y1);
    }

    /// Bilinear, wrapping lookup at texel coordinates `(u, v)`.
    #[inline]
    pub fn sample(&self, u: f32, v: f32) -> f32 {
        let (iu, iv) = (floor_i32(u), floor_i32(v));
        let (tx, ty) = (u - iu as f32, v - iv as f32);
        let x0 = iu as usize & self.mask;
        let y0 = iv as usize & self.mask;
        let x1 = (x0 + 1) & self.mask;
        let y1 = (y0 + 1) & self.mask;
        let data = self.tiles.as_ptr().cast::<f32>();
        debug_assert!(self.tiles.len() * 16 == self.size * self.size);
        // SAFETY: x0, x1, y0, y1 are masked to `0..size` (a power of two),
        // so their offsets lie in `0..size²`, and `tiles` holds `size²`
        // texels (`Tile` is `repr(C)`: 16 contiguous `f32`, no padding).
        let (a, b, c, d) = unsafe {
            (
                *data.add(self.offset(x0, y0)),
                *data.add(self.offset(x1, y0)),
                *data.add(self.offset(x0, y1)),
                *data.add(self.offset(x1, y1)),
            )
        };
        let top = a + (b - a) * tx;
        let bot = c + (d - c) * tx;
        top + (bot - top) * ty
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_periodic_and_spread() {
        let t = NoiseTexture::bake(3, 64, 4, 4, 0.5);
        let a = t.sample(3.3, 7.9);
        let b = t.sample(3.3 + 64.0, 7.9 - 128.0);
        assert!((a - b).abs() < 1e-6);
        for x in [-3.5f32, -3.0, -0.2, 0.0, 0.7, 2.0, 1e6 + 0.5, -7e5 - 0.25] {
            assert_eq!(floor_fast(x), x.floor(), "{x}");
        }
        let vals: Vec<f32> = (0..64)
            .map(|i| t.sample(i as f32 * 0.9, i as f32 * 0.37))
            .collect();
        let lo = vals.iter().cloned().fold(1.0, f32::min);
        let hi = vals.iter().cloned().fold(0.0, f32::max);
        assert!(hi - lo > 0.3, "spread {lo}..{hi}");
    }
}
