//! Tests of the KLT tracker on analytically rendered images.

// std for test images and printed figures (test builds only).
extern crate std;

use super::*;
use crate::image::{ImageView, Pyramid};
use std::vec;
use std::vec::Vec;

/// A smooth texture: plane waves of wavelengths 14 … 160 px in several
/// directions, amplitudes growing with wavelength as in natural images
/// (grey levels, about 128 ± 110), so the coarse pyramid levels keep
/// structure rather than aliasing.
fn texture(x: f64, y: f64) -> f64 {
    const WAVES: [(f64, f64, f64, f64); 8] = [
        // (wavelength px, direction rad, phase rad, amplitude grey)
        (14.0, 0.3, 0.1, 7.0),
        (20.0, 1.9, 1.3, 9.0),
        (28.0, 2.7, 2.2, 11.0),
        (40.0, 0.9, 0.7, 13.0),
        (56.0, 4.1, 3.1, 15.0),
        (80.0, 5.3, 1.7, 17.0),
        (112.0, 3.6, 4.4, 18.0),
        (160.0, 1.2, 5.0, 19.0),
    ];
    let mut v = 128.0;
    for (l, dir, ph, a) in WAVES {
        let k = 2.0 * core::f64::consts::PI / l;
        v += a * libm::sin(k * (libm::cos(dir) * x + libm::sin(dir) * y) + ph);
    }
    v
}

/// `w × h` image of the texture moved by `shift` (content at `p` in the
/// unshifted image is at `p + shift` here), rounded to u8.
fn render(w: usize, h: usize, shift: [f64; 2]) -> Vec<u8> {
    let mut img = vec![0u8; w * h];
    for r in 0..h {
        for c in 0..w {
            let v = texture(c as f64 - shift[0], r as f64 - shift[1]);
            img[r * w + c] = libm::round(v).clamp(0.0, 255.0) as u8;
        }
    }
    img
}

const LEVELS: usize = 4;

/// An image with its octave pyramid storage.
struct Frame {
    img: Vec<u8>,
    storage: Vec<u8>,
    w: usize,
    h: usize,
}

impl Frame {
    fn new(img: Vec<u8>, w: usize, h: usize) -> Self {
        let storage = vec![0u8; Pyramid::<LEVELS>::storage_len(w, h, 2.0, LEVELS)];
        Self { img, storage, w, h }
    }
    fn pyramid(&mut self) -> Pyramid<'_, LEVELS> {
        let base = ImageView::packed(&self.img, self.w, self.h).unwrap();
        Pyramid::build(base, 2.0, LEVELS, &mut self.storage).unwrap()
    }
}

/// Points on a grid with `margin` px to the borders, `step` px apart.
fn grid(w: usize, h: usize, margin: usize, step: usize) -> Vec<[f32; 2]> {
    let mut v = Vec::new();
    let mut r = margin;
    while r + margin < h {
        let mut c = margin;
        while c + margin < w {
            // Off-integer starts: sub-pixel positions are the general case.
            v.push([c as f32 + 0.37, r as f32 + 0.61]);
            c += step;
        }
        r += step;
    }
    v
}

fn blank() -> TrackedPoint {
    TrackedPoint::rejected([0.0, 0.0], TrackStatus::OutOfImage)
}

/// Tracks `pts` from `a` to `b` with `params`.
fn run(
    params: KltParams,
    a: &mut Frame,
    b: &mut Frame,
    mask: Option<&KltMask<'_>>,
    pts: &[[f32; 2]],
    guesses: Option<&[[f32; 2]]>,
) -> Vec<TrackedPoint> {
    let mut t = KltTracker::new(params).unwrap();
    let pa = a.pyramid();
    let pb = b.pyramid();
    let mut out = vec![blank(); pts.len()];
    t.track(pa.levels(), pb.levels(), mask, pts, guesses, &mut out)
        .unwrap();
    out
}

/// Largest position error of the tracked points against `shift`, and how
/// many were tracked.
fn worst_error(pts: &[[f32; 2]], out: &[TrackedPoint], shift: [f64; 2]) -> (f64, usize) {
    let mut worst = 0.0f64;
    let mut n = 0;
    for (p, o) in pts.iter().zip(out) {
        if o.status == TrackStatus::Tracked {
            n += 1;
            let ex = f64::from(o.position[0]) - (f64::from(p[0]) + shift[0]);
            let ey = f64::from(o.position[1]) - (f64::from(p[1]) + shift[1]);
            worst = worst.max(libm::hypot(ex, ey));
        }
    }
    (worst, n)
}

const W: usize = 240;
const H: usize = 200;

#[test]
fn recovers_sub_pixel_shifts_within_five_hundredths() {
    let mut a = Frame::new(render(W, H, [0.0, 0.0]), W, H);
    let pts = grid(W, H, 30, 9);
    for shift in [[0.3, -0.7], [2.4, 1.1], [7.6, -5.2], [-0.45, 0.05]] {
        let mut b = Frame::new(render(W, H, shift), W, H);
        let out = run(KltParams::default(), &mut a, &mut b, None, &pts, None);
        let (worst, n) = worst_error(&pts, &out, shift);
        std::println!(
            "shift {shift:?}: {n}/{} tracked, worst error {worst:.4} px",
            pts.len()
        );
        assert_eq!(n, pts.len(), "every point tracked");
        assert!(worst <= 0.05, "worst error {worst} px");
        for o in &out {
            assert!(o.error < 3.0 && o.fb_distance < 0.1, "{o:?}");
        }
    }
}

#[test]
fn the_pyramid_finds_twenty_pixel_motion_that_one_level_misses() {
    let shift = [20.0, -13.5];
    let (w, h) = (480, 400);
    let mut a = Frame::new(render(w, h, [0.0, 0.0]), w, h);
    let mut b = Frame::new(render(w, h, shift), w, h);
    let pts = grid(w, h, 40, 20);
    let out = run(KltParams::default(), &mut a, &mut b, None, &pts, None);
    let (worst, n) = worst_error(&pts, &out, shift);
    std::println!(
        "shift {shift:?}: {n}/{} tracked, worst {worst:.4} px",
        pts.len()
    );
    assert_eq!(n, pts.len());
    assert!(worst <= 0.05, "worst error {worst} px");

    let one = KltParams {
        levels: 1,
        ..KltParams::default()
    };
    let out = run(one, &mut a, &mut b, None, &pts, None);
    let (_, n_single) = worst_error(&pts, &out, shift);
    let right = pts
        .iter()
        .zip(&out)
        .filter(|(p, o)| {
            o.status == TrackStatus::Tracked
                && libm::hypotf(o.position[0] - p[0] - 20.0, o.position[1] - p[1] + 13.5) < 0.5
        })
        .count();
    std::println!("one level: {n_single} tracked, {right} right");
    assert!(
        right * 4 < pts.len(),
        "one level should fail on 24 px: {right} right"
    );
}

#[test]
fn a_guess_carries_motion_beyond_the_pyramid() {
    let shift = [52.0, 31.0];
    let mut a = Frame::new(render(W + 60, H + 40, [0.0, 0.0]), W + 60, H + 40);
    let mut b = Frame::new(render(W + 60, H + 40, shift), W + 60, H + 40);
    let pts: Vec<[f32; 2]> = grid(W - 60, H - 40, 30, 12);
    let params = KltParams {
        levels: 2,
        ..KltParams::default()
    };
    let off = |o: &TrackedPoint, p: &[f32; 2]| {
        libm::hypotf(o.position[0] - p[0] - 52.0, o.position[1] - p[1] - 31.0)
    };
    let out = run(params, &mut a, &mut b, None, &pts, None);
    let right = pts
        .iter()
        .zip(&out)
        .filter(|(p, o)| o.status == TrackStatus::Tracked && off(o, p) < 0.5)
        .count();
    assert!(right * 4 < pts.len(), "60 px without guess: {right} right");
    // A prediction 2.5 px off, as a pose prior would give.
    let guesses: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] + 50.0, p[1] + 32.5]).collect();
    let out = run(params, &mut a, &mut b, None, &pts, Some(&guesses));
    let (worst, n) = worst_error(&pts, &out, [52.0, 31.0]);
    assert_eq!(n, pts.len());
    assert!(worst <= 0.05, "worst {worst}");
}

/// A 25 × 25 patch of `img` centred on `(c, r)` replaced by texture from
/// elsewhere (an occluder that entered the view).
fn occlude(img: &mut [u8], w: usize, c: usize, r: usize) {
    for y in r - 12..=r + 12 {
        for x in c - 12..=c + 12 {
            let v = texture(x as f64 + 57.0, y as f64 - 33.0);
            img[y * w + x] = libm::round(v).clamp(0.0, 255.0) as u8;
        }
    }
}

#[test]
fn an_occluded_patch_fails_the_forward_backward_check() {
    let shift = [1.3, -0.8];
    let mut a = Frame::new(render(W, H, [0.0, 0.0]), W, H);
    let mut img = render(W, H, shift);
    let occluded: [[f32; 2]; 4] = [[60.4, 60.2], [150.7, 70.1], [90.2, 140.6], [180.5, 130.3]];
    for p in occluded {
        occlude(&mut img, W, (p[0] + 1.3) as usize, (p[1] - 0.8) as usize);
    }
    let mut b = Frame::new(img, W, H);
    let control: [[f32; 2]; 3] = [[120.3, 40.2], [40.6, 160.4], [200.1, 40.8]];
    let pts: Vec<[f32; 2]> = occluded.iter().chain(&control).copied().collect();
    let fb_only = KltParams {
        max_error: None,
        ..KltParams::default()
    };
    let out = run(fb_only, &mut a, &mut b, None, &pts, None);
    for o in &out[..4] {
        std::println!("occluded: {o:?}");
        assert_ne!(o.status, TrackStatus::Tracked, "{o:?}");
        assert!(
            o.status == TrackStatus::ForwardBackwardFailed || o.status == TrackStatus::Diverged
        );
    }
    let (worst, n) = worst_error(&pts[4..], &out[4..], shift);
    assert_eq!(n, 3);
    assert!(worst <= 0.05);

    // The photometric check alone rejects them too.
    let photometric_only = KltParams {
        fb_threshold: None,
        max_error: Some(5.0),
        ..KltParams::default()
    };
    let out = run(photometric_only, &mut a, &mut b, None, &pts, None);
    for o in &out[..4] {
        assert_ne!(o.status, TrackStatus::Tracked, "{o:?}");
    }
    assert!(out[4..]
        .iter()
        .all(|o| o.status == TrackStatus::Tracked && o.error < 2.0));
}

#[test]
fn points_at_the_border_leave_the_image() {
    let shift = [-7.6, 5.2];
    let mut a = Frame::new(render(W, H, [0.0, 0.0]), W, H);
    let mut b = Frame::new(render(W, H, shift), W, H);
    let pts = [
        [5.0, 100.0],   // window crosses the left edge at the start
        [229.5, 100.0], // … the right edge
        [120.0, 9.9],   // … the top
        [16.0, 100.0],  // moves to 8.4: its window leaves the image
        [20.0, 100.0],  // moves to 12.4: still inside
        [f32::NAN, 50.0],
        [f32::INFINITY, 50.0],
        [1e30, -1e30],
    ];
    let out = run(KltParams::default(), &mut a, &mut b, None, &pts, None);
    let st: Vec<TrackStatus> = out.iter().map(|o| o.status).collect();
    use TrackStatus::*;
    assert_eq!(
        st,
        [
            OutOfImage, OutOfImage, OutOfImage, OutOfImage, Tracked, OutOfImage, OutOfImage,
            OutOfImage
        ]
    );
    let (worst, _) = worst_error(&pts, &out, shift);
    assert!(worst <= 0.05);
    // A guess that is not a number is not a position either.
    let guesses = [[f32::NAN, 0.0]; 8];
    let out = run(
        KltParams::default(),
        &mut a,
        &mut b,
        None,
        &pts,
        Some(&guesses),
    );
    assert!(out.iter().all(|o| o.status == OutOfImage));
}

/// A frame whose columns left of `edge` hold no image (black, mask 0), as
/// outside a hybrid image's field of view, with the texture moved by `shift`.
fn half_masked(shift: [f64; 2], edge: usize) -> Vec<u8> {
    let mut img = render(W, H, shift);
    for r in 0..H {
        img[r * W..r * W + edge].fill(0);
    }
    img
}

#[test]
fn masked_pixels_stay_out_of_the_windows() {
    let (edge, shift) = (80, [-2.3, 1.6]);
    let mut mask = vec![255u8; W * H];
    for r in 0..H {
        mask[r * W..r * W + edge].fill(0);
    }
    let mut summary = vec![0u32; KltMask::storage_len(W, H)];
    let mask_view = KltMask::build(ImageView::packed(&mask, W, H).unwrap(), &mut summary).unwrap();
    let mut a = Frame::new(half_masked([0.0, 0.0], edge), W, H);
    let mut b = Frame::new(half_masked(shift, edge), W, H);
    let pts = [
        [60.0, 100.0], // on masked pixels
        [79.4, 60.0],  // rounds to the last masked column
        [88.0, 100.0], // 5 of 21 window columns masked: tracked
        [84.0, 140.0], // 7 of 21 after the move
        [150.0, 100.0],
        [81.6, 40.0], // moves onto 79.3, 12 of 21 columns masked
    ];
    let out = run(
        KltParams::default(),
        &mut a,
        &mut b,
        Some(&mask_view),
        &pts,
        None,
    );
    use TrackStatus::*;
    let st: Vec<TrackStatus> = out.iter().map(|o| o.status).collect();
    assert_eq!(st, [Masked, Masked, Tracked, Tracked, Tracked, Masked]);
    let (worst, n) = worst_error(&pts[2..5], &out[2..5], shift);
    std::println!("masked windows: {n} tracked, worst {worst:.4} px");
    assert!(worst <= 0.05, "worst {worst}");
    // Without the mask the static black edge drags the same windows.
    let out_unmasked = run(KltParams::default(), &mut a, &mut b, None, &pts[2..4], None);
    let (worst_unmasked, _) = worst_error(&pts[2..4], &out_unmasked, shift);
    std::println!("unmasked: worst {worst_unmasked:.4} px ({out_unmasked:?})");
    assert!(worst_unmasked > 0.5, "the scene should need the mask");
    // Demanding 90 % valid pixels rejects the window with 5 masked columns.
    let strict = KltParams {
        min_valid_fraction: 0.9,
        ..KltParams::default()
    };
    let out = run(strict, &mut a, &mut b, Some(&mask_view), &pts[2..3], None);
    assert_eq!(out[0].status, Masked);
    // Accepting any share of valid pixels, the last point still ends on a
    // masked pixel.
    let lax = KltParams {
        min_valid_fraction: 0.0,
        ..KltParams::default()
    };
    let out = run(lax, &mut a, &mut b, Some(&mask_view), &pts[5..], None);
    assert_eq!(out[0].status, Masked, "{out:?}");
}

#[test]
fn the_mask_summary_never_calls_an_invalid_rectangle_valid() {
    // A disc of valid pixels (a fisheye's field of view) with a hole.
    let (w, h) = (203, 150);
    let mut mask = vec![0u8; w * h];
    for r in 0..h {
        for c in 0..w {
            let (dx, dy) = (c as f64 - 101.0, r as f64 - 75.0);
            let inside = dx * dx + dy * dy < 70.0 * 70.0;
            let hole = (c as i64 - 120).abs() < 3 && (r as i64 - 60).abs() < 2;
            mask[r * w + c] = if inside && !hole { 1 } else { 0 };
        }
    }
    let mut summary = vec![0u32; KltMask::storage_len(w, h)];
    let m = KltMask::build(ImageView::packed(&mask, w, h).unwrap(), &mut summary).unwrap();
    let mut valid_found = 0;
    for (c0, r0) in (0..w)
        .step_by(7)
        .flat_map(|c| (0..h).step_by(5).map(move |r| (c, r)))
    {
        for size in [1, 4, 9, 23, 40] {
            let (c1, r1) = ((c0 + size).min(w - 1), (r0 + size).min(h - 1));
            let truth = (r0..=r1).all(|r| (c0..=c1).all(|c| mask[r * w + c] != 0));
            if m.rect_valid(c0, c1, r0, r1) {
                assert!(truth, "({c0}, {r0}) … ({c1}, {r1})");
                valid_found += 1;
            }
        }
    }
    // Blocks of 8 inside the disc are found valid (not a trivially false summary).
    assert!(valid_found > 200, "{valid_found}");
    assert!(m.rect_valid(96, 104, 72, 79));
    assert!(!m.rect_valid(118, 122, 59, 61));
}

/// Uniform noise from a seeded xorshift.
fn noise(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut x = seed;
    (0..w * h)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 56) as u8
        })
        .collect()
}

#[test]
fn black_flat_and_noise_images_give_statuses() {
    let pts = grid(W, H, 20, 15);
    let count = |out: &[TrackedPoint], s: TrackStatus| out.iter().filter(|o| o.status == s).count();
    let all_finite = |out: &[TrackedPoint]| {
        out.iter()
            .all(|o| o.position[0].is_finite() && o.position[1].is_finite())
    };
    for value in [0u8, 128, 255] {
        let mut a = Frame::new(vec![value; W * H], W, H);
        let mut b = Frame::new(vec![value; W * H], W, H);
        let out = run(KltParams::default(), &mut a, &mut b, None, &pts, None);
        assert_eq!(
            count(&out, TrackStatus::LowTexture),
            pts.len(),
            "flat {value}"
        );
    }
    // Two unrelated noise frames: nothing is tracked.
    let mut a = Frame::new(noise(W, H, 1), W, H);
    let mut b = Frame::new(noise(W, H, 2), W, H);
    let out = run(KltParams::default(), &mut a, &mut b, None, &pts, None);
    assert!(all_finite(&out));
    let tracked = count(&out, TrackStatus::Tracked);
    std::println!(
        "noise → noise: {tracked}/{} tracked, {} fb-failed, {} photometric, {} diverged, {} out",
        pts.len(),
        count(&out, TrackStatus::ForwardBackwardFailed),
        count(&out, TrackStatus::PhotometricMismatch),
        count(&out, TrackStatus::Diverged),
        count(&out, TrackStatus::OutOfImage),
    );
    assert_eq!(tracked, 0);
    // Noise into black, black into noise: nothing is tracked, nothing panics.
    let mut black = Frame::new(vec![0; W * H], W, H);
    let out = run(KltParams::default(), &mut a, &mut black, None, &pts, None);
    assert!(all_finite(&out) && count(&out, TrackStatus::Tracked) == 0);
    let out = run(KltParams::default(), &mut black, &mut a, None, &pts, None);
    assert_eq!(count(&out, TrackStatus::LowTexture), pts.len());
    // The same noise twice is texture enough: every point stays put.
    let mut a2 = Frame::new(noise(W, H, 1), W, H);
    let out = run(KltParams::default(), &mut a, &mut a2, None, &pts, None);
    let (worst, n) = worst_error(&pts, &out, [0.0, 0.0]);
    assert_eq!(n, pts.len());
    assert!(worst < 1e-3);
}

#[test]
fn tiny_images_and_wild_points_never_panic() {
    let wild = [
        [0.0f32, 0.0],
        [-0.5, -0.5],
        [0.49, 0.51],
        [2.0, 1.0],
        [1e9, 3.0],
        [-1e9, -1e9],
        [f32::MAX, f32::MIN],
        [f32::NAN, f32::NAN],
        [f32::NEG_INFINITY, 0.0],
        [f32::MIN_POSITIVE, 1.5],
    ];
    for (w, h) in [(1, 1), (3, 2), (2, 40), (40, 3), (23, 23), (64, 48)] {
        let a = noise(w, h, 7);
        let b = noise(w, h, 8);
        let mask: Vec<u8> = noise(w, h, 9).iter().map(|v| v & 1).collect();
        let mut summary = vec![0u32; KltMask::storage_len(w, h)];
        let m = KltMask::build(ImageView::packed(&mask, w, h).unwrap(), &mut summary).unwrap();
        // As many octave levels as the size allows (at most 4).
        let mut levels = 1;
        while levels < 4
            && crate::image::level_size(w, h, 2.0, levels).0 > 0
            && crate::image::level_size(w, h, 2.0, levels).1 > 0
        {
            levels += 1;
        }
        let len = Pyramid::<4>::storage_len(w, h, 2.0, levels);
        let (mut sa, mut sb) = (vec![0u8; len], vec![0u8; len]);
        let pa = Pyramid::<4>::build(ImageView::packed(&a, w, h).unwrap(), 2.0, levels, &mut sa)
            .unwrap();
        let pb = Pyramid::<4>::build(ImageView::packed(&b, w, h).unwrap(), 2.0, levels, &mut sb)
            .unwrap();
        for window in [3, 21, 31] {
            let params = KltParams {
                window,
                levels,
                fb_levels: levels,
                ..KltParams::default()
            };
            let mut t = KltTracker::new(params).unwrap();
            let mut out = [blank(); 10];
            for mask in [None, Some(&m)] {
                for guesses in [None, Some(&wild[..])] {
                    let n = t
                        .track(pa.levels(), pb.levels(), mask, &wild, guesses, &mut out)
                        .unwrap();
                    assert!(n <= wild.len());
                }
            }
        }
    }
}

#[test]
fn bad_requests_are_typed_errors() {
    let mut a = Frame::new(render(W, H, [0.0, 0.0]), W, H);
    let mut small = Frame::new(render(W - 2, H, [0.0, 0.0]), W - 2, H);
    let pa = a.pyramid();
    let ps = small.pyramid();
    let mut t = KltTracker::new(KltParams::default()).unwrap();
    let pts = [[100.0f32, 100.0]; 3];
    let mut out = [blank(); 3];
    assert_eq!(
        t.track(pa.levels(), ps.levels(), None, &pts, None, &mut out),
        Err(KltError::SizeMismatch { level: 0 })
    );
    assert_eq!(
        t.track(pa.levels(), &pa.levels()[..2], None, &pts, None, &mut out),
        Err(KltError::TooFewLevels { needed: 4, got: 2 })
    );
    let mask = [255u8; 16];
    let mut summary = [0u32; 4];
    let mask = KltMask::build(ImageView::packed(&mask, 4, 4).unwrap(), &mut summary).unwrap();
    let mut short = [0u32; 3];
    assert_eq!(
        KltMask::build(*mask.view(), &mut short).unwrap_err(),
        KltError::MaskStorageTooSmall { needed: 4, got: 3 }
    );
    assert_eq!(
        t.track(pa.levels(), pa.levels(), Some(&mask), &pts, None, &mut out),
        Err(KltError::MaskSizeMismatch)
    );
    assert_eq!(
        t.track(
            pa.levels(),
            pa.levels(),
            None,
            &pts,
            Some(&pts[..2]),
            &mut out
        ),
        Err(KltError::GuessCountMismatch {
            points: 3,
            guesses: 2
        })
    );
    assert_eq!(
        t.track(pa.levels(), pa.levels(), None, &pts, None, &mut out[..2]),
        Err(KltError::OutputTooShort { needed: 3, got: 2 })
    );
    assert_eq!(
        t.track(pa.levels(), pa.levels(), None, &pts, None, &mut out),
        Ok(3)
    );
    for window in [0, 1, 2, 20, 33] {
        let p = KltParams {
            window,
            ..KltParams::default()
        };
        assert_eq!(
            KltTracker::new(p).unwrap_err(),
            KltError::BadWindow { window }
        );
    }
    let bad = [
        (
            KltParams {
                levels: 0,
                ..KltParams::default()
            },
            "levels",
        ),
        (
            KltParams {
                fb_levels: 0,
                ..KltParams::default()
            },
            "fb_levels",
        ),
        (
            KltParams {
                max_iterations: 0,
                ..KltParams::default()
            },
            "max_iterations",
        ),
        (
            KltParams {
                epsilon: f32::NAN,
                ..KltParams::default()
            },
            "epsilon",
        ),
        (
            KltParams {
                min_eigenvalue: -1.0,
                ..KltParams::default()
            },
            "min_eigenvalue",
        ),
        (
            KltParams {
                fb_threshold: Some(f32::NAN),
                ..KltParams::default()
            },
            "fb_threshold",
        ),
        (
            KltParams {
                max_error: Some(-1.0),
                ..KltParams::default()
            },
            "max_error",
        ),
        (
            KltParams {
                min_valid_fraction: 1.5,
                ..KltParams::default()
            },
            "min_valid_fraction",
        ),
    ];
    for (p, name) in bad {
        assert_eq!(
            KltTracker::new(p).unwrap_err(),
            KltError::BadParameter(name)
        );
    }
}

#[test]
fn a_frame_pyramid_built_once_serves_as_next_then_prev() {
    let shifts = [[0.0, 0.0], [1.5, 0.5], [3.2, 1.4]];
    let images: Vec<Vec<u8>> = shifts.iter().map(|s| render(W, H, *s)).collect();
    let view = |k: usize| ImageView::packed(&images[k], W, H).unwrap();
    let len = Pyramid::<LEVELS>::storage_len(W, H, 2.0, LEVELS);
    let (mut store_a, mut store_b) = (vec![0u8; len], vec![0u8; len]);
    let mut t = KltTracker::new(KltParams::default()).unwrap();
    let pts = grid(W, H, 30, 20);
    let mut out = vec![blank(); pts.len()];

    // Frame 0 into A, frame 1 into B; each pyramid is built once.
    Pyramid::<LEVELS>::build(view(0), 2.0, LEVELS, &mut store_a).unwrap();
    let built_1 = {
        let p = Pyramid::<LEVELS>::build(view(1), 2.0, LEVELS, &mut store_b).unwrap();
        p.level(3).unwrap().data().to_vec()
    };
    {
        let l0 = Pyramid::<LEVELS>::from_storage(view(0), 2.0, LEVELS, &store_a).unwrap();
        let l1 = Pyramid::<LEVELS>::from_storage(view(1), 2.0, LEVELS, &store_b).unwrap();
        assert_eq!(
            l1.level(3).unwrap().data(),
            &built_1[..],
            "the views are the built levels"
        );
        t.track(l0.levels(), l1.levels(), None, &pts, None, &mut out)
            .unwrap();
    }
    let mid: Vec<[f32; 2]> = out.iter().map(|o| o.position).collect();
    assert!(out.iter().all(|o| o.status == TrackStatus::Tracked));
    // Frame 2 reuses A; frame 1's levels in B are not rebuilt.
    Pyramid::<LEVELS>::build(view(2), 2.0, LEVELS, &mut store_a).unwrap();
    let l1 = Pyramid::<LEVELS>::from_storage(view(1), 2.0, LEVELS, &store_b).unwrap();
    let l2 = Pyramid::<LEVELS>::from_storage(view(2), 2.0, LEVELS, &store_a).unwrap();
    t.track(l1.levels(), l2.levels(), None, &mid, None, &mut out)
        .unwrap();
    let (worst, n) = worst_error(&pts, &out, shifts[2]);
    assert_eq!(n, pts.len());
    assert!(worst <= 0.08, "two chained tracks: worst {worst}");

    assert_eq!(
        Pyramid::<2>::from_storage(view(0), 2.0, 3, &store_a).unwrap_err(),
        crate::image::PyramidError::BadLevelCount {
            levels: 3,
            capacity: 2
        }
    );
    assert!(matches!(
        Pyramid::<LEVELS>::from_storage(view(0), 2.0, LEVELS, &store_a[..10]),
        Err(crate::image::PyramidError::StorageTooSmall { .. })
    ));
}

/// Time of tracking 600 points between two 800 × 768 frames (with the
/// forward–backward check), printed; run with
/// `cargo test --release -p omnislam-core --lib vo::klt::tests::timing -- --ignored --nocapture`.
#[test]
#[ignore]
fn timing_600_points_800x768() {
    let (w, h) = (800, 768);
    let shift = [3.3, -2.1];
    let mut a = Frame::new(render(w, h, [0.0, 0.0]), w, h);
    let mut b = Frame::new(render(w, h, shift), w, h);
    let pts = grid(w, h, 24, 31);
    let pts = &pts[..600.min(pts.len())];
    let mut out = vec![blank(); pts.len()];
    let t0 = std::time::Instant::now();
    let c0 = cpu_ns();
    let reps: usize = std::env::var("KLT_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    for _ in 0..reps {
        let _ = a.pyramid();
    }
    let t_pyr = t0.elapsed().as_secs_f64() * 1e3 / reps.max(1) as f64;
    let c_pyr = (cpu_ns() - c0) as f64 * 1e-6 / reps.max(1) as f64;
    let pa = a.pyramid();
    let pb = b.pyramid();
    for (name, params) in [
        ("with forward-backward", KltParams::default()),
        (
            "forward only",
            KltParams {
                fb_threshold: None,
                ..KltParams::default()
            },
        ),
    ] {
        let mut t = KltTracker::new(params).unwrap();
        let t0 = std::time::Instant::now();
        let c0 = cpu_ns();
        let mut n = 0;
        for _ in 0..reps {
            n = t
                .track(pa.levels(), pb.levels(), None, pts, None, &mut out)
                .unwrap();
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / reps.max(1) as f64;
        let cpu = (cpu_ns() - c0) as f64 * 1e-6 / reps.max(1) as f64;
        let (worst, _) = worst_error(pts, &out, shift);
        std::println!(
            "{name}: {} points, {n} tracked, worst {worst:.4} px: {ms:.2} ms per camera ({cpu:.2} ms on CPU)",
            pts.len()
        );
    }
    std::println!("pyramid build (4 levels): {t_pyr:.2} ms per frame ({c_pyr:.2} ms on CPU)");
    std::println!("KltTracker: {} bytes", core::mem::size_of::<KltTracker>());
}

/// This thread's time on a CPU (ns), from Linux's schedstat: under a loaded
/// machine it is closer to the cost than wall time.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// `w × h` image of the texture turned by `angle` (radians) and scaled by
/// `scale` about `centre`: the content at `q` of the plain texture is at
/// `centre + scale·R(angle)·(q − centre)` here.
fn render_warped(w: usize, h: usize, centre: [f64; 2], scale: f64, angle: f64) -> Vec<u8> {
    let (s, c) = (libm::sin(angle), libm::cos(angle));
    let mut img = vec![0u8; w * h];
    for r in 0..h {
        for col in 0..w {
            let (dx, dy) = (col as f64 - centre[0], r as f64 - centre[1]);
            // Inverse map: R(−angle)·d / scale.
            let (qx, qy) = ((c * dx + s * dy) / scale, (-s * dx + c * dy) / scale);
            let v = texture(centre[0] + qx, centre[1] + qy);
            img[r * w + col] = libm::round(v).clamp(0.0, 255.0) as u8;
        }
    }
    img
}

#[test]
fn a_predicted_warp_tracks_a_growing_turning_patch() {
    // The next image is the previous one scaled by 1.35 and turned by 12°
    // about the centre; every point starts from a guess 1.5 px off where it
    // went. With the warp given the fit lands within a few hundredths of a
    // pixel and matches the patch (small photometric error); as a pure
    // translation it is worse on both counts. An identity warp is the
    // translational fit.
    let (w, h) = (320, 280);
    let centre = [160.0, 140.0];
    let (scale, angle) = (1.35f64, 12f64.to_radians());
    let mut a = Frame::new(render(w, h, [0.0, 0.0]), w, h);
    let mut b = Frame::new(render_warped(w, h, centre, scale, angle), w, h);
    let (s, c) = (libm::sin(angle), libm::cos(angle));
    let pts: Vec<[f32; 2]> = grid(w, h, 0, 11)
        .into_iter()
        .filter(|p| libm::hypotf(p[0] - 160.0, p[1] - 140.0) < 70.0)
        .collect();
    let truth: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| {
            let (dx, dy) = (f64::from(p[0]) - centre[0], f64::from(p[1]) - centre[1]);
            [
                centre[0] + scale * (c * dx - s * dy),
                centre[1] + scale * (s * dx + c * dy),
            ]
        })
        .collect();
    let guesses: Vec<[f32; 2]> = truth
        .iter()
        .map(|t| [(t[0] + 1.2) as f32, (t[1] - 0.9) as f32])
        .collect();
    let m = [scale * c, -scale * s, scale * s, scale * c].map(|v| v as f32);
    let params = KltParams {
        fb_threshold: None,
        max_error: None,
        ..KltParams::default()
    };
    let mut tracker = KltTracker::new(params).unwrap();
    let mut stats = |warps: Option<Vec<Option<[f32; 4]>>>, a: &mut Frame, b: &mut Frame| {
        let (pa, pb) = (a.pyramid(), b.pyramid());
        let mut out = vec![blank(); pts.len()];
        tracker
            .track_warped(
                pa.levels(),
                pb.levels(),
                None,
                &pts,
                Some(&guesses),
                warps.as_deref(),
                &mut out,
            )
            .unwrap();
        let mut worst = 0.0f64;
        let mut error = 0.0f32;
        for (o, t) in out.iter().zip(&truth) {
            assert_eq!(o.status, TrackStatus::Tracked, "{o:?}");
            let e = libm::hypot(
                f64::from(o.position[0]) - t[0],
                f64::from(o.position[1]) - t[1],
            );
            worst = worst.max(e);
            error += o.error / pts.len() as f32;
        }
        (out, worst, error)
    };
    let (_, worst_w, error_w) = stats(Some(vec![Some(m); pts.len()]), &mut a, &mut b);
    let (plain, worst_t, error_t) = stats(None, &mut a, &mut b);
    let (identity, _, _) = stats(
        Some(vec![Some([1.0, 0.0, 0.0, 1.0]); pts.len()]),
        &mut a,
        &mut b,
    );
    std::println!(
        "{} points: warped worst {worst_w:.4} px, photometric {error_w:.2}; \
         translational worst {worst_t:.4} px, photometric {error_t:.2}",
        pts.len()
    );
    assert!(worst_w < 0.05, "warped worst {worst_w} px");
    assert!(worst_t > 2.0 * worst_w, "translational worst {worst_t} px");
    assert!(
        error_w < 0.5 * error_t,
        "photometric {error_w} vs {error_t}"
    );
    for (i, p) in identity.iter().zip(&plain) {
        let d = libm::hypotf(i.position[0] - p.position[0], i.position[1] - p.position[1]);
        assert!(d < 1e-3, "identity warp {i:?} vs none {p:?}");
    }
}

#[test]
fn warps_that_fold_or_explode_are_ignored() {
    // A singular, a mirrored and a 3× warp are each ignored: the point is
    // tracked as a translation (the same result as with no warp).
    let mut a = Frame::new(render(W, H, [0.0, 0.0]), W, H);
    let shift = [2.4, 1.1];
    let mut b = Frame::new(render(W, H, shift), W, H);
    let pts = vec![[120.37f32, 100.61]; 4];
    let warps = vec![
        None,
        Some([1.0, 1.0, 1.0, 1.0]),
        Some([-1.0, 0.0, 0.0, 1.0]),
        Some([3.0, 0.0, 0.0, 3.0]),
    ];
    let mut t = KltTracker::new(KltParams::default()).unwrap();
    let (pa, pb) = (a.pyramid(), b.pyramid());
    let mut out = vec![blank(); pts.len()];
    t.track_warped(
        pa.levels(),
        pb.levels(),
        None,
        &pts,
        None,
        Some(&warps),
        &mut out,
    )
    .unwrap();
    for o in &out {
        assert_eq!(o.position, out[0].position, "{o:?}");
        assert_eq!(o.status, TrackStatus::Tracked);
    }
    let mut short = vec![blank(); pts.len()];
    let mismatch = t.track_warped(
        pa.levels(),
        pb.levels(),
        None,
        &pts,
        None,
        Some(&warps[1..]),
        &mut short,
    );
    assert_eq!(
        mismatch,
        Err(KltError::WarpCountMismatch {
            points: 4,
            warps: 3
        })
    );
}
