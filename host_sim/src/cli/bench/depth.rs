//! `omnislam bench depth`: wall-clock time of every sweep stage, CPU
//! reference and Vulkan in the same run, at the default 640×160×192 from
//! four 800×768 images of the built-in rig (or a dataset's rig and frame).
//!
//! The images are the synthetic box room of `depth::synthetic` rendered
//! through the rig, so the run also reports each backend's error against the
//! exact ground truth and the GPU–CPU difference of the index maps.

use crate::calib::default_rig;
use crate::cli::depth::SweepOptions;
use crate::dataset::{Dataset, GreyImage};
use crate::depth::eval::MetricsAccumulator;
use crate::depth::gpu::VulkanSweep;
use crate::depth::net_cpu::{memory_plan, NetStageTimes};
use crate::depth::net_depth::{DepthMethod, NetworkDepth, WeightsSource};
use crate::depth::synthetic::SyntheticWorld;
use crate::depth::{frame_of, CpuSweep, DepthError, DepthMap, StageTimes};
use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

/// Which backends to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// CPU reference and Vulkan.
    Both,
    /// The CPU reference only.
    Cpu,
    /// Vulkan only.
    Vulkan,
}

/// Arguments of `omnislam bench depth`.
#[derive(Debug, Args)]
pub struct BenchDepthArgs {
    /// Take the rig and the first frame set from this dataset instead of the
    /// built-in rig and a synthetic frame.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Frames timed per backend (after one warm-up frame).
    #[arg(long, default_value_t = 2)]
    pub repeat: usize,
    /// Backends to time.
    #[arg(long, value_enum, default_value_t = Which::Both)]
    pub backend: Which,
    /// Print the result as JSON only.
    #[arg(long)]
    pub json: bool,
    /// Depth method: the classical sweep, or a network (`tiny`, `small`,
    /// `omnimvs`), timed per stage on `--backend cpu` or `vulkan`.
    #[arg(long, value_enum, default_value_t = DepthMethod::Classical)]
    pub method: DepthMethod,
    /// The network's weights (safetensors, or `random:SEED`; default
    /// `random:1`: timing does not depend on the values).
    #[arg(long)]
    pub weights: Option<String>,
    /// Sweep shape and parameters.
    #[command(flatten)]
    pub sweep: SweepOptions,
}

#[derive(Debug, Default, serde::Serialize)]
struct BackendResult {
    backend: String,
    /// Lookup tables (and masks): once per rig, seconds.
    lookup_s: f64,
    /// Mean over the timed frames, per stage, seconds.
    mean: StageTimes,
    /// Fastest timed frame, seconds (all stages).
    best_frame_s: f64,
    /// Mean frame, seconds (all stages).
    mean_frame_s: f64,
    /// Mean E against the synthetic ground truth (percent), if known.
    mean_e: Option<f64>,
    /// Share of rays with E > 3 %.
    share_e_gt_3: Option<f64>,
}

fn add(a: &mut StageTimes, b: &StageTimes) {
    a.normalize += b.normalize;
    a.warp += b.warp;
    a.cost += b.cost;
    a.sgm += b.sgm;
    a.regression += b.regression;
}

/// Runs one warm-up frame and `repeat` timed frames through `estimate`,
/// filling `r`'s mean, best and mean-frame times; returns the warm-up map.
fn time_frames(
    r: &mut BackendResult,
    bar: &ProgressBar,
    name: &str,
    repeat: usize,
    mut estimate: impl FnMut() -> Result<(DepthMap, StageTimes), DepthError>,
) -> Result<DepthMap, DepthError> {
    bar.set_message(format!("{name}: warm-up frame"));
    let (map, _) = estimate()?;
    bar.inc(1);
    for i in 0..repeat {
        bar.set_message(format!("{name}: frame {}", i + 1));
        let (_, t) = estimate()?;
        add(&mut r.mean, &t);
        r.best_frame_s = r.best_frame_s.min(t.total());
        bar.inc(1);
    }
    bar.finish_and_clear();
    r.mean = scale(&r.mean, 1.0 / repeat as f64);
    r.mean_frame_s = r.mean.total();
    Ok(map)
}

fn scale(a: &StageTimes, s: f64) -> StageTimes {
    StageTimes {
        normalize: a.normalize * s,
        warp: a.warp * s,
        cost: a.cost * s,
        sgm: a.sgm * s,
        regression: a.regression * s,
    }
}

/// Runs `omnislam bench depth`.
pub fn run(args: &BenchDepthArgs) -> anyhow::Result<()> {
    if args.repeat == 0 {
        anyhow::bail!("--repeat must be at least 1");
    }
    let repeat = args.repeat;
    let (config, images, gt) = match &args.data {
        Some(dir) => {
            let ds = Dataset::open(dir).with_context(|| format!("opening {}", dir.display()))?;
            if ds.is_empty() {
                anyhow::bail!("{}: the dataset has no frames", dir.display());
            }
            let images = ds.load_frame_set(0)?;
            let gt = ds.load_gt_inverse_depth(0)?.map(|m| m.data);
            (ds.config, images, gt)
        }
        None => (default_rig(), Vec::new(), None),
    };
    let rig = config.rig()?;
    let geometry = args.sweep.geometry(config.min_depth)?;
    let params = args.sweep.params();
    let (images, gt) = if images.is_empty() {
        let t0 = Instant::now();
        let world = SyntheticWorld::demo(7);
        let images: Vec<GreyImage> = world.render_images(&rig);
        let gt_ok = (geometry.grid.max_latitude - std::f64::consts::FRAC_PI_4).abs() < 1e-12;
        let gt = gt_ok.then(|| world.inverse_depth(&geometry.grid));
        if !args.json {
            eprintln!(
                "rendered the synthetic room through {} in {:.1} s",
                config.name(),
                t0.elapsed().as_secs_f64()
            );
        }
        (images, gt)
    } else {
        (images, gt)
    };
    let frame = frame_of(&images)?;
    if args.method != DepthMethod::Classical {
        return run_network(args, &rig, geometry, &frame);
    }
    let sizes: Vec<String> = images
        .iter()
        .map(|i| format!("{}x{}", i.width, i.height))
        .collect();
    let accuracy = |map: &DepthMap| -> Option<(f64, f64)> {
        let gt = gt.as_ref()?;
        let mut acc = MetricsAccumulator::new(geometry.hypotheses.count);
        acc.add(&map.index, gt, &geometry.hypotheses).ok()?;
        let m = acc.metrics();
        Some((m.mean_e, m.share_e_gt_3))
    };
    let style = ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    let mut results = Vec::new();
    let mut maps: Vec<DepthMap> = Vec::new();

    if args.backend != Which::Vulkan {
        let bar = ProgressBar::new(repeat as u64 + 2).with_style(style.clone());
        bar.set_message("cpu: lookup tables");
        let t0 = Instant::now();
        let cpu = CpuSweep::new(&rig, geometry, params)?;
        let mut r = BackendResult {
            backend: "cpu".into(),
            lookup_s: t0.elapsed().as_secs_f64(),
            best_frame_s: f64::INFINITY,
            ..Default::default()
        };
        bar.inc(1);
        let map = time_frames(&mut r, &bar, "cpu", repeat, || cpu.estimate(&frame))?;
        if let Some((e, s3)) = accuracy(&map) {
            r.mean_e = Some(e);
            r.share_e_gt_3 = Some(s3);
        }
        results.push(r);
        maps.push(map);
    }
    let mut vulkan_error = None;
    if args.backend != Which::Cpu {
        let bar = ProgressBar::new(repeat as u64 + 2).with_style(style);
        bar.set_message("vulkan: device, kernels, lookup tables");
        match VulkanSweep::new(&rig, geometry, params, None) {
            Err(e) => {
                bar.finish_and_clear();
                eprintln!("warning: Vulkan not timed: {e}");
                vulkan_error = Some(e.to_string());
            }
            Ok(mut gpu) => {
                bar.inc(1);
                let t0 = Instant::now();
                gpu.gpu()
                    .compute_luts(&rig, &geometry.grid, &geometry.hypotheses)?;
                let lookup_s = t0.elapsed().as_secs_f64();
                let mut r = BackendResult {
                    backend: format!("vulkan ({})", gpu.device_name()),
                    lookup_s,
                    best_frame_s: f64::INFINITY,
                    ..Default::default()
                };
                let map = time_frames(&mut r, &bar, "vulkan", repeat, || gpu.estimate(&frame))?;
                if let Some((e, s3)) = accuracy(&map) {
                    r.mean_e = Some(e);
                    r.share_e_gt_3 = Some(s3);
                }
                results.push(r);
                maps.push(map);
            }
        }
    }
    let gpu_cpu = (maps.len() == 2).then(|| {
        let d: f64 = maps[0]
            .index
            .iter()
            .zip(&maps[1].index)
            .map(|(a, b)| f64::from((a - b).abs()))
            .sum();
        d / maps[0].index.len() as f64
    });
    let out = serde_json::json!({
        "shape": format!("{}x{}x{}", geometry.grid.width, geometry.grid.height, geometry.hypotheses.count),
        "images": sizes,
        "rig": config.name(),
        "threads": rayon::current_num_threads(),
        "repeat": repeat,
        "results": results,
        "gpu_cpu_mean_abs_index_diff": gpu_cpu,
        "vulkan_error": vulkan_error,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "sweep {} from {} ({}), {} rayon threads, mean of {} frames after a warm-up",
        out["shape"].as_str().unwrap_or(""),
        sizes.join(", "),
        config.name(),
        rayon::current_num_threads(),
        repeat
    );
    println!(
        "{:<34} {:>8} {:>9} {:>8} {:>8} {:>8} {:>10} {:>9} {:>9} {:>7}",
        "backend",
        "lookup",
        "normalise",
        "warp",
        "cost",
        "sgm",
        "regression",
        "frame",
        "best",
        "mean E"
    );
    for r in &results {
        println!(
            "{:<34} {:>8.3} {:>9.3} {:>8.3} {:>8.3} {:>8.3} {:>10.3} {:>9.3} {:>9.3} {:>7}",
            r.backend,
            r.lookup_s,
            r.mean.normalize,
            r.mean.warp,
            r.mean.cost,
            r.mean.sgm,
            r.mean.regression,
            r.mean_frame_s,
            r.best_frame_s,
            r.mean_e.map_or("-".into(), |e| format!("{e:.2}%"))
        );
    }
    println!("(seconds; lookup is once per rig, not part of a frame)");
    if let Some(d) = gpu_cpu {
        println!("GPU-CPU index maps: mean |difference| {d:.4} index");
    }
    Ok(())
}

/// `bench depth --method tiny|small|omnimvs --backend cpu|vulkan`: the
/// network's stages (tables once, then a warm-up frame and `--repeat` timed frames), its
/// largest buffers and the process's peak resident memory.
fn run_network(
    args: &BenchDepthArgs,
    rig: &omnislam_core::camera::Rig<{ crate::depth::CAMERAS }>,
    geometry: omnislam_core::sweep::SweepGeometry,
    frame: &crate::depth::Frame<'_>,
) -> anyhow::Result<()> {
    let size = args
        .method
        .network()
        .ok_or_else(|| anyhow::anyhow!("not a network"))?;
    let backend = match args.backend {
        Which::Cpu => crate::depth::Backend::Cpu,
        Which::Vulkan => crate::depth::Backend::Vulkan,
        Which::Both => anyhow::bail!(
            "bench depth --method {} times one backend: --backend cpu or vulkan",
            args.method.name()
        ),
    };
    let source = WeightsSource::parse(args.weights.as_deref().unwrap_or("random:1"))?;
    let weights = source.load(size)?;
    let (ch, params) = (weights.channels, weights.parameters);
    let t0 = Instant::now();
    let net = NetworkDepth::on(rig, geometry, weights, &[], backend)?;
    let lookup_s = t0.elapsed().as_secs_f64();
    let backend_name = net.backend_name();
    let (_, _) = net.estimate(frame)?;
    let mut sum = NetStageTimes::default();
    let mut best = f64::INFINITY;
    for _ in 0..args.repeat {
        let (_, t) = net.estimate(frame)?;
        sum.features += t.features;
        sum.sweep += t.sweep;
        sum.encoder += t.encoder;
        sum.decoder += t.decoder;
        sum.regression += t.regression;
        best = best.min(t.total());
    }
    let n = args.repeat as f64;
    let mean = NetStageTimes {
        features: sum.features / n,
        sweep: sum.sweep / n,
        encoder: sum.encoder / n,
        decoder: sum.decoder / n,
        regression: sum.regression / n,
    };
    let (iw, ih) = (frame[0].width(), frame[0].height());
    let (buffers, peak) = memory_plan(ch, iw, ih, geometry.dims());
    let peak_rss = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let l = s.lines().find(|l| l.starts_with("VmHWM:"))?;
            l.split_whitespace().nth(1)?.parse::<u64>().ok()
        });
    let mib = |b: u64| b as f64 / f64::from(1 << 20);
    let out = serde_json::json!({
        "method": args.method.name(),
        "weights": source.describe(),
        "channels": ch,
        "parameters": params,
        "shape": format!("{}x{}x{}", geometry.grid.width, geometry.grid.height, geometry.hypotheses.count),
        "images": format!("4 x {iw}x{ih}"),
        "backend": backend_name,
        "threads": rayon::current_num_threads(),
        "repeat": args.repeat,
        "lookup_s": lookup_s,
        "mean": mean,
        "mean_frame_s": mean.total(),
        "best_frame_s": best,
        "planned_peak_mib": mib(peak),
        "peak_rss_mib": peak_rss.map(|k| k as f64 / 1024.0),
        "buffers_mib": buffers.iter().map(|(n, b)| (n.clone(), mib(*b))).collect::<Vec<_>>(),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} ({params} parameters, {}) at {} from 4 x {iw}x{ih}, {backend_name}, {} rayon threads, mean of {} frames after a warm-up",
        args.method.name(),
        source.describe(),
        out["shape"].as_str().unwrap_or(""),
        rayon::current_num_threads(),
        args.repeat
    );
    println!(
        "lookup {lookup_s:.3} s | features {:.3} | sweep {:.3} | encoder {:.3} | decoder {:.3} | regression {:.3} | frame {:.3} s (best {best:.3})",
        mean.features, mean.sweep, mean.encoder, mean.decoder, mean.regression, mean.total()
    );
    println!(
        "planned peak {:.0} MiB, measured peak RSS {} MiB; largest buffers:",
        mib(peak),
        peak_rss.map_or("?".into(), |k| format!("{:.0}", k as f64 / 1024.0))
    );
    for (name, b) in buffers.iter().take(4) {
        println!("  {:>8.1} MiB  {name}", mib(*b));
    }
    Ok(())
}
