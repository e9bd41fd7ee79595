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
    mask: Option<&ImageView<'_>>,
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
    let reps: usize = std::env::var("KLT_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    for _ in 0..reps {
        let _ = a.pyramid();
    }
    let t_pyr = t0.elapsed().as_secs_f64() * 1e3 / reps.max(1) as f64;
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
    std::println!("pyramid build (4 levels): {t_pyr:.2} ms per frame");
}

/// This thread's time on a CPU (ns), from Linux's schedstat: under a loaded
/// machine it is closer to the cost than wall time.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}
