//! Window arithmetic of the tracker: bilinear sampling of a square grid,
//! Scharr gradients of a sampled patch, and the sums of one Gauss–Newton
//! step.
//!
//! Every patch is stored row-major with one row stride `B` =
//! [`block_stride`]`(n)` (the window side plus three, rounded up to
//! [`LANES`]), so each operation is one flat loop over `rows · B` values
//! that the compiler vectorises, with no per-row overhead. Columns past
//! those a patch needs are junk but finite; the gradients there are set to
//! zero (and mask weights are zero), so they add nothing to any sum.

use super::MAX_WINDOW;
use crate::image::ImageView;

/// Lanes of the vectorised loops and the unit of the row stride.
pub(super) const LANES: usize = 8;

/// `Σ a·b` over whole [`LANES`] chunks (a shorter tail is left out; every
/// patch length here is a multiple of `LANES`). One reduction per loop, so
/// the compiler keeps each of the `LANES` partial sums in vector lanes.
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    for (x, y) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum()
}

/// Row stride of the patches of an `n`-wide window: room for the window,
/// the one-pixel Scharr ring on both sides and the bilinear neighbour,
/// rounded up to [`LANES`].
pub(super) const fn block_stride(n: usize) -> usize {
    (n + 3).div_ceil(LANES) * LANES
}

/// Largest row stride.
pub(super) const MAX_STRIDE: usize = block_stride(MAX_WINDOW);
/// Values of a patch buffer: the template's `n + 3` source rows, plus two
/// rows of slack for the flat loops' last reads.
pub(super) const BLOCK: usize = MAX_STRIDE * (MAX_WINDOW + 5);

/// Loads the `rows × b` block of `img` whose top-left pixel is
/// `(c0, r0)` (integers held in `f32`, any value) into `out` as `f32`;
/// pixels outside the image take the nearest border pixel.
pub(super) fn load_block(
    img: &ImageView<'_>,
    c0: f32,
    r0: f32,
    rows: usize,
    b: usize,
    out: &mut [f32],
) {
    let (w, h) = (img.width(), img.height());
    let data = img.data();
    let stride = img.stride();
    let inside =
        c0 >= 0.0 && r0 >= 0.0 && c0 + b as f32 <= w as f32 && r0 + rows as f32 <= h as f32;
    if inside {
        let (c, r) = (c0 as usize, r0 as usize);
        for (j, o) in out.chunks_exact_mut(b).take(rows).enumerate() {
            let s = (r + j) * stride + c;
            match data.get(s..s + b) {
                Some(src) => {
                    // `b` is a multiple of LANES: whole chunks only.
                    for (o, v) in o.chunks_exact_mut(LANES).zip(src.chunks_exact(LANES)) {
                        for k in 0..LANES {
                            o[k] = f32::from(v[k]);
                        }
                    }
                }
                None => o.fill(0.0),
            }
        }
        return;
    }
    let mut cols = [0usize; MAX_STRIDE];
    for (i, c) in cols.iter_mut().take(b).enumerate() {
        *c = clamp_index(c0 + i as f32, w - 1);
    }
    for (j, o) in out.chunks_exact_mut(b).take(rows).enumerate() {
        let r = clamp_index(r0 + j as f32, h - 1);
        let line = data.get(r * stride..).unwrap_or(&[]);
        for (o, c) in o.iter_mut().zip(&cols) {
            *o = f32::from(line.get(*c).copied().unwrap_or(0));
        }
    }
}

/// Samples `img` bilinearly on the `rows × b` grid around `centre` (level
/// pixels) mapped through the 2 × 2 row-major `m`: grid cell `(i, j)` takes
/// the value at `centre + m·(i − pad, j − pad)`, pixels outside the image
/// the nearest border pixel. With `m` the identity this is the translated
/// block that [`load_block`] and [`bilinear`] give (`pad` = the window's
/// half-side plus its Scharr ring), one position per value instead of one
/// set of weights per block: the template of a warped window.
pub(super) fn warped_block(
    img: &ImageView<'_>,
    centre: [f32; 2],
    pad: f32,
    m: [f32; 4],
    rows: usize,
    b: usize,
    out: &mut [f32],
) {
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return;
    }
    let data = img.data();
    let stride = img.stride();
    // The grid's corners bound its footprint (the map is linear): inside
    // the image (with the bilinear neighbour) no sample needs clamping.
    let corner = |i: f32, j: f32| {
        let (ox, oy) = (i - pad, j - pad);
        (
            centre[0] + m[0] * ox + m[1] * oy,
            centre[1] + m[2] * ox + m[3] * oy,
        )
    };
    let (last_i, last_j) = ((b - 1) as f32, (rows.max(1) - 1) as f32);
    let corners = [
        corner(0.0, 0.0),
        corner(last_i, 0.0),
        corner(0.0, last_j),
        corner(last_i, last_j),
    ];
    let inside = corners.iter().all(|&(x, y)| {
        x >= 0.0 && y >= 0.0 && x + 1.0 < (w - 1) as f32 && y + 1.0 < (h - 1) as f32
    });
    let at = |c: f32, r: f32| -> f32 {
        let (c, r) = (clamp_index(c, w - 1), clamp_index(r, h - 1));
        f32::from(data.get(r * stride + c).copied().unwrap_or(0))
    };
    for (j, row) in out.chunks_exact_mut(b).take(rows).enumerate() {
        let (mut x, mut y) = corner(0.0, j as f32);
        for o in row.iter_mut() {
            let (fx, fy) = (libm::floorf(x), libm::floorf(y));
            let [w00, w10, w01, w11] = bilinear_weights(x - fx, y - fy);
            *o = if inside {
                let k = fy as usize * stride + fx as usize;
                match (data.get(k..k + 2), data.get(k + stride..k + stride + 2)) {
                    (Some(top), Some(bottom)) => {
                        w00 * f32::from(top[0])
                            + w10 * f32::from(top[1])
                            + w01 * f32::from(bottom[0])
                            + w11 * f32::from(bottom[1])
                    }
                    _ => 0.0,
                }
            } else {
                w00 * at(fx, fy)
                    + w10 * at(fx + 1.0, fy)
                    + w01 * at(fx, fy + 1.0)
                    + w11 * at(fx + 1.0, fy + 1.0)
            };
            x += m[0];
            y += m[2];
        }
    }
}

/// `v` clamped into `0 … hi` as an index (NaN → 0).
fn clamp_index(v: f32, hi: usize) -> usize {
    if !(v > 0.0) {
        0
    } else if v >= hi as f32 {
        hi
    } else {
        v as usize
    }
}

/// Bilinear weights of the fractional offset `(ax, ay)`:
/// `[(1−ax)(1−ay), ax(1−ay), (1−ax)ay, ax·ay]`.
pub(super) fn bilinear_weights(ax: f32, ay: f32) -> [f32; 4] {
    [
        (1.0 - ax) * (1.0 - ay),
        ax * (1.0 - ay),
        (1.0 - ax) * ay,
        ax * ay,
    ]
}

/// The four shifted views of a block that one bilinear output reads, each
/// `len` long: `(i), (i+1), (i+b), (i+b+1)`.
fn taps(src: &[f32], b: usize, len: usize) -> Option<[&[f32]; 4]> {
    Some([
        src.get(..len)?,
        src.get(1..len + 1)?,
        src.get(b..len + b)?,
        src.get(b + 1..len + b + 1)?,
    ])
}

/// `out[i] = Σ w·src[taps of i]` for `i < rows·b`: a block resampled at one
/// sub-pixel offset (`src` holds at least `rows + 1` rows and one value).
pub(super) fn bilinear(src: &[f32], b: usize, rows: usize, w: [f32; 4], out: &mut [f32]) {
    let len = rows * b;
    let (Some([s0, s1, s2, s3]), Some(out)) = (taps(src, b, len), out.get_mut(..len)) else {
        return;
    };
    for i in 0..len {
        out[i] = w[0] * s0[i] + w[1] * s1[i] + w[2] * s2[i] + w[3] * s3[i];
    }
}

/// From a padded patch `p` (`n + 2` rows of stride `b`, the window's
/// one-pixel ring included), the `n`-row window values `val` and Scharr
/// gradients `gx`, `gy` (grey levels per pixel, kernel
/// `[3 10 3]ᵀ[−1 0 1] / 32`), stride `b`; columns `n …` get zero gradient.
/// Bilinear sampling and the Scharr filter are both convolutions, so this
/// equals sampling Scharr images.
pub(super) fn scharr(
    p: &[f32],
    n: usize,
    b: usize,
    val: &mut [f32],
    gx: &mut [f32],
    gy: &mut [f32],
) {
    const A: f32 = 3.0 / 32.0;
    const C: f32 = 10.0 / 32.0;
    let len = n * b;
    let at = |o: usize| p.get(o..o + len);
    let (Some(u0), Some(u1), Some(u2), Some(m0), Some(m1), Some(m2), Some(d0), Some(d1), Some(d2)) = (
        at(0),
        at(1),
        at(2),
        at(b),
        at(b + 1),
        at(b + 2),
        at(2 * b),
        at(2 * b + 1),
        at(2 * b + 2),
    ) else {
        return;
    };
    let (Some(v), Some(x), Some(y)) = (val.get_mut(..len), gx.get_mut(..len), gy.get_mut(..len))
    else {
        return;
    };
    for i in 0..len {
        v[i] = m1[i];
        x[i] = A * (u2[i] - u0[i] + d2[i] - d0[i]) + C * (m2[i] - m0[i]);
        y[i] = A * (d0[i] - u0[i] + d2[i] - u2[i]) + C * (d1[i] - u1[i]);
    }
    for (x, y) in x.chunks_exact_mut(b).zip(y.chunks_exact_mut(b)) {
        x[n.min(b)..].fill(0.0);
        y[n.min(b)..].fill(0.0);
    }
}

/// `Σ gx², Σ gx·gy, Σ gy²` (the gradient matrix), each value weighted by
/// `w` when given.
pub(super) fn gradient_matrix(gx: &[f32], gy: &[f32], w: Option<&[f32]>) -> [f32; 3] {
    match w {
        None => [dot(gx, gx), dot(gx, gy), dot(gy, gy)],
        Some(w) => {
            let mut g = [0.0f32; 3];
            for ((x, y), w) in gx.iter().zip(gy).zip(w) {
                g[0] += w * x * x;
                g[1] += w * x * y;
                g[2] += w * y * y;
            }
            g
        }
    }
}

/// `Σ (J − I)·gx, Σ (J − I)·gy` over `rows · b` values, `J` resampled from
/// the block `src` with weights `w`: the right-hand side of one unmasked
/// step. `residual` is scratch for `J − I`.
#[allow(clippy::too_many_arguments)]
pub(super) fn bilinear_mismatch(
    src: &[f32],
    b: usize,
    rows: usize,
    w: [f32; 4],
    val: &[f32],
    gx: &[f32],
    gy: &[f32],
    residual: &mut [f32],
) -> [f32; 2] {
    let len = rows * b;
    let (Some([s0, s1, s2, s3]), Some(val), Some(gx), Some(gy), Some(e)) = (
        taps(src, b, len),
        val.get(..len),
        gx.get(..len),
        gy.get(..len),
        residual.get_mut(..len),
    ) else {
        return [0.0; 2];
    };
    for i in 0..len {
        e[i] = w[0] * s0[i] + w[1] * s1[i] + w[2] * s2[i] + w[3] * s3[i] - val[i];
    }
    [dot(e, gx), dot(e, gy)]
}

/// Weighted step sums for masked windows: the gradient matrix and the
/// right-hand side over the values with `w ≠ 0`, and `Σ w`.
pub(super) fn masked_step_sums(
    j: &[f32],
    i: &[f32],
    gx: &[f32],
    gy: &[f32],
    w: &[f32],
) -> ([f32; 3], [f32; 2], f32) {
    let mut g = [0.0f32; 3];
    let mut b = [0.0f32; 2];
    let mut count = 0.0f32;
    for ((((j, i), x), y), w) in j.iter().zip(i).zip(gx).zip(gy).zip(w) {
        let d = (j - i) * w;
        b[0] += d * x;
        b[1] += d * y;
        g[0] += w * x * x;
        g[1] += w * x * y;
        g[2] += w * y * y;
        count += w;
    }
    (g, b, count)
}

/// Mean of `|j − i|` over the first `n` columns of `n` rows of stride `b`,
/// weighted by `w` when given (`INFINITY` when nothing counts).
pub(super) fn mean_abs_difference(
    j: &[f32],
    i: &[f32],
    w: Option<&[f32]>,
    n: usize,
    b: usize,
) -> f32 {
    let mut sum = 0.0f32;
    let mut count = 0.0f32;
    let rows = j.chunks_exact(b).zip(i.chunks_exact(b)).enumerate().take(n);
    for (r, (jr, ir)) in rows {
        let wr = w.and_then(|w| w.get(r * b..r * b + b));
        for c in 0..n.min(b) {
            let wt = wr.and_then(|w| w.get(c)).copied().unwrap_or(1.0);
            sum += wt * (jr[c] - ir[c]).abs();
            count += wt;
        }
    }
    if count > 0.0 {
        sum / count
    } else {
        f32::INFINITY
    }
}

/// Minimum eigenvalue of the symmetric `[[a, b], [b, c]]`.
pub(super) fn min_eigenvalue([a, b, c]: [f32; 3]) -> f32 {
    let d = a - c;
    0.5 * (a + c - libm::sqrtf(d * d + 4.0 * b * b))
}
