//! Synthetic test images: smooth random texture and its rotation.

extern crate std;
use std::vec::Vec;

use crate::math::SplitMix64;

/// Uniform in [0, 1).
fn uniform(s: &mut SplitMix64) -> f32 {
    (s.next_u64() >> 40) as f32 / (1u64 << 24) as f32
}

const OCTAVES: [(usize, f32); 3] = [(16, 1.0), (8, 0.7), (4, 0.5)];

/// A `w × h` texture: value noise of three octaves (lattice 24, 12, 6 px,
/// bilinear between random lattice values, smoothstep weights) plus random
/// dark and bright Gaussian blobs, full contrast.
pub fn texture(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut s = SplitMix64::new(seed);
    let mut acc = std::vec![0f32; w * h];
    for (octave, (cell, amp)) in OCTAVES.iter().enumerate() {
        let gw = w / cell + 2;
        let gh = h / cell + 2;
        let lattice: Vec<f32> = (0..gw * gh).map(|_| uniform(&mut s)).collect();
        let _ = octave;
        for r in 0..h {
            for c in 0..w {
                let (fx, fy) = (c as f32 / *cell as f32, r as f32 / *cell as f32);
                let (ix, iy) = (fx as usize, fy as usize);
                let (tx, ty) = (fx - ix as f32, fy - iy as f32);
                let (tx, ty) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
                let l = |x: usize, y: usize| lattice[y * gw + x];
                let top = l(ix, iy) + (l(ix + 1, iy) - l(ix, iy)) * tx;
                let bot = l(ix, iy + 1) + (l(ix + 1, iy + 1) - l(ix, iy + 1)) * tx;
                acc[r * w + c] += amp * (top + (bot - top) * ty);
            }
        }
    }
    let blobs = w * h / 400;
    for _ in 0..blobs {
        let (bx, by) = (uniform(&mut s) * w as f32, uniform(&mut s) * h as f32);
        let sig = 2.0 + 3.0 * uniform(&mut s);
        let amp = if uniform(&mut s) < 0.5 { -1.2 } else { 1.2 };
        let rad = (3.0 * sig) as isize + 1;
        for dy in -rad..=rad {
            for dx in -rad..=rad {
                let (x, y) = (bx as isize + dx, by as isize + dy);
                if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
                    continue;
                }
                let (ex, ey) = (x as f32 - bx, y as f32 - by);
                acc[y as usize * w + x as usize] +=
                    amp * libm::expf(-(ex * ex + ey * ey) / (2.0 * sig * sig));
            }
        }
    }
    let (lo, hi) = acc
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    acc.iter()
        .map(|&v| (5.0 + 245.0 * (v - lo) / (hi - lo)) as u8)
        .collect()
}

/// `src` (`w × h`) rotated by `theta` (radians, x right, y down) about the
/// image centre, bilinear; pixels whose source falls outside get 0. The
/// image point `p` of `src` goes to `R(θ)(p − c) + c`.
pub fn rotate(src: &[u8], w: usize, h: usize, theta: f32) -> Vec<u8> {
    let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
    let (s, c) = (libm::sinf(theta), libm::cosf(theta));
    let mut out = std::vec![0u8; w * h];
    for r in 0..h {
        for col in 0..w {
            let (x, y) = (col as f32 - cx, r as f32 - cy);
            // Source point R(−θ)(q − c) + c.
            let (sx, sy) = (c * x + s * y + cx, -s * x + c * y + cy);
            if sx < 0.0 || sy < 0.0 || sx > (w - 1) as f32 || sy > (h - 1) as f32 {
                continue;
            }
            let (x0, y0) = (sx as usize, sy as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (fx, fy) = (sx - x0 as f32, sy - y0 as f32);
            let p = |x: usize, y: usize| f32::from(src[y * w + x]);
            let top = p(x0, y0) + (p(x1, y0) - p(x0, y0)) * fx;
            let bot = p(x0, y1) + (p(x1, y1) - p(x0, y1)) * fx;
            out[r * w + col] = (top + (bot - top) * fy + 0.5) as u8;
        }
    }
    out
}

/// Maps a point of the source image into the image `rotate` made.
pub fn rotate_point(x: f32, y: f32, w: usize, h: usize, theta: f32) -> (f32, f32) {
    let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
    let (s, c) = (libm::sinf(theta), libm::cosf(theta));
    let (dx, dy) = (x - cx, y - cy);
    (c * dx - s * dy + cx, s * dx + c * dy + cy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_texture_stream_is_the_one_the_expectations_were_made_with() {
        // The first draws for seed 3 of the hand-rolled generator this
        // module had before it used the core's SplitMix64.
        let mut s = SplitMix64::new(3);
        let bits: Vec<u32> = (0..4).map(|_| uniform(&mut s).to_bits()).collect();
        assert_eq!(bits, [0x3de8_58a0, 0x3f33_466f, 0x3f1c_ebe8, 0x3d95_3b20]);
    }
}
