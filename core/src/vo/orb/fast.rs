//! FAST-9 corners (Rosten & Drummond): a pixel is a corner at threshold `t`
//! when 9 contiguous pixels of the 16-pixel Bresenham circle of radius 3 are
//! all brighter than it by more than `t`, or all darker by more than `t`.
//!
//! [`fast_score_map`] writes every pixel's FAST score (the largest `t` at
//! which it is still a corner, plus one: a pixel is a corner at `t` iff its
//! score exceeds `t`), so one pass at the lowest threshold serves every
//! higher one; [`for_each_local_maximum`] is the 3 × 3 non-maximum
//! suppression. Integer arithmetic only.

use crate::image::ImageView;

/// Offsets `(dx, dy)` of the 16 circle pixels, clockwise from the top:
/// index `k` is pixel `k + 1` of Rosten's numbering (0 top, 4 right, 8
/// bottom, 12 left).
pub const CIRCLE: [(i8, i8); 16] = [
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
];

/// Radius of the circle: FAST needs this many pixels of image around a
/// scored pixel.
pub const RADIUS: usize = 3;

/// FAST score of a centre value `p` with circle values `ring` (in
/// [`CIRCLE`] order): `max` over the 16 arcs of 9 of the smallest
/// brightness difference along the arc, taken on the brighter or darker
/// side, whichever is larger; 0 when no arc is uniformly brighter or
/// darker. The pixel is a corner at threshold `t` iff the score is `> t`.
#[inline]
pub fn score_from_ring(p: u8, ring: &[u8; 16]) -> u8 {
    let mut d = [0i16; 32];
    for k in 0..16 {
        let v = i16::from(p) - i16::from(ring[k]);
        d[k] = v;
        d[k + 16] = v;
    }
    // Sliding minimum / maximum of width 9 by doubling: 2, 4, 8, then 9.
    let mut mn2 = [0i16; 31];
    let mut mx2 = [0i16; 31];
    for k in 0..31 {
        mn2[k] = d[k].min(d[k + 1]);
        mx2[k] = d[k].max(d[k + 1]);
    }
    let mut dark = 0i16;
    let mut bright = 0i16;
    for k in 0..16 {
        let mn4 = mn2[k].min(mn2[k + 2]);
        let mx4 = mx2[k].max(mx2[k + 2]);
        let mn8 = mn4.min(mn2[k + 4].min(mn2[k + 6]));
        let mx8 = mx4.max(mx2[k + 4].max(mx2[k + 6]));
        dark = dark.max(mn8.min(d[k + 8]));
        bright = bright.max(-(mx8.max(d[k + 8])));
    }
    // Both are ≤ 255 (differences of bytes) and ≥ 0 by the initial values.
    dark.max(bright) as u8
}

/// Pixels the compass test screens at once (one SIMD-width batch of bytes).
const BATCH: usize = 16;

/// Writes the FAST score ([`score_from_ring`]) of every pixel of the
/// rectangle `cols × rows` (half-open ranges) of `img` into `map` (packed,
/// `img.width()` bytes a row), 0 for pixels that are not corners at
/// `threshold`. Pixels outside the rectangle are left as they are. The
/// rectangle is clipped to the pixels at least [`RADIUS`] from the border.
///
/// Pixels go 16 at a time in saturating byte arithmetic, which the
/// compiler turns into SIMD (circle position `k` of 16 neighbouring pixels
/// is one contiguous run of a row). The high-speed test runs first, on the
/// compass pixels 1, 5, 9, 13: a 9-arc always covers two neighbouring ones,
/// so a batch where no pixel has two neighbouring compass pixels both
/// brighter or both darker by more than `threshold` is skipped; the others
/// get the full score, lane-wise.
pub fn fast_score_map(
    img: &ImageView<'_>,
    threshold: u8,
    cols: core::ops::Range<usize>,
    rows: core::ops::Range<usize>,
    map: &mut [u8],
) {
    let (w, h) = (img.width(), img.height());
    if w < 2 * RADIUS + 1 || h < 2 * RADIUS + 1 || map.len() < w * h {
        return;
    }
    let c0 = cols.start.max(RADIUS);
    let c1 = cols.end.min(w - RADIUS);
    let r0 = rows.start.max(RADIUS);
    let r1 = rows.end.min(h - RADIUS);
    if c0 >= c1 || r0 >= r1 {
        return;
    }
    let t = threshold;
    for r in r0..r1 {
        // The seven rows the circle touches, each `w` bytes.
        let mut lines: [&[u8]; 7] = [&[]; 7];
        for (j, line) in lines.iter_mut().enumerate() {
            match img.row(r + j - RADIUS) {
                Some(l) => *line = l,
                None => return,
            }
        }
        let Some(out) = map.get_mut(r * w..(r + 1) * w) else {
            return;
        };
        let mut c = c0;
        while c + BATCH <= c1 {
            if let Some(dst) = out.get_mut(c..c + BATCH) {
                dst.copy_from_slice(&batch(&lines, c, t));
            }
            c += BATCH;
        }
        // The last few pixels of the row, one at a time.
        for cc in c..c1 {
            let mut ring = [0u8; 16];
            for (rv, &(dx, dy)) in ring.iter_mut().zip(CIRCLE.iter()) {
                let line = lines[(dy + 3) as usize];
                *rv = line[(cc as isize + isize::from(dx)) as usize];
            }
            let s = score_from_ring(lines[3][cc], &ring);
            out[cc] = if s > t { s } else { 0 };
        }
    }
}

/// A batch of 16 byte lanes (one per pixel).
type Lanes = [u8; BATCH];

// Lane helpers as plain loops over fixed-size arrays (not `array::from_fn`,
// which the optimiser does not always inline): they become single SIMD
// instructions.
#[inline(always)]
fn vmin(a: &Lanes, b: &Lanes) -> Lanes {
    let mut o = [0u8; BATCH];
    for j in 0..BATCH {
        o[j] = a[j].min(b[j]);
    }
    o
}

#[inline(always)]
fn vmax(a: &Lanes, b: &Lanes) -> Lanes {
    let mut o = [0u8; BATCH];
    for j in 0..BATCH {
        o[j] = a[j].max(b[j]);
    }
    o
}

#[inline(always)]
fn vsub(a: &Lanes, b: &Lanes) -> Lanes {
    let mut o = [0u8; BATCH];
    for j in 0..BATCH {
        o[j] = a[j].saturating_sub(b[j]);
    }
    o
}

/// 16 bytes of `s` from `start` (zeros past its end).
#[inline(always)]
fn load(s: &[u8], start: usize) -> Lanes {
    let mut o = [0u8; BATCH];
    if let Some(src) = s.get(start..start + BATCH) {
        o.copy_from_slice(src);
    }
    o
}

#[inline(always)]
fn vany(a: &Lanes) -> bool {
    a.iter().fold(0u8, |m, &v| m | v) != 0
}

/// Circle position `k` of the 16 pixels `c … c + 15`: one contiguous run.
#[inline(always)]
fn run(lines: &[&[u8]; 7], c: usize, k: usize) -> Lanes {
    let (dx, dy) = CIRCLE[k];
    let start = (c as isize + isize::from(dx)) as usize;
    load(lines[(dy + 3) as usize], start)
}

/// FAST scores (0 where not above `t`) of the 16 pixels `c … c + 15` of
/// the middle row of `lines`. Lane arithmetic is saturating: `v − (p + t)`
/// is non-zero exactly where a circle pixel is brighter than `p + t`, so
/// "both brighter" is a `min` and "any" a `max`.
#[inline(always)]
fn batch(lines: &[&[u8]; 7], c: usize, t: u8) -> Lanes {
    let p = load(lines[3], c);
    let mut hi = [0u8; BATCH];
    for j in 0..BATCH {
        hi[j] = p[j].saturating_add(t);
    }
    let lo = vsub(&p, &[t; BATCH]);
    // Compass screen (pixels 1, 5, 9, 13): two neighbouring ones both
    // brighter or both darker.
    let (n, e, s, w) = (
        run(lines, c, 0),
        run(lines, c, 4),
        run(lines, c, 8),
        run(lines, c, 12),
    );
    let (bn, be, bs, bw) = (vsub(&n, &hi), vsub(&e, &hi), vsub(&s, &hi), vsub(&w, &hi));
    let (dn, de, ds, dw) = (vsub(&lo, &n), vsub(&lo, &e), vsub(&lo, &s), vsub(&lo, &w));
    let b2 = vmax(
        &vmax(&vmin(&bn, &be), &vmin(&be, &bs)),
        &vmax(&vmin(&bs, &bw), &vmin(&bw, &bn)),
    );
    let d2 = vmax(
        &vmax(&vmin(&dn, &de), &vmin(&de, &ds)),
        &vmax(&vmin(&ds, &dw), &vmin(&dw, &dn)),
    );
    if !vany(&vmax(&b2, &d2)) {
        return [0; BATCH];
    }
    // Full score: saturating differences on both sides, positions 16…23
    // repeating 0…7 so arcs need no wrap-around.
    let mut bright = [[0u8; BATCH]; 24];
    let mut dark = [[0u8; BATCH]; 24];
    for k in 0..16 {
        let v = run(lines, c, k);
        bright[k] = vsub(&v, &p);
        dark[k] = vsub(&p, &v);
    }
    for k in 0..8 {
        bright[k + 16] = bright[k];
        dark[k + 16] = dark[k];
    }
    let mut best = vmax(&arc_max_min(&bright), &arc_max_min(&dark));
    for b in best.iter_mut() {
        if *b <= t {
            *b = 0;
        }
    }
    best
}

/// Lane-wise `max` over the 16 arcs of 9 of the `min` along the arc.
#[inline(always)]
fn arc_max_min(side: &[Lanes; 24]) -> Lanes {
    let mut m2 = [[0u8; BATCH]; 23];
    for k in 0..23 {
        m2[k] = vmin(&side[k], &side[k + 1]);
    }
    let mut m4 = [[0u8; BATCH]; 21];
    for k in 0..21 {
        m4[k] = vmin(&m2[k], &m2[k + 2]);
    }
    let mut best = [0u8; BATCH];
    for k in 0..16 {
        let m9 = vmin(&vmin(&m4[k], &m4[k + 4]), &side[k + 8]);
        best = vmax(&best, &m9);
    }
    best
}

/// FAST score ([`score_from_ring`]) of the single pixel `(col, row)`, or
/// `None` closer than [`RADIUS`] to the border.
pub fn fast_score_at(img: &ImageView<'_>, col: usize, row: usize) -> Option<u8> {
    if col < RADIUS || row < RADIUS || col + RADIUS >= img.width() || row + RADIUS >= img.height() {
        return None;
    }
    let mut ring = [0u8; 16];
    for (rv, &(dx, dy)) in ring.iter_mut().zip(CIRCLE.iter()) {
        let x = (col as isize + isize::from(dx)) as usize;
        let y = (row as isize + isize::from(dy)) as usize;
        *rv = img.get(x, y)?;
    }
    Some(score_from_ring(img.get(col, row)?, &ring))
}

/// Sub-pixel offset `(dx, dy)` (each in `[−½, ½]` pixel) of the peak of the
/// FAST score at the local maximum `(col, row)`: the vertex of the parabola
/// through the score and its two neighbours, on each axis; 0 on an axis
/// where the three do not make a peak.
pub fn subpixel_peak(img: &ImageView<'_>, col: usize, row: usize) -> (f32, f32) {
    let s = |c: usize, r: usize| fast_score_at(img, c, r).map(f32::from);
    let vertex = |m: Option<f32>, c: Option<f32>, p: Option<f32>| match (m, c, p) {
        (Some(m), Some(c), Some(p)) => {
            let curv = m - 2.0 * c + p;
            if curv < 0.0 {
                (0.5 * (m - p) / curv).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    let centre = s(col, row);
    let dx = vertex(s(col.wrapping_sub(1), row), centre, s(col + 1, row));
    let dy = vertex(s(col, row.wrapping_sub(1)), centre, s(col, row + 1));
    (dx, dy)
}

/// Calls `f(col, row, score)` for every pixel of the rectangle `cols ×
/// rows` whose score in `map` (packed, `width` a row) is non-zero and a
/// 3 × 3 local maximum: strictly above the neighbours before it in raster
/// order and at least the ones after it, so of two equal neighbours exactly
/// one survives. The rectangle is clipped to one pixel inside the map.
pub fn for_each_local_maximum(
    map: &[u8],
    width: usize,
    height: usize,
    cols: core::ops::Range<usize>,
    rows: core::ops::Range<usize>,
    mut f: impl FnMut(usize, usize, u8),
) {
    if width < 3 || height < 3 || map.len() < width * height {
        return;
    }
    let c0 = cols.start.max(1);
    let c1 = cols.end.min(width - 1);
    let r0 = rows.start.max(1);
    let r1 = rows.end.min(height - 1);
    if c0 >= c1 {
        return;
    }
    for r in r0..r1 {
        let (Some(up), Some(mid), Some(down)) = (
            map.get((r - 1) * width..r * width),
            map.get(r * width..(r + 1) * width),
            map.get((r + 1) * width..(r + 2) * width),
        ) else {
            return;
        };
        // Most of a score map is 0: look at it 16 bytes at a time.
        let mut start = c0;
        while start < c1 {
            let end = (start + 16).min(c1);
            let chunk = &mid[start..end];
            if chunk.iter().fold(0u8, |m, &v| m | v) == 0 {
                start = end;
                continue;
            }
            for c in start..end {
                let s = mid[c];
                if s == 0 {
                    continue;
                }
                if s > up[c - 1]
                    && s > up[c]
                    && s > up[c + 1]
                    && s > mid[c - 1]
                    && s >= mid[c + 1]
                    && s >= down[c - 1]
                    && s >= down[c]
                    && s >= down[c + 1]
                {
                    f(c, r, s);
                }
            }
            start = end;
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    /// Corners of `img` (64 × 64) at `t` after non-maximum suppression, on
    /// the image smoothed by ORB's Gaussian: on an ideal step corner FAST's
    /// score is the full contrast on a plateau of pixels up to 3 px from the
    /// corner, and the smoothing makes it peak at the corner.
    fn corners(img: &ImageView<'_>, t: u8, out: &mut heapless::Vec<(usize, usize), 64>) {
        let mut map = [0u8; 64 * 64];
        let mut smooth = [0u8; 64 * 64];
        assert!(crate::vo::orb::blur::gaussian_blur_7x7(
            img,
            &mut map,
            &mut smooth
        ));
        let img = &ImageView::packed(&smooth, 64, 64).unwrap();
        let (w, h) = (img.width(), img.height());
        fast_score_map(img, t, 0..w, 0..h, &mut map);
        out.clear();
        for_each_local_maximum(&map, w, h, 0..w, 0..h, |c, r, _| {
            out.push((c, r)).unwrap();
        });
    }

    #[test]
    fn score_is_the_threshold_where_the_corner_vanishes() {
        // 9 contiguous circle pixels 40 brighter, the rest equal: score 40,
        // a corner at 39, not at 40.
        let mut ring = [100u8; 16];
        for k in 3..12 {
            ring[k] = 140;
        }
        assert_eq!(score_from_ring(100, &ring), 40);
        // One of them only 25 brighter: the arc's minimum decides.
        ring[7] = 125;
        assert_eq!(score_from_ring(100, &ring), 25);
        // 8 contiguous only: not a corner at all.
        let mut ring = [100u8; 16];
        for k in 0..8 {
            ring[k] = 20;
        }
        assert_eq!(score_from_ring(100, &ring), 0);
        // Darker arc wrapping around the start.
        let mut ring = [100u8; 16];
        for k in [12, 13, 14, 15, 0, 1, 2, 3, 4] {
            ring[k] = 30;
        }
        assert_eq!(score_from_ring(100, &ring), 70);
    }

    #[test]
    fn corners_of_a_rectangle_are_found_and_only_there() {
        // A bright 20 × 14 rectangle on a dark 64 × 64 background. After
        // the smoothing FAST answers 2 px inside each corner, the same for
        // all four.
        let mut data = [20u8; 64 * 64];
        let (x0, x1, y0, y1) = (20usize, 40usize, 25usize, 39usize);
        for r in y0..y1 {
            for c in x0..x1 {
                data[r * 64 + c] = 200;
            }
        }
        let img = ImageView::packed(&data, 64, 64).unwrap();
        let mut found = heapless::Vec::new();
        corners(&img, 20, &mut found);
        assert_eq!(found.len(), 4, "{found:?}");
        let truth = [(x0, y0), (x1 - 1, y0), (x0, y1 - 1), (x1 - 1, y1 - 1)];
        for (c, r) in truth {
            assert!(
                found
                    .iter()
                    .any(|&(fc, fr)| fc.abs_diff(c) <= 2 && fr.abs_diff(r) <= 2),
                "corner ({c}, {r}) missing from {found:?}"
            );
        }
    }

    #[test]
    fn checkerboard_corners_are_found() {
        // 12-pixel squares on 16..52: square corners (crossings) lie between
        // pixels 12k + 3 and 12k + 4, i.e. at 12k + 3.5. FAST answers within
        // 3.5 px of the crossings on both axes (X-junctions give a response
        // in each quadrant, outer corners one 2–3 px inside), never on the
        // edges between them or inside squares (4.5 px or more away).
        let mut data = [0u8; 64 * 64];
        for r in 0..64 {
            for c in 0..64 {
                let inside = (16..52).contains(&r) && (16..52).contains(&c);
                data[r * 64 + c] = if inside && (((r - 16) / 12 + (c - 16) / 12) % 2 == 0) {
                    220
                } else {
                    30
                };
            }
        }
        let img = ImageView::packed(&data, 64, 64).unwrap();
        let mut found = heapless::Vec::new();
        corners(&img, 20, &mut found);
        let off = |v: usize| {
            let d = (v as f32 + 0.5 - 4.0) % 12.0;
            d.min(12.0 - d)
        };
        for &(c, r) in &found {
            assert!(
                off(c) <= 3.5 && off(r) <= 3.5,
                "({c}, {r}) is not at a crossing: {found:?}"
            );
        }
        // Every crossing of the board, outer corners included, answers.
        for cy in (16..=52).step_by(12) {
            for cx in (16..=52).step_by(12) {
                let near = found.iter().any(|&(fc, fr)| {
                    (fc as f32 + 0.5 - cx as f32).abs() <= 3.5
                        && (fr as f32 + 0.5 - cy as f32).abs() <= 3.5
                });
                // Outer corners of the board are bright squares' corners
                // except the two dark ones (top-right, bottom-left).
                let outer_dark = (cx == 52 && cy == 16) || (cx == 16 && cy == 52);
                assert!(
                    near || outer_dark,
                    "crossing ({cx}, {cy}) silent: {found:?}"
                );
            }
        }
    }

    /// Refined peak of a smoothed bright quadrant with its corner at
    /// `(x0, 30.5)` (antialiased edges).
    fn refined_corner(x0: f32) -> (f32, f32) {
        let mut a = [0u8; 64 * 64];
        for r in 0..64 {
            for c in 0..64 {
                let cx = (c as f32 - x0 + 0.5).clamp(0.0, 1.0);
                let cy = (r as f32 - 30.5 + 0.5).clamp(0.0, 1.0);
                a[r * 64 + c] = (20.0 + 180.0 * cx * cy) as u8;
            }
        }
        let mut tmp = [0u8; 64 * 64];
        let mut sa = [0u8; 64 * 64];
        let img = ImageView::packed(&a, 64, 64).unwrap();
        assert!(crate::vo::orb::blur::gaussian_blur_7x7(
            &img, &mut tmp, &mut sa
        ));
        let sa = ImageView::packed(&sa, 64, 64).unwrap();
        let mut map = [0u8; 64 * 64];
        fast_score_map(&sa, 20, 0..64, 0..64, &mut map);
        let mut peak = None;
        for_each_local_maximum(&map, 64, 64, 0..64, 0..64, |c, r, _| peak = Some((c, r)));
        let (c, r) = peak.unwrap();
        assert_eq!(fast_score_at(&sa, c, r), Some(map[r * 64 + c]));
        let (dx, dy) = subpixel_peak(&sa, c, r);
        assert!(dx.abs() <= 0.5 && dy.abs() <= 0.5);
        (c as f32 + dx, r as f32 + dy)
    }

    #[test]
    fn subpixel_peak_follows_a_sub_pixel_shift() {
        // Moving the corner right by ½ px moves the refined peak right, and
        // not down. FAST scores are coarse, so the parabola under-reads the
        // shift (0.17 px here) where the integer peak would not move at all.
        let (xa, ya) = refined_corner(30.25);
        let (xb, yb) = refined_corner(30.75);
        assert!(xb - xa > 0.05 && xb - xa < 0.75, "{xa} -> {xb}");
        assert!((yb - ya).abs() < 0.2, "{ya} -> {yb}");
        let data = [0u8; 64 * 64];
        let img = ImageView::packed(&data, 64, 64).unwrap();
        assert_eq!(fast_score_at(&img, 2, 30), None);
        assert_eq!(subpixel_peak(&img, 30, 30), (0.0, 0.0));
    }

    #[test]
    fn flat_and_tiny_images_have_no_corners() {
        let data = [128u8; 64 * 64];
        let img = ImageView::packed(&data, 64, 64).unwrap();
        let mut found = heapless::Vec::new();
        corners(&img, 0, &mut found);
        assert!(found.is_empty());
        let tiny = ImageView::packed(&data[..25], 5, 5).unwrap();
        let mut map = [7u8; 25];
        fast_score_map(&tiny, 10, 0..5, 0..5, &mut map);
        assert_eq!(map, [7u8; 25]);
    }
}
