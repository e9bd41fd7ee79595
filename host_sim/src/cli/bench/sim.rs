//! `omnislam bench sim`: simulator speed (frame sets per second, all cores
//! through rayon) and, with `--report`, the realism figures of rendered
//! frames against a real frame set (FAST-9 corner density and intensity
//! spread, see [`crate::sim::realism`]).

use crate::dataset::Dataset;
use crate::sim::ground_truth::omnidepth;
use crate::sim::rays::RigRays;
use crate::sim::realism::{measure, RealismStats};
use crate::sim::render::{render_rig, render_rig_into, RenderOptions};
use crate::sim::scenes::{build, SceneKind, SceneParams};
use crate::sim::sequence::{sequence_poses, SequenceSpec};
use anyhow::{bail, Context};
use clap::Args;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use omnislam_core::camera::CameraModel;
use omnislam_core::math::Vector2;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `omnislam bench sim`.
#[derive(Debug, Args)]
pub struct BenchSimArgs {
    /// Scene to render.
    #[arg(long, default_value = "urban")]
    pub scene: SceneKind,
    /// Frame sets to time (after one warm-up set).
    #[arg(long, default_value_t = 8)]
    pub frames: usize,
    /// Sub-samples per pixel side (2 = 2×2).
    #[arg(long, default_value_t = 2)]
    pub supersample: usize,
    /// Rig file (default: the built-in 4×800×768 rig).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scene seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Look the texture noise up for every sub-sample (as `sim
    /// --full-shading`).
    #[arg(long)]
    pub full_shading: bool,
    /// Walk the acceleration grid for every pixel instead of casting
    /// against per-tile candidate lists (the reference path; same images).
    #[arg(long)]
    pub grid_walk: bool,
    /// Also print the realism report against a real frame set.
    #[arg(long)]
    pub report: bool,
    /// The real dataset of the report (default: the `sunny_single` sample,
    /// found through OMNISLAM_SAMPLES or ../shared/data).
    #[arg(long)]
    pub real: Option<PathBuf>,
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// CPU time (user + system) of this process so far, seconds (from
/// `/proc/self/stat`, in clock ticks of 1/100 s); `None` elsewhere.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the
    // 14th and 15th fields of the whole line.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Mean figures over several images.
#[derive(Default)]
struct Mean {
    n: f64,
    density: f64,
    spread: f64,
    std: f64,
    mean: f64,
}

impl Mean {
    fn add(&mut self, s: &RealismStats) {
        self.n += 1.0;
        self.density += s.corner_density;
        self.spread += f64::from(s.spread());
        self.std += s.std;
        self.mean += s.mean;
    }
    fn get(&self) -> (f64, f64, f64, f64) {
        let n = self.n.max(1.0);
        (
            self.density / n,
            self.spread / n,
            self.std / n,
            self.mean / n,
        )
    }
}

/// Runs `omnislam bench sim`.
pub fn run(args: &BenchSimArgs) -> anyhow::Result<()> {
    if args.frames == 0 || args.frames > 10_000 {
        bail!("--frames must be 1 … 10000, got {}", args.frames);
    }
    if !(1..=8).contains(&args.supersample) {
        bail!("--supersample must be 1 … 8, got {}", args.supersample);
    }
    let config = crate::calib::load_rig(args.config.as_deref())?;
    let rig = config.rig()?;
    println!(
        "bench sim: scene {}, rig {}, {} threads, load average before {}",
        args.scene,
        config.name(),
        rayon::current_num_threads(),
        load_average()
    );
    let t = Instant::now();
    let scene = build(&SceneParams::new(args.scene, args.seed));
    println!(
        "  scene build: {:.0} ms ({} objects)",
        t.elapsed().as_secs_f64() * 1e3,
        scene.world.objects.len()
    );
    let t = Instant::now();
    let rays = RigRays::new(&rig, args.supersample);
    let sizes: Vec<String> = rays
        .cameras
        .iter()
        .map(|c| format!("{}×{}", c.width, c.height))
        .collect();
    let valid: usize = rays
        .cameras
        .iter()
        .map(|c| c.valid.iter().filter(|&&v| v != 0).count())
        .sum();
    let samples = valid * args.supersample * args.supersample;
    println!(
        "  ray cache: {:.0} ms ({} cameras {}, {}×{} sub-samples, {:.2} M in-FOV rays per frame set)",
        t.elapsed().as_secs_f64() * 1e3,
        rays.cameras.len(),
        sizes.join(" "),
        args.supersample,
        args.supersample,
        samples as f64 / 1e6
    );
    let mut spec = SequenceSpec::new(scene.params, args.frames + 1);
    spec.render = RenderOptions {
        supersample: args.supersample,
        ..RenderOptions::realistic(args.seed)
    };
    spec.render.shared_noise = !args.full_shading;
    spec.render.candidates = !args.grid_walk;
    let poses = sequence_poses(&scene, &spec);
    // Warm-up set (page faults, thread pool start).
    let mut last = render_rig(&scene.world, &rays, &poses[0].1, &spec.render, 0);
    let t = Instant::now();
    let cpu0 = cpu_seconds();
    for (i, (_, pose)) in poses.iter().enumerate().skip(1) {
        render_rig_into(&scene.world, &rays, pose, &spec.render, i as u64, &mut last);
    }
    let secs = t.elapsed().as_secs_f64();
    let fps = args.frames as f64 / secs;
    println!(
        "  render: {:.1} ms per frame set, {:.2} frame sets/s ({:.1} M rays/s)",
        secs * 1e3 / args.frames as f64,
        fps,
        fps * samples as f64 / 1e6
    );
    if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
        let per_set = (b - a) / args.frames as f64;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        println!(
            "  render CPU time: {per_set:.2} core-seconds per frame set (this process got {:.2} of {cores} cores; \
             {:.2} frame sets/s if it had them all)",
            (b - a) / secs,
            cores as f64 / per_set.max(1e-9)
        );
    }
    let grid = spec.gt_grid();
    let t = Instant::now();
    for (_, pose) in poses.iter().skip(1) {
        std::hint::black_box(omnidepth(&scene.world, &grid, pose));
    }
    let gt_ms = t.elapsed().as_secs_f64() * 1e3 / args.frames as f64;
    println!(
        "  ground truth ({}×{} inverse depth): {gt_ms:.1} ms per frame",
        grid.width, grid.height
    );
    let t = Instant::now();
    let bytes: usize = last
        .par_iter()
        .zip(&rays.cameras)
        .map(|(img, cam)| {
            let mut buf = Vec::new();
            let enc =
                PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Sub);
            enc.write_image(
                img,
                cam.width as u32,
                cam.height as u32,
                ExtendedColorType::L8,
            )
            .map(|()| buf.len())
        })
        .collect::<Result<Vec<_>, _>>()?
        .iter()
        .sum();
    let png_ms = t.elapsed().as_secs_f64() * 1e3;
    println!(
        "  PNG encoding: {png_ms:.1} ms per frame set ({:.1} MB)",
        bytes as f64 / 1e6
    );
    println!(
        "  whole `sim` frame set (render + GT + PNG, without disk): {:.2} frame sets/s",
        1e3 / (1e3 / fps + gt_ms + png_ms)
    );
    println!("  load average after {}", load_average());
    if args.report {
        report(args, &rays, &last)?;
    }
    Ok(())
}

/// Prints the realism figures of `rendered` (one image per camera of
/// `rays`) against the real dataset's first frame set.
fn report(args: &BenchSimArgs, rays: &RigRays, rendered: &[Vec<u8>]) -> anyhow::Result<()> {
    let real_dir = match &args.real {
        Some(p) => p.clone(),
        None => crate::samples::sample("sunny_single")
            .context("no real sample for the report: pass --real DIR")?,
    };
    let ds = Dataset::open(&real_dir)?;
    let set = ds.load_frame_set(0)?;
    const FAST_T: u8 = 20;
    let mut real = Mean::default();
    for (k, img) in set.iter().enumerate() {
        let mask = match ds.load_mask(k)? {
            Some(m) => m
                .data
                .iter()
                .map(|&v| u8::from(v == 0))
                .collect::<Vec<u8>>(),
            None => {
                let cam = &ds.config.cameras[k].model;
                (0..img.height)
                    .flat_map(|r| (0..img.width).map(move |c| (c, r)))
                    .map(|(c, r)| {
                        u8::from(cam.unproject(&Vector2::new(c as f64, r as f64)).is_some())
                    })
                    .collect()
            }
        };
        let s = measure(&img.data, img.width, img.height, Some(&mask), FAST_T);
        println!(
            "  real cam{}: {:.2} corners/1000 px, spread p95−p5 {} (p5 {}, p95 {}), std {:.1}, mean {:.1}",
            k + 1,
            s.corner_density,
            s.spread(),
            s.p5,
            s.p95,
            s.std,
            s.mean
        );
        real.add(&s);
    }
    let mut sim = Mean::default();
    for (k, (img, cam)) in rendered.iter().zip(&rays.cameras).enumerate() {
        let s = measure(img, cam.width, cam.height, Some(&cam.valid), FAST_T);
        println!(
            "  sim  cam{}: {:.2} corners/1000 px, spread p95−p5 {} (p5 {}, p95 {}), std {:.1}, mean {:.1}",
            k + 1,
            s.corner_density,
            s.spread(),
            s.p5,
            s.p95,
            s.std,
            s.mean
        );
        sim.add(&s);
    }
    let (rd, rs, rstd, _) = real.get();
    let (sd, ss, sstd, _) = sim.get();
    let within = |r: f64| {
        if (0.5..=2.0).contains(&r) {
            "within"
        } else {
            "OUTSIDE"
        }
    };
    println!(
        "realism vs {} (FAST-9, threshold {FAST_T}, in-FOV pixels, mean of 4 cameras):",
        real_dir.display()
    );
    println!(
        "  corner density: sim {sd:.2} / real {rd:.2} per 1000 px = {:.2}× ({} 0.5–2×)",
        sd / rd,
        within(sd / rd)
    );
    println!(
        "  histogram spread p95−p5: sim {ss:.1} / real {rs:.1} = {:.2}× ({} 0.5–2×); std sim {sstd:.1} / real {rstd:.1} = {:.2}×",
        ss / rs,
        within(ss / rs),
        sstd / rstd
    );
    Ok(())
}
