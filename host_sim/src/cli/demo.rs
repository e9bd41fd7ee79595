//! `omnislam demo`: the pipeline as far as it is built, on the built-in
//! defaults and nothing else: a simulated sequence of the default rig, its
//! 360° depth by spherical sweeping, a TSDF map fused from that depth (at
//! the ground-truth poses, until visual odometry exists) and both measured
//! against the simulator's ground truth.
//!
//! Every step is the job behind the subcommand of the same name, run with
//! its documented defaults (the options below are passed on, nothing
//! else), so the demo shows what `omnislam sim`, `depth`, `map` and `eval`
//! do by themselves. `OUT/`
//! receives `data/` (the sequence, OmniMVS layout, with `scene_gt.ply`),
//! `depth/` (index TIFFs, colourised PNGs, `depth.json`), `map/`
//! (`mesh.ply`, `map.json`: from the estimated depth), `map_gt/` (the same
//! from the ground-truth depth: the paper's reference map) and
//! `metrics.json`: `eval depth`, and `eval map` of `map/` against `map_gt/`
//! (the paper's protocol for the map; `data/scene_gt.ply`, the simulator's
//! surface sample, is there for `omnislam eval map` too, but it holds every
//! 4th ground-truth ray, also those beyond the maps' 30 m range, so its
//! accuracy figures measure its own sparsity more than the map).

use super::progress::{Bar, FRAMES};
use crate::depth::dataset_eval::{evaluate_dataset, DepthEvalParams};
use crate::depth::{run_dataset, Backend, DepthParams};
use crate::io::OwnedDir;
use crate::map::dataset::DepthSource;
use crate::map::{evaluate_mesh_files, fuse_dataset, MapParams};
use crate::sim::scenes::SceneKind;
use crate::sim::{simulate, SimParams};
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `omnislam demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder. Other files in it stay; the entries a demo writes
    /// (`data/`, `depth/`, `map/`, `map_gt/`, `metrics.json`) are replaced
    /// when the folder is a former demo's (it holds `.omnislam-demo`),
    /// and refused otherwise.
    #[arg(long, default_value = "omnislam-demo")]
    pub out: PathBuf,
    /// Scene to simulate: urban, indoor or things.
    #[arg(long, default_value = "urban")]
    pub scene: SceneKind,
    /// Number of frame sets.
    #[arg(long, default_value_t = 3)]
    pub frames: usize,
    /// Random seed of the scene and the camera noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Depth backend (`vulkan` falls back to the CPU with a warning when no
    /// Vulkan driver exists).
    #[arg(long, value_enum, default_value_t = Backend::Vulkan)]
    pub backend: Backend,
    /// Distance thresholds of the map evaluation (metres, comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "0.1,0.2,0.3")]
    pub thresholds: Vec<f64>,
}

/// The entries a demo writes into its folder, and its marker.
const DEMO_DIR: OwnedDir<'static> = OwnedDir {
    tool: "demo",
    marker: ".omnislam-demo",
    entries: &["data", "depth", "map", "map_gt", "metrics.json"],
};

/// One step's banner on stderr (the steps print their own progress).
fn banner(step: usize, what: &str) {
    eprintln!("\n== demo step {step}/4: {what}");
}

/// `metrics[key]` as a number, for the summary.
fn number(v: &serde_json::Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(k))?.as_f64()
}

/// Runs `omnislam demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let out = |sub: &str| -> PathBuf { args.out.join(sub) };
    let (data, depth) = (out("data"), out("depth"));
    let (map, map_gt) = (out("map"), out("map_gt"));
    let metrics_path = out("metrics.json");
    // Every step's parameters first, and what can be checked before any
    // work (nothing of a former run is removed for a typo).
    let sim_params = SimParams {
        seed: args.seed,
        ..SimParams::new(args.scene, args.frames)
    };
    sim_params.spec()?;
    let depth_params = DepthParams {
        backend: args.backend,
        ..DepthParams::default()
    };
    let map_params = [
        (DepthSource::Predicted(depth.clone()), &map),
        (DepthSource::GroundTruth, &map_gt),
    ]
    .map(|(source, dir)| {
        let params = MapParams {
            depth: source,
            ..MapParams::default()
        };
        (params, dir)
    });
    if let Some(t) = args
        .thresholds
        .iter()
        .find(|t| !(t.is_finite() && **t > 0.0))
    {
        anyhow::bail!("--thresholds must be positive metres, got {t}");
    }
    DEMO_DIR.prepare(&args.out)?;
    let start = Instant::now();

    banner(1, "simulate a sequence of the built-in rig");
    let bar = Bar::new(super::sim::SIM_SETS).with_message(format!("sim {}", args.scene));
    let sim = simulate(&sim_params, &data, &bar)?;
    super::sim::print_report(&sim, args.scene, args.seed);
    banner(2, "360° depth by spherical sweeping");
    let report = run_dataset(&data, &depth, &depth_params, &Bar::new(FRAMES))?;
    super::depth::print_report(&report);
    banner(
        3,
        "TSDF maps of the estimated and the ground-truth depth, at the ground-truth poses",
    );
    for (params, dir) in &map_params {
        let report = fuse_dataset(&data, dir, params, &Bar::new(FRAMES).cleared())?;
        super::map::print_report(&report);
    }
    banner(4, "evaluate against the simulator's ground truth");
    let depth_eval = evaluate_dataset(&data, &depth, &DepthEvalParams::default())?;
    let map_eval = evaluate_mesh_files(
        &map.join("mesh.ply"),
        &map_gt.join("mesh.ply"),
        &args.thresholds,
    )?;
    let metrics = serde_json::json!({
        "depth": serde_json::to_value(depth_eval)?,
        "map": serde_json::to_value(map_eval)?,
    });
    std::fs::write(&metrics_path, serde_json::to_string_pretty(&metrics)?)
        .with_context(|| format!("writing {}", metrics_path.display()))?;
    print_summary(args, &metrics, &args.out, start.elapsed().as_secs_f64());
    Ok(())
}

/// The demo's result in a few lines on stdout.
fn print_summary(args: &DemoArgs, metrics: &serde_json::Value, out: &Path, secs: f64) {
    let pct = |path: &[&str]| {
        number(metrics, path).map_or_else(|| "–".to_string(), |x| format!("{x:.3} %"))
    };
    println!(
        "\ndemo: `{}`, {} frame sets (seed {}) in {:.1} s, written to {}",
        args.scene,
        args.frames,
        args.seed,
        secs,
        out.display()
    );
    println!(
        "  depth: mean E {}, RMS {}, rays with E > 3 %: {}",
        pct(&["depth", "metrics", "mean_e"]),
        pct(&["depth", "metrics", "rms_e"]),
        pct(&["depth", "metrics", "share_e_gt_3"])
    );
    let scores = metrics["map"]["scores"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let scores: Vec<String> = scores
        .iter()
        .map(|s| {
            let f = |k: &str| s.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
            format!(
                "{} m: completeness {:.3}, accuracy {:.3}",
                f("threshold"),
                f("completeness"),
                f("accuracy")
            )
        })
        .collect();
    println!(
        "  map against the ground-truth-depth map: {}",
        scores.join("; ")
    );
    println!(
        "  files: data/ (sequence), depth/ (index maps), map/ and map_gt/ (meshes), metrics.json"
    );
}
