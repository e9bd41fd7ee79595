//! Window arithmetic of the tracker: bilinear sampling of a square grid,
//! Scharr gradients of a sampled patch, and the sums of one Gauss–Newton
//! step. Flat `n × n` arrays (row-major) that the compiler vectorises.

use crate::image::ImageView;

/// Samples `img` bilinearly at `(x0 + i, y0 + j)` for `i, j` in `0 … n−1`
/// into `out[j·n + i]`. One fractional offset serves the whole grid, so the
/// four weights are computed once. Positions outside the image take the
/// nearest border pixel (replicated border); any `x0`, `y0` is safe.
pub(super) fn sample_grid(img: &ImageView<'_>, x0: f32, y0: f32, n: usize, out: &mut [f32]) {
    let fx = libm::floorf(x0);
    let fy = libm::floorf(y0);
    let ax = x0 - fx;
    let ay = y0 - fy;
    let w00 = (1.0 - ax) * (1.0 - ay);
    let w01 = ax * (1.0 - ay);
    let w10 = (1.0 - ax) * ay;
    let w11 = ax * ay;
    let (w, h) = (img.width(), img.height());
    let out = &mut out[..n * n];
    let inside = fx >= 0.0
        && fy >= 0.0
        && fx + n as f32 <= (w - 1) as f32
        && fy + n as f32 <= (h - 1) as f32;
    if inside && sample_inside(img, fx as usize, fy as usize, [w00, w01, w10, w11], n, out) {
        return;
    }
    // Replicated border: clamp every index (slow path, near edges only).
    let clamp = |v: f32, hi: usize| -> usize {
        if !(v > 0.0) {
            0
        } else if v >= hi as f32 {
            hi
        } else {
            v as usize
        }
    };
    let data = img.data();
    let stride = img.stride();
    let px = |c: usize, r: usize| f32::from(data.get(r * stride + c).copied().unwrap_or(0));
    for (j, row) in out.chunks_exact_mut(n).enumerate() {
        let r0 = clamp(fy + j as f32, h - 1);
        let r1 = clamp(fy + j as f32 + 1.0, h - 1);
        for (i, o) in row.iter_mut().enumerate() {
            let c0 = clamp(fx + i as f32, w - 1);
            let c1 = clamp(fx + i as f32 + 1.0, w - 1);
            *o = w00 * px(c0, r0) + w01 * px(c1, r0) + w10 * px(c0, r1) + w11 * px(c1, r1);
        }
    }
}

/// Fast path of [`sample_grid`]: the grid and its right/bottom neighbours
/// are inside. `false` if a row could not be borrowed (never, for views that
/// passed the caller's bounds test).
fn sample_inside(
    img: &ImageView<'_>,
    c: usize,
    r: usize,
    [w00, w01, w10, w11]: [f32; 4],
    n: usize,
    out: &mut [f32],
) -> bool {
    let data = img.data();
    let stride = img.stride();
    for (j, o) in out.chunks_exact_mut(n).enumerate() {
        let s = (r + j) * stride + c;
        let (Some(a), Some(b)) = (
            data.get(s..s + n + 1),
            data.get(s + stride..s + stride + n + 1),
        ) else {
            return false;
        };
        for (i, v) in o.iter_mut().enumerate() {
            *v = w00 * f32::from(a[i])
                + w01 * f32::from(a[i + 1])
                + w10 * f32::from(b[i])
                + w11 * f32::from(b[i + 1]);
        }
    }
    true
}

/// From a `(n+2) × (n+2)` sampled patch `p`, the `n × n` interior values
/// `val` and their Scharr gradients `gx`, `gy` in grey levels per pixel
/// (kernel `[3 10 3]ᵀ[−1 0 1] / 32`). Bilinear sampling and the Scharr
/// filter are both convolutions, so this equals sampling Scharr images.
pub(super) fn scharr(p: &[f32], n: usize, val: &mut [f32], gx: &mut [f32], gy: &mut [f32]) {
    let s = n + 2;
    const A: f32 = 3.0 / 32.0;
    const B: f32 = 10.0 / 32.0;
    for r in 0..n {
        let (Some(up), Some(mid), Some(dn)) = (
            p.get(r * s..r * s + s),
            p.get((r + 1) * s..(r + 1) * s + s),
            p.get((r + 2) * s..(r + 2) * s + s),
        ) else {
            return;
        };
        let o = r * n..r * n + n;
        let (Some(v), Some(x), Some(y)) =
            (val.get_mut(o.clone()), gx.get_mut(o.clone()), gy.get_mut(o))
        else {
            return;
        };
        for c in 0..n {
            v[c] = mid[c + 1];
            x[c] = A * (up[c + 2] - up[c] + dn[c + 2] - dn[c]) + B * (mid[c + 2] - mid[c]);
            y[c] = A * (dn[c] - up[c] + dn[c + 2] - up[c + 2]) + B * (dn[c + 1] - up[c + 1]);
        }
    }
}

/// Lanes of the vectorised sums.
const LANES: usize = 8;

/// `Σ gx², Σ gx·gy, Σ gy²` (the gradient matrix), each pixel weighted by
/// `w` when given.
pub(super) fn gradient_matrix(gx: &[f32], gy: &[f32], w: Option<&[f32]>) -> [f32; 3] {
    let mut a = [[0.0f32; LANES]; 3];
    let mut tail = [0.0f32; 3];
    match w {
        None => {
            let cx = gx.chunks_exact(LANES);
            let cy = gy.chunks_exact(LANES);
            let (rx, ry) = (cx.remainder(), cy.remainder());
            for (x, y) in cx.zip(cy) {
                for k in 0..LANES {
                    a[0][k] += x[k] * x[k];
                    a[1][k] += x[k] * y[k];
                    a[2][k] += y[k] * y[k];
                }
            }
            for (x, y) in rx.iter().zip(ry) {
                tail[0] += x * x;
                tail[1] += x * y;
                tail[2] += y * y;
            }
        }
        Some(w) => {
            for ((x, y), w) in gx.iter().zip(gy).zip(w) {
                tail[0] += w * x * x;
                tail[1] += w * x * y;
                tail[2] += w * y * y;
            }
        }
    }
    [
        a[0].iter().sum::<f32>() + tail[0],
        a[1].iter().sum::<f32>() + tail[1],
        a[2].iter().sum::<f32>() + tail[2],
    ]
}

/// `Σ (j − i)·gx, Σ (j − i)·gy`: the right-hand side of one step.
pub(super) fn mismatch_vector(j: &[f32], i: &[f32], gx: &[f32], gy: &[f32]) -> [f32; 2] {
    let mut bx = [0.0f32; LANES];
    let mut by = [0.0f32; LANES];
    let cj = j.chunks_exact(LANES);
    let ci = i.chunks_exact(LANES);
    let cx = gx.chunks_exact(LANES);
    let cy = gy.chunks_exact(LANES);
    let (rj, ri, rx, ry) = (
        cj.remainder(),
        ci.remainder(),
        cx.remainder(),
        cy.remainder(),
    );
    for (((j, i), x), y) in cj.zip(ci).zip(cx).zip(cy) {
        for k in 0..LANES {
            let d = j[k] - i[k];
            bx[k] += d * x[k];
            by[k] += d * y[k];
        }
    }
    let mut t = [0.0f32; 2];
    for (((j, i), x), y) in rj.iter().zip(ri).zip(rx).zip(ry) {
        let d = j - i;
        t[0] += d * x;
        t[1] += d * y;
    }
    [bx.iter().sum::<f32>() + t[0], by.iter().sum::<f32>() + t[1]]
}

/// Weighted step sums for masked windows: the gradient matrix and the
/// right-hand side over the pixels with `w ≠ 0`, and `Σ w`.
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

/// Mean of `|j − i|`, weighted by `w` when given (`INFINITY` when no weight).
pub(super) fn mean_abs_difference(j: &[f32], i: &[f32], w: Option<&[f32]>) -> f32 {
    match w {
        None => {
            let mut s = [0.0f32; LANES];
            let cj = j.chunks_exact(LANES);
            let ci = i.chunks_exact(LANES);
            let (rj, ri) = (cj.remainder(), ci.remainder());
            for (j, i) in cj.zip(ci) {
                for k in 0..LANES {
                    s[k] += (j[k] - i[k]).abs();
                }
            }
            let t: f32 = rj.iter().zip(ri).map(|(j, i)| (j - i).abs()).sum();
            let n = j.len().min(i.len());
            if n == 0 {
                f32::INFINITY
            } else {
                (s.iter().sum::<f32>() + t) / n as f32
            }
        }
        Some(w) => {
            let mut s = 0.0f32;
            let mut c = 0.0f32;
            for ((j, i), w) in j.iter().zip(i).zip(w) {
                s += w * (j - i).abs();
                c += w;
            }
            if c > 0.0 {
                s / c
            } else {
                f32::INFINITY
            }
        }
    }
}

/// Minimum eigenvalue of the symmetric `[[a, b], [b, c]]`.
pub(super) fn min_eigenvalue([a, b, c]: [f32; 3]) -> f32 {
    let d = a - c;
    0.5 * (a + c - libm::sqrtf(d * d + 4.0 * b * b))
}
