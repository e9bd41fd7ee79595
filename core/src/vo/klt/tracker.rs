//! The pyramidal Lucas–Kanade tracker (Bouguet's formulation, as OpenCV's
//! `calcOpticalFlowPyrLK`): coarse-to-fine Gauss–Newton on the sum of
//! squared differences over a square window, the template's gradients fixed
//! (inverse-compositional flavour), with forward–backward and photometric
//! checks.
//!
//! A point may come with a predicted *warp*: the 2 × 2 linear map that takes
//! small offsets around it in the previous image to offsets around its
//! position in the next (the odometry predicts it from the landmark's depth
//! and the predicted motion). The template is then resampled through the
//! warp's inverse, so that it looks as the patch should look in the next
//! image, and the search stays a translation (its fast path, one set of
//! bilinear weights per window, unchanged). Without it a patch that grows
//! or shrinks between the frames (a near object as the rig drives by) pulls
//! the translational fit towards its strongest gradients, a pixel or more
//! off the point. With a mask, a warped template keeps the mask weights of
//! its unwarped window (a warp changes the footprint by a few pixels at
//! most; the mask is a broad field-of-view boundary).

use super::patch::{
    bilinear, bilinear_mismatch, bilinear_weights, block_stride, gradient_matrix, load_block,
    masked_step_sums, mean_abs_difference, min_eigenvalue, scharr, warped_block, BLOCK, MAX_STRIDE,
};
use super::{KltError, KltMask, KltParams, TrackStatus, TrackedPoint};
use crate::image::ImageView;

/// Per-window working memory (eight patches of [`BLOCK`] values, 45 KiB
/// at [`super::MAX_WINDOW`] = 31), held by the tracker so that a call needs no
/// large stack frame.
#[derive(Clone, Debug)]
struct Scratch {
    /// Source pixels of the patch being resampled.
    block: [f32; BLOCK],
    /// The template with its Scharr ring.
    padded: [f32; BLOCK],
    val: [f32; BLOCK],
    gx: [f32; BLOCK],
    gy: [f32; BLOCK],
    /// The next image's window (masked steps and the photometric error).
    next: [f32; BLOCK],
    weight_prev: [f32; BLOCK],
    weight: [f32; BLOCK],
}

/// Pyramidal KLT tracker for consecutive frames of one camera.
///
/// Build one [`crate::image::Pyramid`] (factor 2, at least
/// [`KltParams::levels`] levels) per frame, once: frame `t`'s levels are
/// `next` in the call that tracks `t−1 → t` and `prev` in the call that
/// tracks `t → t+1`. The tracker takes the levels as slices of views
/// (`pyramid.levels()`, or those of [`crate::image::Pyramid::from_storage`] over a buffer a pyramid
/// was built into earlier, which lets a frame loop keep two buffers and
/// alternate them). It holds only its parameters and scratch memory, so one
/// tracker can serve every camera in turn.
#[derive(Clone, Debug)]
pub struct KltTracker {
    params: KltParams,
    scratch: Scratch,
}

/// Which pass of a point is running: the forward pass computes the
/// photometric error, the backward pass does not need it.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Pass {
    Forward,
    Backward,
}

/// Inputs of one pass that do not change from point to point.
struct Frames<'p, 'a> {
    prev: &'p [ImageView<'a>],
    next: &'p [ImageView<'a>],
    mask: Option<&'p KltMask<'p>>,
}

impl KltTracker {
    /// A tracker with checked parameters.
    pub fn new(params: KltParams) -> Result<Self, KltError> {
        params.validate()?;
        Ok(Self {
            params,
            scratch: Scratch {
                block: [0.0; BLOCK],
                padded: [0.0; BLOCK],
                val: [0.0; BLOCK],
                gx: [0.0; BLOCK],
                gy: [0.0; BLOCK],
                next: [0.0; BLOCK],
                weight_prev: [0.0; BLOCK],
                weight: [0.0; BLOCK],
            },
        })
    }

    /// The parameters.
    pub fn params(&self) -> &KltParams {
        &self.params
    }

    /// Tracks `points` (`[col, row]`, level-0 pixels of `prev`) into `next`
    /// (`prev`, `next`: pyramid levels, finest first, equal sizes level by
    /// level; only the first [`KltParams::levels`] are used),
    /// writing one result per point into `out[..points.len()]`; returns how
    /// many are [`TrackStatus::Tracked`].
    ///
    /// `guesses`, one per point, are predicted positions in `next` (from the
    /// pose, say); without them each point starts where it was. `mask`
    /// (level-0 size, `0` = no image, shared by both frames: the hybrid
    /// image's valid area, summarised once per camera by [`KltMask::build`])
    /// keeps invalid pixels out of every window. Any
    /// image content (black, noise) gives statuses, never a panic.
    pub fn track(
        &mut self,
        prev: &[ImageView<'_>],
        next: &[ImageView<'_>],
        mask: Option<&KltMask<'_>>,
        points: &[[f32; 2]],
        guesses: Option<&[[f32; 2]]>,
        out: &mut [TrackedPoint],
    ) -> Result<usize, KltError> {
        self.track_warped(prev, next, mask, points, guesses, None, out)
    }

    /// [`Self::track`] with a predicted warp per point (see the module
    /// documentation): `warps[i]`, when given and `Some`, is the row-major
    /// `[a₀₀, a₀₁, a₁₀, a₁₁]` that maps an offset around point `i` in `prev`
    /// to the offset around it in `next` (pixels per pixel, the same at every
    /// level). A warp that is not finite, or whose determinant is outside
    /// [`MIN_WARP_SCALE`]² … `1/MIN_WARP_SCALE²`, is ignored.
    #[allow(clippy::too_many_arguments)]
    pub fn track_warped(
        &mut self,
        prev: &[ImageView<'_>],
        next: &[ImageView<'_>],
        mask: Option<&KltMask<'_>>,
        points: &[[f32; 2]],
        guesses: Option<&[[f32; 2]]>,
        warps: Option<&[Option<[f32; 4]>]>,
        out: &mut [TrackedPoint],
    ) -> Result<usize, KltError> {
        let p = self.params;
        for pyr in [prev, next] {
            if pyr.len() < p.levels {
                return Err(KltError::TooFewLevels {
                    needed: p.levels,
                    got: pyr.len(),
                });
            }
        }
        for k in 0..p.levels {
            let (a, b) = (prev.get(k), next.get(k));
            let same = match (a, b) {
                (Some(a), Some(b)) => a.width() == b.width() && a.height() == b.height(),
                _ => false,
            };
            if !same {
                return Err(KltError::SizeMismatch { level: k });
            }
        }
        if let (Some(m), Some(base)) = (mask, prev.first()) {
            if m.view().width() != base.width() || m.view().height() != base.height() {
                return Err(KltError::MaskSizeMismatch);
            }
        }
        if let Some(g) = guesses {
            if g.len() != points.len() {
                return Err(KltError::GuessCountMismatch {
                    points: points.len(),
                    guesses: g.len(),
                });
            }
        }
        if let Some(w) = warps {
            if w.len() != points.len() {
                return Err(KltError::WarpCountMismatch {
                    points: points.len(),
                    warps: w.len(),
                });
            }
        }
        if out.len() < points.len() {
            return Err(KltError::OutputTooShort {
                needed: points.len(),
                got: out.len(),
            });
        }
        // Reborrow the mask with the pyramids' lifetime bound (views are Copy).
        let mask_view = mask.copied();
        let forward = Frames {
            prev,
            next,
            mask: mask_view.as_ref(),
        };
        let backward = Frames {
            prev: next,
            next: prev,
            mask: mask_view.as_ref(),
        };
        let mut tracked = 0;
        for (idx, (pt, o)) in points.iter().zip(out.iter_mut()).enumerate() {
            let guess = guesses.and_then(|g| g.get(idx)).copied().unwrap_or(*pt);
            let warp = warps
                .and_then(|w| w.get(idx).copied().flatten())
                .and_then(Warp::new);
            *o = self.track_point(&forward, &backward, *pt, guess, warp);
            if o.status == TrackStatus::Tracked {
                tracked += 1;
            }
        }
        Ok(tracked)
    }

    /// Forward pass, photometric check, backward pass of one point.
    fn track_point(
        &mut self,
        forward: &Frames<'_, '_>,
        backward: &Frames<'_, '_>,
        start: [f32; 2],
        guess: [f32; 2],
        warp: Option<Warp>,
    ) -> TrackedPoint {
        let (pos, status, error) = self.track_pass(forward, start, guess, warp, Pass::Forward);
        if status != TrackStatus::Tracked {
            return TrackedPoint::rejected(pos, status);
        }
        if let Some(max) = self.params.max_error {
            if !(error <= max) {
                return TrackedPoint {
                    position: pos,
                    status: TrackStatus::PhotometricMismatch,
                    error,
                    fb_distance: f32::INFINITY,
                };
            }
        }
        let Some(threshold) = self.params.fb_threshold else {
            return TrackedPoint {
                position: pos,
                status,
                error,
                fb_distance: 0.0,
            };
        };
        // The backward pass starts at the start (it only has to confirm it,
        // as VINS-Fusion's flow-back does), on the finest `fb_levels`.
        let back_warp = warp.map(|w| w.inverse());
        let (back, back_status, _) =
            self.track_pass(backward, pos, start, back_warp, Pass::Backward);
        let fb_distance = if back_status == TrackStatus::Tracked {
            libm::hypotf(back[0] - start[0], back[1] - start[1])
        } else {
            f32::INFINITY
        };
        TrackedPoint {
            position: pos,
            status: if fb_distance <= threshold {
                TrackStatus::Tracked
            } else {
                TrackStatus::ForwardBackwardFailed
            },
            error,
            fb_distance,
        }
    }

    /// One coarse-to-fine Lucas–Kanade pass from `start` in `f.prev` towards
    /// `guess` in `f.next`, the template resampled through `warp` when one
    /// is given: the position found, its status and (forward pass) the mean
    /// absolute difference of the windows.
    fn track_pass(
        &mut self,
        f: &Frames<'_, '_>,
        start: [f32; 2],
        guess: [f32; 2],
        warp: Option<Warp>,
        pass: Pass,
    ) -> ([f32; 2], TrackStatus, f32) {
        let p = self.params;
        let n = p.window;
        let st = block_stride(n);
        let nn = n * st;
        let half = (n / 2) as f32;
        let (Some(base), Some(base_next)) = (f.prev.first(), f.next.first()) else {
            return (start, TrackStatus::OutOfImage, f32::INFINITY);
        };
        let (w0, h0) = (base.width() as f32, base.height() as f32);
        let finite = start.iter().chain(guess.iter()).all(|v| v.is_finite());
        if !finite || !window_inside(start, half, w0, h0) {
            return (start, TrackStatus::OutOfImage, f32::INFINITY);
        }
        if let Some(m) = f.mask {
            if !mask_valid(m.view(), start) {
                return (start, TrackStatus::Masked, f32::INFINITY);
            }
        }
        let min_count = p.min_valid_fraction * (n * n) as f32;
        let s = &mut self.scratch;
        // Displacement next − prev in the current level's pixels.
        let mut d = [0.0f32; 2];
        let mut ratio_above = [0.0f32; 2];
        // Whether the last level run used per-pixel mask weights.
        let mut level_masked = false;
        let levels = match pass {
            Pass::Forward => p.levels,
            Pass::Backward => p.fb_levels.min(p.levels),
        };
        for k in (0..levels).rev() {
            let (Some(img_prev), Some(img_next)) = (f.prev.get(k), f.next.get(k)) else {
                return (start, TrackStatus::OutOfImage, f32::INFINITY);
            };
            let (wk, hk) = (img_prev.width() as f32, img_prev.height() as f32);
            let ratio = [wk / w0, hk / h0];
            if k == levels - 1 {
                d = [
                    (guess[0] - start[0]) * ratio[0],
                    (guess[1] - start[1]) * ratio[1],
                ];
            } else {
                d = [
                    d[0] * ratio[0] / ratio_above[0],
                    d[1] * ratio[1] / ratio_above[1],
                ];
            }
            ratio_above = ratio;
            let pk = [
                (start[0] + 0.5) * ratio[0] - 0.5,
                (start[1] + 0.5) * ratio[1] - 0.5,
            ];

            // Template: values and gradients of the previous image's window
            // (resampled through the warp's inverse: as it should look in
            // the next image).
            match warp.filter(|_| k < WARP_LEVELS) {
                None => {
                    let (ox, oy) = (pk[0] - half - 1.0, pk[1] - half - 1.0);
                    let (fx, fy) = (libm::floorf(ox), libm::floorf(oy));
                    load_block(img_prev, fx, fy, n + 3, st, &mut s.block);
                    let w = bilinear_weights(ox - fx, oy - fy);
                    bilinear(&s.block, st, n + 2, w, &mut s.padded);
                }
                Some(w) => warped_block(img_prev, pk, half + 1.0, w.inv, n + 2, st, &mut s.padded),
            }
            scharr(&s.padded, n, st, &mut s.val, &mut s.gx, &mut s.gy);
            // With a mask, windows whose footprints (the template's, and the
            // next image's over every place this level may reach: the runaway
            // rule below bounds it to the window radius) are wholly valid take
            // the unmasked path; only windows at the mask's edge pay for
            // per-pixel weights.
            let q_start = add(pk, d);
            let mask = f.mask.filter(|m| {
                !(region_valid(m, pk, half + 1.0, ratio)
                    && region_valid(m, q_start, 2.0 * half + 1.0, ratio))
            });
            level_masked = mask.is_some();
            if let Some(m) = mask {
                mask_weights(m.view(), pk, half, n, ratio, &mut s.weight_prev);
            }
            let masked = mask.is_some();
            let mut g = if masked {
                gradient_matrix(&s.gx[..nn], &s.gy[..nn], Some(&s.weight_prev[..nn]))
            } else {
                gradient_matrix(&s.gx[..nn], &s.gy[..nn], None)
            };
            let count = if masked {
                s.weight_prev[..nn].iter().sum::<f32>()
            } else {
                (n * n) as f32
            };
            if count < min_count.max(1.0) {
                if k == 0 {
                    return (add(pk, d), TrackStatus::Masked, f32::INFINITY);
                }
                continue;
            }
            let textured = min_eigenvalue(g) / count >= p.min_eigenvalue
                && g[0] * g[2] - g[1] * g[1] > f32::EPSILON;
            if !textured {
                if k == 0 {
                    return (add(pk, d), TrackStatus::LowTexture, f32::INFINITY);
                }
                continue;
            }

            // Gauss–Newton on the displacement.
            let mut q = q_start;
            let q_level = q;
            let mut converged = false;
            let mut masked_out = false;
            let mut prev_step = [0.0f32; 2];
            for it in 0..p.max_iterations {
                let (ox, oy) = (q[0] - half, q[1] - half);
                let (fx, fy) = (libm::floorf(ox), libm::floorf(oy));
                load_block(img_next, fx, fy, n + 1, st, &mut s.block);
                let w = bilinear_weights(ox - fx, oy - fy);
                let b = if let Some(m) = mask {
                    bilinear(&s.block, st, n, w, &mut s.next);
                    mask_weights(m.view(), q, half, n, ratio, &mut s.weight);
                    for (w, wp) in s.weight[..nn].iter_mut().zip(&s.weight_prev[..nn]) {
                        *w *= wp;
                    }
                    let (gm, b, c) = masked_step_sums(
                        &s.next[..nn],
                        &s.val[..nn],
                        &s.gx[..nn],
                        &s.gy[..nn],
                        &s.weight[..nn],
                    );
                    if c < min_count.max(1.0) {
                        masked_out = true;
                        break;
                    }
                    g = gm;
                    b
                } else {
                    bilinear_mismatch(&s.block, st, n, w, &s.val, &s.gx, &s.gy, &mut s.next)
                };
                let det = g[0] * g[2] - g[1] * g[1];
                if !(det > f32::EPSILON) {
                    break;
                }
                let step = [
                    (g[1] * b[1] - g[2] * b[0]) / det,
                    (g[1] * b[0] - g[0] * b[1]) / det,
                ];
                q = add(q, step);
                if !(q[0].is_finite() && q[1].is_finite()) {
                    return (start, TrackStatus::Diverged, f32::INFINITY);
                }
                let (ux, uy) = (q[0] - q_level[0], q[1] - q_level[1]);
                if ux * ux + uy * uy > half * half {
                    // A level refines what the coarser ones found; moving
                    // more than the window's radius means it has run away.
                    return (unscale(q, ratio), TrackStatus::Diverged, f32::INFINITY);
                }
                if !(q[0] >= -half
                    && q[1] >= -half
                    && q[0] <= wk - 1.0 + half
                    && q[1] <= hk - 1.0 + half)
                {
                    // The window has left this level's image.
                    return (unscale(q, ratio), TrackStatus::OutOfImage, f32::INFINITY);
                }
                if step[0] * step[0] + step[1] * step[1] <= p.epsilon * p.epsilon {
                    converged = true;
                    break;
                }
                if it > 0
                    && (step[0] + prev_step[0]).abs() < 0.01
                    && (step[1] + prev_step[1]).abs() < 0.01
                {
                    // Oscillating between two places: take the middle.
                    q = [q[0] - 0.5 * step[0], q[1] - 0.5 * step[1]];
                    converged = true;
                    break;
                }
                prev_step = step;
            }
            if masked_out {
                // The window moved onto too many masked pixels: at level 0 a
                // status; coarser, the level is skipped (its pixels mix in
                // the masked area sooner) and `d` stays as it came in.
                if k == 0 {
                    return (q, TrackStatus::Masked, f32::INFINITY);
                }
                continue;
            }
            d = [q[0] - pk[0], q[1] - pk[1]];
            if k == 0 && !converged {
                return (q, TrackStatus::Diverged, f32::INFINITY);
            }
        }

        let end = add(start, d);
        if !window_inside(end, half, w0, h0) {
            return (end, TrackStatus::OutOfImage, f32::INFINITY);
        }
        if let Some(m) = f.mask {
            if !mask_valid(m.view(), end) {
                return (end, TrackStatus::Masked, f32::INFINITY);
            }
        }
        let error = if pass == Pass::Forward {
            // The template at level 0 is still in the scratch (level 0 ran last
            // and was not skipped: skipping level 0 returns above).
            let (ox, oy) = (end[0] - half, end[1] - half);
            let (fx, fy) = (libm::floorf(ox), libm::floorf(oy));
            load_block(base_next, fx, fy, n + 1, st, &mut s.block);
            bilinear(
                &s.block,
                st,
                n,
                bilinear_weights(ox - fx, oy - fy),
                &mut s.next,
            );
            if let (Some(m), true) = (f.mask, level_masked) {
                mask_weights(m.view(), end, half, n, [1.0, 1.0], &mut s.weight);
                for (w, wp) in s.weight[..nn].iter_mut().zip(&s.weight_prev[..nn]) {
                    *w *= wp;
                }
                mean_abs_difference(&s.next[..nn], &s.val[..nn], Some(&s.weight[..nn]), n, st)
            } else {
                mean_abs_difference(&s.next[..nn], &s.val[..nn], None, n, st)
            }
        } else {
            0.0
        };
        (end, TrackStatus::Tracked, error)
    }
}

/// The finest levels whose templates follow a point's warp: they set the
/// accuracy; the coarser ones only bring the point within their reach,
/// which a translation does as well at a quarter of the cost.
const WARP_LEVELS: usize = 2;

/// Smallest scale a warp may have along any direction (and largest its
/// inverse): [`KltTracker::track_warped`] ignores warps whose determinant
/// is outside `MIN_WARP_SCALE² … 1/MIN_WARP_SCALE²`.
pub const MIN_WARP_SCALE: f32 = 0.5;

/// A checked warp and its inverse (row-major 2 × 2).
#[derive(Clone, Copy, Debug)]
struct Warp {
    fwd: [f32; 4],
    inv: [f32; 4],
}

impl Warp {
    /// The warp `m` when it is finite and its determinant is within the
    /// bounds of [`MIN_WARP_SCALE`].
    fn new(m: [f32; 4]) -> Option<Self> {
        let det = m[0] * m[3] - m[1] * m[2];
        let lo = MIN_WARP_SCALE * MIN_WARP_SCALE;
        if !(m.iter().all(|v| v.is_finite()) && det >= lo && det <= 1.0 / lo) {
            return None;
        }
        let inv = [m[3] / det, -m[1] / det, -m[2] / det, m[0] / det];
        Some(Self { fwd: m, inv })
    }

    /// The warp from the next image back to the previous one.
    fn inverse(self) -> Self {
        Self {
            fwd: self.inv,
            inv: self.fwd,
        }
    }
}

fn add(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

/// A level's position back in level-0 pixels.
fn unscale(q: [f32; 2], ratio: [f32; 2]) -> [f32; 2] {
    [(q[0] + 0.5) / ratio[0] - 0.5, (q[1] + 0.5) / ratio[1] - 0.5]
}

/// Whether the window of half-side `half` around `p` lies wholly inside a
/// `w × h` image (so bilinear sampling needs no border).
fn window_inside(p: [f32; 2], half: f32, w: f32, h: f32) -> bool {
    p[0] - half >= 0.0 && p[1] - half >= 0.0 && p[0] + half <= w - 1.0 && p[1] + half <= h - 1.0
}

/// Whether the mask is non-zero at the pixel nearest `p` (level 0).
fn mask_valid(mask: &ImageView<'_>, p: [f32; 2]) -> bool {
    let (c, r) = (libm::roundf(p[0]), libm::roundf(p[1]));
    if !(c >= 0.0 && r >= 0.0) {
        return false;
    }
    mask.get(c as usize, r as usize).is_some_and(|v| v != 0)
}

/// The pixel index `v` clamped to `0 … size − 1` (NaN and negatives give 0).
fn clamp_index(v: f32, size: usize) -> usize {
    let last = (size - 1) as f32;
    if !(v > 0.0) {
        0
    } else if v >= last {
        size - 1
    } else {
        v as usize
    }
}

/// Whether the mask is valid over the whole footprint of the square of
/// half-side `radius` (level pixels) around `c` at a level of size `ratio`
/// × level 0, with the ring [`mask_weights`] adds (level pixels
/// `⌊x−radius⌋−1 … ⌊x+radius⌋+2`, mapped to level 0).
fn region_valid(mask: &KltMask<'_>, c: [f32; 2], radius: f32, ratio: [f32; 2]) -> bool {
    let range = |x: f32, r: f32, size: usize| -> (usize, usize) {
        let lo = libm::floorf((libm::floorf(x - radius) - 1.0) / r);
        let hi = libm::ceilf((libm::floorf(x + radius) + 3.0) / r) - 1.0;
        (clamp_index(lo, size), clamp_index(hi, size))
    };
    let (c0, c1) = range(c[0], ratio[0], mask.view().width());
    let (r0, r1) = range(c[1], ratio[1], mask.view().height());
    mask.rect_valid(c0, c1, r0, r1)
}

/// Weights (1 valid, 0 not) of the `n × n` window around `q` (level pixels,
/// `ratio` = level size / level-0 size), row stride [`block_stride`]`(n)`.
/// A window pixel at level position `x` is computed from the level pixels
/// `⌊x⌋ − 1 … ⌊x⌋ + 2` (bilinear neighbours and the Scharr ring), which cover
/// the level-0 pixels `⌊(⌊x⌋−1)/ratio⌋ … ⌈(⌊x⌋+3)/ratio⌉ − 1`; it is valid when
/// the mask is non-zero at the four corners of that rectangle (clamped to
/// the image). Corners suffice for masks whose invalid part is a broad
/// region (the outside of a field of view). Padding columns get 0.
fn mask_weights(
    mask: &ImageView<'_>,
    q: [f32; 2],
    half: f32,
    n: usize,
    ratio: [f32; 2],
    out: &mut [f32],
) {
    let span = |x: f32, r: f32, size: usize| -> (usize, usize) {
        let p = libm::floorf(x);
        let lo = libm::floorf((p - 1.0) / r);
        let hi = libm::ceilf((p + 3.0) / r) - 1.0;
        (clamp_index(lo, size), clamp_index(hi, size))
    };
    let mut cols = [(0usize, 0usize); MAX_STRIDE];
    for (i, c) in cols.iter_mut().take(n).enumerate() {
        *c = span(q[0] - half + i as f32, ratio[0], mask.width());
    }
    let valid = |row: Option<&[u8]>, c: usize| row.and_then(|r| r.get(c)).is_some_and(|v| *v != 0);
    for (j, row_out) in out.chunks_exact_mut(block_stride(n)).take(n).enumerate() {
        let (r_lo, r_hi) = span(q[1] - half + j as f32, ratio[1], mask.height());
        let (top, bottom) = (mask.row(r_lo), mask.row(r_hi));
        for (o, (c_lo, c_hi)) in row_out.iter_mut().zip(&cols[..n]) {
            let ok = valid(top, *c_lo)
                && valid(top, *c_hi)
                && valid(bottom, *c_lo)
                && valid(bottom, *c_hi);
            *o = if ok { 1.0 } else { 0.0 };
        }
        let len = row_out.len();
        row_out[n.min(len)..].fill(0.0);
    }
}
