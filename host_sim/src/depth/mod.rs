//! Omnidirectional depth by spherical sweeping: the host glue around the
//! `core::sweep` CPU reference and the `omnislam-vulkan` kernels.
//!
//! * [`cpu`] — the CPU reference pipeline (core stages run with rayon over
//!   disjoint hypotheses, rows and paths).
//! * [`gpu`] — the same pipeline on Vulkan (lavapipe on CI machines).
//! * [`estimator`] — backend choice (`vulkan` / `cpu`) with the fallback
//!   to the CPU when no Vulkan driver exists.
//! * [`colour`] — colourised index and confidence PNGs.
//! * [`eval`] — the paper's error (Eq. 1) against ground-truth inverse depth;
//!   [`dataset_eval`] measures a folder of maps against a dataset with it.
//! * [`synthetic`] — a small analytic textured world rendered through a rig,
//!   with ground truth, for tests and the benchmark.
//! * [`job`] — the sweep over a dataset's frames, written in the
//!   depth-output format of [`crate::io::depth_output`].
//! * [`photometric`] — plausibility on real data: photometric consistency of
//!   views warped through an estimated depth map.

//!
//! # Depth note (issue 4): choices, defaults and measured figures
//!
//! **Stages** (each a `core::sweep` function and a Vulkan kernel with the
//! same buffer layout): lookup tables → per-camera normalisation → warp →
//! truncated-AD pair cost + box window → per-ray confidence scaling of the
//! cost (`core::sweep::confidence`) → 8-path SGM wrapping in longitude →
//! soft-argmin regression with an entropy confidence.
//!
//! **Cost.** Mean over camera pairs of `min(|Iₐ − I_b|, 1)` on images
//! normalised over a local 27×27 mask-weighted window (`σ ≥ 1` grey
//! level; it was 15×15 with `σ ≥ 4` until the indoor ceiling was
//! measured, see **Normalisation window** below), then a 5×5 box mean; rays seen by fewer than two cameras cost
//! 0.6 at that hypothesis. The local normalisation is what made AD work on
//! the simulator's realistic cameras (±6 % gains, 20 % vignetting, noise
//! σ = 1.5): on urban frame 1 mean E went 1.19 % → 0.53 %, indoor 9.4 →
//! 4.8, things 4.7 → 4.2 compared with whole-image normalisation (indoor
//! rendered `--ideal` gave 4.35 % with whole-image normalisation, so half
//! of its error was camera effects). A lower invalid cost (0.3) is
//! catastrophic (things 18.8 %, indoor 28 %): near spheres where fewer
//! cameras overlap win. **Census** (3×3, `CostParams::census_radius = 1`,
//! same 5×5 window, with one blur pass) was measured and is worse on two
//! of the three scenes, so truncated AD stays (first two frames of each
//! `--seed 1` set, urban / indoor / things mean E: AD 0.41 / 3.92 / 2.44 %,
//! census 0.39 / 4.08 / 2.77 %): on the simulator's locally normalised
//! images AD keeps the intensity evidence census throws away, and census
//! costs ~24 compares per camera and entry.
//!
//! **Prefilter** (`NormalizeParams::prefilter`, default 2): the normalised
//! fisheye images are blurred by two `[1,2,1]/4` passes before warping —
//! the 800×768 fisheyes hold about two pixels per 640×160 sweep ray, and
//! bilinear sampling of unfiltered high-frequency textures aliases
//! differently in each camera. Same frames: `0` passes 0.47 / 4.17 /
//! 2.57 %, `1` 0.41 / 3.92 / 2.44 %, `2` **0.42 / 3.70 / 2.44 %**.
//!
//! **Why indoor and things failed** (error maps of `--seed 1` frame 0 at
//! the old defaults): indoor — the top 40 rows (latitude > 34°, the ceiling)
//! carry 3.2 of the 4.8 points of mean E: with the former 15×15 / `σ ≥ 4`
//! normalisation the ceiling is textureless (flat cost at the noise level,
//! ~0.28 for every hypothesis; fixed by the wider window, below), so SGM's
//! fronto-parallel prior carries the wall tops' depth up into it (GT index
//! ~60, estimate ~24). Its true inverse depth is constant along a row (a
//! horizontal plane), but a row of ceiling has no boundary to take it from.
//! Things — 17 % of the rays are near objects (GT index > 20), and half of
//! those come out as background: often only two cameras see them, their
//! textures are periodic (several cost minima 7 indices apart along the
//! epipolar curve), and occlusion at their rims leaves the true hypothesis
//! no better than the background's. Geometry is not the cause: where the
//! estimate is within 20 % the median ratio estimate/GT is 0.99–1.0.
//!
//! **Edge-aware P2** (`SgmParams::edge_alpha`, default 0, with a guide
//! image = mean warped value at each ray's cost arg-min) helps things a
//! little and hurts indoor badly, because the guide is noise on textureless
//! walls (first two frames, urban / indoor / things: `α = 1` 0.53 / 5.85 /
//! 2.36 %; `α = 3` 1.10 / 8.49 / 3.60 %; `α = 3, p2 = 8` 0.53 / 5.48 /
//! 2.45 %): not adopted. Other measured variants at the old defaults (same
//! frames): cost window `r = 3` 0.50 / 4.16 / 2.76 %, `r = 4` 0.53 / 4.28 /
//! 2.89 %; SGM `0.3/6` 0.37 / 5.74 / 3.02 %, `0.2/8` 0.36 / 6.01 / 3.52 %,
//! `0.5/8` 0.47 / 5.98 / 3.87 %, `0.7/5` 0.51 / 4.23 / 2.99 %.
//!
//! **SGM** `p1 = 0.5`, `p2 = 4` (cost units), warm-up 64 columns on the
//! horizontal paths. With whole-image normalisation urban frame 1 went
//! 7.9 % at the old `0.05/0.6` → 1.2 % at `1/8`; with the local
//! normalisation the optimum moved down (first frames urban / indoor /
//! things: `1/8` 0.53 / 4.78 / 4.17 %, `0.5/4` 0.39 / 4.17 / 2.65 %, `0.3/2`
//! 0.34 / 6.10 / 2.30 %; full table at [`omnislam_core::sweep::SgmParams`]).
//! A 3×3 cost window instead of 5×5 was within ±0.2 % (better on urban and
//! things, worse on indoor). **Regression** softmax temperature 0.5 over
//! the whole hypothesis range; a ±4 window around the arg-min gained at most
//! 0.05 % and was not adopted (`RegressionParams::window`; with one blur
//! pass `±6` gave 0.40 / 4.05 / 2.46 %: fewer rays above 1 % and 3 % but a
//! higher indoor mean, default stays 0 = the whole range).
//!
//! **Normalisation window** (`NormalizeParams::local_radius = 13`,
//! `local_min_std = 1`; table at `omnislam_core::sweep::NormalizeParams`).
//! The indoor ceiling is not textureless but faint (albedo contrast 0.04,
//! a few grey levels): the former floor of 4 grey levels divided its
//! texture down to the noise, and a 15×15 window held too little of it.
//! With the floor at 1 (camera noise keeps every deviation above it) and a
//! 27×27 window the ceiling's cost has a minimum again: indoor mean E on
//! the first two `--seed 1` frames went 3.70 → 1.75 %, urban and things
//! stayed within 0.01 %.
//!
//! **Accuracy** at the current defaults (`omnislam sim --frames 3` at the
//! default steps and shading, realistic camera effects; 640×160×192,
//! `omnislam depth`, then `omnislam eval depth`), mean E and shares of rays
//! with E > 1 / 3 / 5 %, CPU reference (the Vulkan backend gives the same
//! figures: things 2.145 / 1.714 %, indoor 1.808 %, ±0.0001):
//!
//! | `--seed` | urban | indoor | things |
//! |---|---|---|---|
//! | 1 | **0.384 %**, 6.2 / 2.7 / 1.9 | **1.808 %**, 35.9 / 14.1 / 8.6 | **2.145 %**, 12.8 / 10.8 / 9.1 |
//! | 2 | **0.293 %**, 5.3 / 1.0 / 0.4 | **1.637 %**, 35.3 / 12.1 / 7.1 | **1.714 %**, 10.3 / 8.9 / 8.2 |
//!
//! Targets: urban ≤ 1.0 % with ≤ 10 % above 3 % (met), indoor ≤ 2.0 %
//! (met; 3.67 % with the 15×15 normalisation window), things 1.5 % (not
//! met — near objects lost to the background, see below). Without the
//! confidence scaling (`--no-confidence`) seed 1 gave urban 0.416 %
//! (2.9 % above 3 %), indoor 1.771, things 2.387; seed 2 0.324 (1.05),
//! 1.603, 2.178: it gains 0.03 on urban and 0.24 / 0.46 on things for
//! 0.04 on indoor.
//!
//! **Things, what limits it** (`--seed 1` frames 1–2 unless stated, CPU
//! reference, experiments on a scratch build). The error
//! splits evenly between two failures (frame 1, rays with E > 10 %):
//! background next to near objects taken as near (4.2 % of the rays, 1.07
//! points of mean E) and small near objects taken as background (4.5 %,
//! 1.04 points). Dumped cost curves show why. A fattened background ray is
//! typically seen by two cameras, one of which sees the near object in
//! front of it: its true hypothesis has no photometric support, its best
//! match is poor, and what fills it is SGM's prior from the object side. A
//! lost object's ray has a distinct raw minimum at the true index (0.17
//! against ≥ 0.44 elsewhere), but it is small and seen by two cameras, and
//! P2 carries the surrounding background over it. Remedies measured
//! before the confidence scaling, none adopted: robust pair selection per
//! entry (mean of the best half of the camera pairs 2.71 %, the best pair
//! only 3.69 %, against 2.44 %); per-pair 5×5 windows, then the mean / the
//! best pair / the best half over the pairs 2.44 / 2.82 / 2.50 %; SGM
//! `0.5/3` 2.44 %, `0.4/4` 2.44 %, `0.4/2.5` 2.54 %, `0.3/2` 2.71 % (indoor
//! 2.01 / 1.80 / 2.49 / 3.15, urban 0.43 / 0.38 / – / 0.43): a lower P2
//! frees no objects. An oracle visibility pass (drop camera k from a
//! hypothesis whose pixel in k is covered, in a z-buffer of 4×4-pixel
//! cells, by a ground-truth surface more than 8 indices nearer) gave 2.54
//! → 2.49 % on frame 1: with the occluded camera removed only one camera
//! remains. Then, on all 3 frames (things 2.387 % before): adaptive
//! support weights in the window (γ 0.1–0.5, r 2–4) 2.40–2.44 %, a 3×3
//! window 2.42, a min-filter of the window 2.45, scaling by the curve's
//! contrast 2.50–2.88, an added gradient term 2.60, filling unseen
//! entries from the ray's mean 2.39 — none helps. What helps is to
//! reweigh whole rays against SGM's penalties: weakening poor best
//! matches alone 2.31 %; with a boost of low minima 2.13 % but indoor
//! 1.77 → 3.46; with a boost by the margin to the second minimum 2.17–2.20
//! (indoor 1.73–1.76); with the distinct-minimum boost `1 + 2·(1 − m/c₂)`
//! 2.145 (indoor 1.81, urban 0.384) — adopted, `ConfidenceParams`
//! (`good` 0.2, `poor` 0.35, `floor` 0.1, `peak_boost` 2; boost 1.5 / floor
//! 0.15 gave 2.16 / 1.78, boost 2.5 2.14 / 1.86, `poor` 0.4 2.16 / 1.80).
//! On the regulariser side (all 3 frames, before the confidence scaling)
//! nothing helped: edge-aware P2 at the current normalisation (`α` 0.5 /
//! 1 / 2: things 2.46 / 2.69 / 3.18 %, indoor 1.78 / 2.23 / 3.27), a
//! per-ray P2 lowered on distinct curves (things 2.55–2.90, though indoor
//! 1.56–1.65), `p2` 5 (2.53), softmax temperature 0.2 (2.40), a ±8
//! regression window (2.39), overriding the SGM index by the raw arg-min
//! where the raw cost disagrees (2.35–2.37), eroding the index map across
//! jumps (2.33–2.48). A weaker P2 only trades fattened background for lost
//! objects (frame 0, points of mean E lost / fattened: baseline 1.04 /
//! 1.08, P2 × 0.3 on distinct rays 0.51 / 2.18); on the fattened rays the
//! data term itself prefers the near object (cost 0.62 at the truth, 0.39
//! at the estimate; the arg-min is right on 3 % of them), so no smoothing
//! can fix them. **Oracle visibility, again** (with the confidence
//! scaling; ground-truth z-buffer per camera in 4×4-pixel cells; an entry
//! occluded when its inverse distance from camera k is more than `m`
//! hypothesis steps below the buffer's): dropping occluded cameras per
//! (ray, hypothesis, camera) entry, as before, gains little whatever
//! neutral cost replaces entries left with < 2 cameras (things 2.04–2.31 %
//! at `m` 2–12; a low neutral cost, the ray's minimum, 5.5 %), because
//! the misleading near hypotheses stay visible. Dropping camera k from
//! *every* hypothesis of a ray whose ground-truth point k does not see
//! (16 % of things' rays at `m` 12) gives things **1.78 %**, seed 2
//! **1.59 %** (median of the ray as the neutral cost; a fixed 0.6 the
//! same), indoor 1.80, urban 0.35: the rays whose only other camera is
//! occluded become flat and SGM fills them from their neighbours. Even
//! perfect visibility thus stops short of 1.5 %, and the naive two-pass
//! version (visibility from the first pass's own, fattened map) is worse
//! (things 2.38 %, seed 2 1.88): a real scheme would need conservative
//! visibility from confident, non-edge first-pass depth. What is still
//! missing is a prior that fills unobservable rays from the background
//! side — what the learned networks of the paper bring.

//! **Plausibility on real data** (no ground truth): the photometric error
//! of the cameras' views warped through the estimated map must be at least
//! 10 % below that of every one of 24 constant-depth maps
//! ([`photometric::consistency`], `tests/depth_real.rs`, 160×40×48):
//! sunny_single 0.301 vs 0.463, itbt_sample 0.355 vs 0.460 (0.280 and
//! 0.337 before the confidence scaling; at the 27×27 normalisation
//! window; 0.438 vs 0.557 and 0.380 vs 0.463 at 15×15).
//!
//! **Speed of the CPU reference** (`omnislam bench depth --repeat 2
//! --backend cpu`: 640×160×192 from 4×800×768, 2 rayon threads, mean of
//! two frames after a warm-up; seconds). [`cpu::CpuSweep::estimate`] keeps
//! its cost and aggregated volumes ray-major (the `N` hypotheses of a ray
//! contiguous) in buffers reused from frame to frame, fuses warp + pair
//! cost + 5×5 window per grid row (the four warped volumes, 4 × 19.7 M
//! floats, are never stored; the bench shows the fused time under `cost`
//! and `0` under `warp`), runs SGM as two half sweeps over the rows (one
//! per thread, each step a vector operation over `N` contiguous floats)
//! and regresses per ray; its maps are bit-identical to the
//! hypothesis-major, stage-by-stage composition
//! ([`cpu::CpuSweep::estimate_staged`], `tests/depth_cpu_fast.rs`), so the
//! accuracy figures above are unchanged (re-measured with `omnislam depth
//! --backend cpu` + `omnislam eval depth`: 0.41 / 3.67 / 2.34 %, the
//! same to 1e-9 as the old build; only the softmax weight's `exp` changed
//! bits, `regression::exp_neg`, within 2 ulp of `expf`). Old (60fe01e, hypothesis-major stages) vs new on this shared
//! 2-core VM, back to back, `uptime` load average in brackets: frame
//! **22.2 → 3.13** [load 6.0], **26.7 → 6.23** [8.4], **11.70 → 1.71**
//! [5.0], **7.75 → 1.78** [4.7], and on a nearly idle machine (new, old,
//! new at load 0.4–1.6) **7.39 → 1.51 / 1.65** (ratios 4.3–7.1; the first
//! two runs were slightly older builds of the same path). Per stage at
//! the near-idle runs, new: normalise 0.10, warp + cost 1.08–1.10, SGM
//! 0.16–0.23, regression 0.17–0.21 (old: 0.64 / 1.55 + 1.09 / 3.76 /
//! 0.34). The fused warp is what is left: ~80 M bilinear
//! samples per frame, scalar gathers from the 4 × 2.4 MB normalised images.
//! The confidence scaling runs in the same row chunks after the window
//! (in `cost`): ~8 instructions per cost entry (cachegrind, `bench depth
//! --backend cpu` at 320×80×96, with and without `--no-confidence`:
//! +40 M of 27.4 G instructions for two frames), a few per cent of a
//! frame; on lavapipe one more pass over the volume (`confidence.comp`,
//! within `cost`).
//!
//! **Speed now** (`omnislam bench depth --repeat 2`, both backends in one
//! run, HEAD of 2026-12-21 on that session's machine — an AMD EPYC Zen 4
//! VM, 2 cores, 2.1–2.8× faster than the earlier sessions' VM — load
//! 1.9–2.0): CPU frame **0.694 s** (normalise 0.054, warp + cost +
//! confidence 0.486, SGM 0.087, regression 0.068); lavapipe **0.751 s**
//! (normalise 0.082, warp 0.226, cost + confidence 0.150, SGM + regression
//! 0.292); without the confidence scaling that morning 0.720 / 0.713 s
//! (lavapipe cost 0.125). Targets ≤ 2.0 / ≤ 1.0 s: met on that machine
//! (on the earlier VM lavapipe took 2.04–2.25 s).
//!
//! **GPU.** Parity per stage on lavapipe (`tests/depth_parity.rs`): lookup
//! ≤ 6.7e-4 px (OCam rig), normalisation/warp/cost ≤ 1e-3, confidence
//! scaling ≤ 1e-6 (0: the same operations in the same order), SGM ≤ 1e-5
//! relative, regression ≤ 1e-3, final index mean |Δ| ≤ 0.05 (0.0000 at
//! 96×24×24; 0.0006 in the `--ignored` full-size run, 0.0005 at the full
//! size in `omnislam bench depth`, 0.0003 there without the confidence
//! scaling). lavapipe stops an
//! invocation's loops after 65535 iterations, so the SGM kernel splits a
//! line over dispatches of `32768 / (N + 1)` steps.

pub mod colour;
pub mod cpu;
pub mod dataset_eval;
pub mod estimator;
pub mod eval;
pub mod gpu;
pub mod job;
pub mod masks;
pub mod photometric;
pub mod synthetic;
pub mod tables;

use omnislam_core::image::ImageView;
use omnislam_core::sweep::SweepError;

pub use cpu::CpuSweep;
pub use estimator::{Backend, DepthEstimator};
pub use job::{run_dataset, DepthParams, DepthReport, SweepSettings};

/// The number of cameras of the sweep (the rig's).
pub const CAMERAS: usize = 4;

/// One frame set: the rig's grey images, camera order.
pub type Frame<'a> = [ImageView<'a>; CAMERAS];

/// The views of a frame set of owned grey images, checked for the rig's
/// camera count (sizes are checked by the estimators).
pub fn frame_of(images: &[crate::dataset::GreyImage]) -> Result<Frame<'_>, DepthError> {
    if images.len() != CAMERAS {
        return Err(DepthError::ImageCount {
            got: images.len(),
            want: CAMERAS,
        });
    }
    Ok(core::array::from_fn(|k| images[k].view()))
}

/// A depth estimate on the equirectangular grid.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    /// Grid columns `W`.
    pub width: usize,
    /// Grid rows `H`.
    pub height: usize,
    /// Fractional inverse-depth index per ray (0…N−1), row-major `H × W`.
    pub index: Vec<f32>,
    /// Confidence per ray in `[0, 1]` (1 − normalised entropy), row-major.
    pub confidence: Vec<f32>,
}

/// Wall-clock seconds spent in each stage of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Upload (GPU only) and per-camera normalisation.
    pub normalize: f64,
    /// Warping all cameras onto all spheres (`0` on the CPU's fast path,
    /// whose warp is fused into `cost`).
    pub warp: f64,
    /// Pointwise cost and the window filter.
    pub cost: f64,
    /// SGM aggregation over all paths.
    pub sgm: f64,
    /// Soft-argmin regression and confidence (and the read-back on the GPU).
    pub regression: f64,
}

impl StageTimes {
    /// Sum of all stages, seconds.
    pub fn total(&self) -> f64 {
        self.normalize + self.warp + self.cost + self.sgm + self.regression
    }
}

/// Why depth estimation failed.
#[derive(Debug, thiserror::Error)]
pub enum DepthError {
    /// A sweep stage rejected its input (sizes, parameters, NaN).
    #[error("sweep stage failed: {0}")]
    Sweep(#[from] SweepError),
    /// An image's size differs from its camera's.
    #[error(
        "camera {camera}: image is {got_w}x{got_h} but the calibration says {want_w}x{want_h}"
    )]
    ImageSize {
        /// Camera index (0-based).
        camera: usize,
        /// Image width.
        got_w: usize,
        /// Image height.
        got_h: usize,
        /// Calibrated width.
        want_w: usize,
        /// Calibrated height.
        want_h: usize,
    },
    /// A frame set with another number of images than the rig has cameras.
    #[error("{got} images given, the rig has {want} cameras")]
    ImageCount {
        /// Images given.
        got: usize,
        /// Cameras of the rig.
        want: usize,
    },
    /// A camera's invalid mask differs in size from its images.
    #[error(
        "camera {camera}: invalid mask is {got_w}x{got_h} but the calibration says {want_w}x{want_h}"
    )]
    MaskSize {
        /// Camera index (0-based).
        camera: usize,
        /// Mask width.
        got_w: usize,
        /// Mask height.
        got_h: usize,
        /// Calibrated width.
        want_w: usize,
        /// Calibrated height.
        want_h: usize,
    },
    /// Invalid masks given for another number of cameras than the rig has.
    #[error("{got} invalid masks given, the rig has {want} cameras")]
    MaskCount {
        /// Masks given.
        got: usize,
        /// Cameras of the rig.
        want: usize,
    },
    /// A camera sees no ray of the sweep at all (a config that does not match the rig).
    #[error("camera {0} sees no ray of the sweep: does the config match the images?")]
    CameraSeesNothing(usize),
    /// The Vulkan backend failed.
    #[error("vulkan: {0}")]
    Vulkan(#[from] omnislam_vulkan::VkError),
}
