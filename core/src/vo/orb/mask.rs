//! Valid-pixel masks: hybrid-projection images have regions without data
//! (outside the fisheye's field of view); features whose patch touches them
//! would describe the border of the void, not the scene.

/// Writes into `dist` (packed `width × height`) the chessboard distance
/// (`max(|dx|, |dy|)`, pixels) from every pixel to the nearest masked-out
/// pixel (`mask == 0`; `mask` packed `width × height`), saturated at 255
/// (also where nothing is masked). A square of half-side `r` around a pixel
/// is free of masked pixels iff its distance is `> r`. Two raster passes of
/// the 3 × 3 chamfer with unit weights, which is exact for this metric.
/// Returns `false` (writing nothing) when a buffer is too short.
pub fn chessboard_distance(mask: &[u8], width: usize, height: usize, dist: &mut [u8]) -> bool {
    let n = width * height;
    if mask.len() < n || dist.len() < n || width == 0 {
        return false;
    }
    let (w, h) = (width, height);
    // Forward: from the neighbours above and to the left.
    for r in 0..h {
        for c in 0..w {
            let i = r * w + c;
            if mask[i] == 0 {
                dist[i] = 0;
                continue;
            }
            let mut m = 255u8;
            if c > 0 {
                m = m.min(dist[i - 1]);
            }
            if r > 0 {
                let up = i - w;
                m = m.min(dist[up]);
                if c > 0 {
                    m = m.min(dist[up - 1]);
                }
                if c + 1 < w {
                    m = m.min(dist[up + 1]);
                }
            }
            dist[i] = m.saturating_add(1);
        }
    }
    // Backward: from the neighbours below and to the right.
    for r in (0..h).rev() {
        for c in (0..w).rev() {
            let i = r * w + c;
            let mut m = dist[i].saturating_sub(1);
            if c + 1 < w {
                m = m.min(dist[i + 1]);
            }
            if r + 1 < h {
                let down = i + w;
                m = m.min(dist[down]);
                if c > 0 {
                    m = m.min(dist[down - 1]);
                }
                if c + 1 < w {
                    m = m.min(dist[down + 1]);
                }
            }
            dist[i] = dist[i].min(m.saturating_add(1));
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_is_the_chessboard_distance_to_the_nearest_hole() {
        let (w, h) = (23usize, 17usize);
        let mut mask = [1u8; 23 * 17];
        let holes = [(3usize, 4usize), (18, 12), (11, 0)];
        for &(c, r) in &holes {
            mask[r * w + c] = 0;
        }
        let mut dist = [0u8; 23 * 17];
        assert!(chessboard_distance(&mask, w, h, &mut dist));
        for r in 0..h {
            for c in 0..w {
                let want = holes
                    .iter()
                    .map(|&(hc, hr)| hc.abs_diff(c).max(hr.abs_diff(r)))
                    .min()
                    .unwrap();
                assert_eq!(usize::from(dist[r * w + c]), want, "at ({c}, {r})");
            }
        }
        let free = [1u8; 300 * 2];
        let mut d = [0u8; 600];
        assert!(chessboard_distance(&free, 300, 2, &mut d));
        assert!(d.iter().all(|&v| v == 255));
        assert!(!chessboard_distance(&free, 300, 3, &mut d));
    }
}
