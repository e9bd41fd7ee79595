//! Realism figures of a grey image: FAST-9 corner density and the spread of
//! its intensity histogram, over the valid (in-FOV) pixels. Used to compare
//! rendered frames with the real `sunny_single` sample.

use omnislam_core::vo::orb::CIRCLE;
use serde::Serialize;

/// The figures of one image.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RealismStats {
    /// Pixels whose whole 7×7 FAST neighbourhood is valid.
    pub valid_pixels: usize,
    /// FAST-9 corners after 3×3 non-maximum suppression.
    pub corners: usize,
    /// Corners per 1000 valid pixels.
    pub corner_density: f64,
    /// Mean intensity of the valid pixels.
    pub mean: f64,
    /// Standard deviation of the valid pixels' intensity.
    pub std: f64,
    /// 5th percentile.
    pub p5: u8,
    /// 95th percentile.
    pub p95: u8,
}

impl RealismStats {
    /// `p95 − p5`.
    pub fn spread(&self) -> u8 {
        self.p95.saturating_sub(self.p5)
    }
}

/// `true` when the 16-bit circular mask has a run of at least 9 set bits.
#[inline]
fn has_run9(mask: u32) -> bool {
    let m = mask | (mask << 16);
    let mut r = m;
    for s in 1..9 {
        r &= m >> s;
    }
    r != 0
}

/// FAST-9 score of pixel `(x, y)` with threshold `t`: 0 if not a corner,
/// else the summed excess contrast of the brighter or darker arc.
fn fast_score(img: &[u8], w: usize, x: usize, y: usize, t: i32) -> i32 {
    let p = i32::from(img[y * w + x]);
    let (mut bright, mut dark) = (0u32, 0u32);
    let (mut sb, mut sd) = (0i32, 0i32);
    for (i, &(dx, dy)) in CIRCLE.iter().enumerate() {
        let (dx, dy) = (i32::from(dx), i32::from(dy));
        let q = i32::from(img[(y as i32 + dy) as usize * w + (x as i32 + dx) as usize]);
        if q > p + t {
            bright |= 1 << i;
            sb += q - p - t;
        } else if q < p - t {
            dark |= 1 << i;
            sd += p - q - t;
        }
    }
    let mut score = 0;
    if has_run9(bright) {
        score = sb;
    }
    if has_run9(dark) {
        score = score.max(sd);
    }
    score
}

/// Measures `img` (`w × h` grey); `valid` (same size, non-zero = valid)
/// restricts the statistics to the field of view. FAST threshold
/// `threshold` (20 is customary).
pub fn measure(
    img: &[u8],
    w: usize,
    h: usize,
    valid: Option<&[u8]>,
    threshold: u8,
) -> RealismStats {
    let is_valid = |x: usize, y: usize| valid.is_none_or(|v| v[y * w + x] != 0);
    // Valid FAST centres: the whole 7×7 window is valid.
    let mut ok = vec![false; w * h];
    for y in 3..h.saturating_sub(3) {
        for x in 3..w.saturating_sub(3) {
            ok[y * w + x] = (0..7).all(|j| (0..7).all(|i| is_valid(x + i - 3, y + j - 3)));
        }
    }
    let t = i32::from(threshold);
    let mut score = vec![0i32; w * h];
    for y in 3..h.saturating_sub(3) {
        for x in 3..w.saturating_sub(3) {
            if ok[y * w + x] {
                score[y * w + x] = fast_score(img, w, x, y, t);
            }
        }
    }
    let mut corners = 0;
    for y in 3..h.saturating_sub(3) {
        for x in 3..w.saturating_sub(3) {
            let s = score[y * w + x];
            if s == 0 {
                continue;
            }
            let mut keep = true;
            'n: for j in -1i32..=1 {
                for i in -1i32..=1 {
                    if i == 0 && j == 0 {
                        continue;
                    }
                    let o = score[(y as i32 + j) as usize * w + (x as i32 + i) as usize];
                    // Ties go to the first in scan order.
                    let earlier = j < 0 || (j == 0 && i < 0);
                    if o > s || (o == s && earlier) {
                        keep = false;
                        break 'n;
                    }
                }
            }
            corners += usize::from(keep);
        }
    }
    let mut hist = [0usize; 256];
    let mut n = 0usize;
    for y in 0..h {
        for x in 0..w {
            if is_valid(x, y) {
                hist[usize::from(img[y * w + x])] += 1;
                n += 1;
            }
        }
    }
    let nf = n.max(1) as f64;
    let mean = hist
        .iter()
        .enumerate()
        .map(|(v, &c)| v as f64 * c as f64)
        .sum::<f64>()
        / nf;
    let var = hist
        .iter()
        .enumerate()
        .map(|(v, &c)| (v as f64 - mean).powi(2) * c as f64)
        .sum::<f64>()
        / nf;
    let pct = |p: f64| {
        let target = (p * nf).ceil() as usize;
        let mut acc = 0;
        for (v, &c) in hist.iter().enumerate() {
            acc += c;
            if acc >= target.max(1) {
                return v as u8;
            }
        }
        255
    };
    let valid_pixels = ok.iter().filter(|&&b| b).count();
    RealismStats {
        valid_pixels,
        corners,
        corner_density: corners as f64 * 1000.0 / valid_pixels.max(1) as f64,
        mean,
        std: var.sqrt(),
        p5: pct(0.05),
        p95: pct(0.95),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bright_square_has_four_corners_and_flat_has_none() {
        let (w, h) = (40, 40);
        let mut img = vec![50u8; w * h];
        assert_eq!(measure(&img, w, h, None, 20).corners, 0);
        for y in 10..30 {
            for x in 10..30 {
                img[y * w + x] = 200;
            }
        }
        let s = measure(&img, w, h, None, 20);
        assert_eq!(s.corners, 4, "{s:?}");
        assert!(s.p95 == 200 && s.p5 == 50);
    }
}
