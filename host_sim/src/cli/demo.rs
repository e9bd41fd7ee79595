//! `omnislam demo`: the system on the built-in defaults and nothing else:
//! a simulated `urban` sequence of the default rig (`omnislam sim`), then
//! `omnislam run` on it — visual odometry, 360° depth by spherical
//! sweeping on the keyframes, the TSDF map fused at the estimated poses —
//! measured against the simulator's ground truth, which nothing but the
//! evaluation reads.
//!
//! Every step is the library call behind the subcommand of the same name,
//! run with its documented defaults (the options below are passed on,
//! nothing else), so the demo shows what `omnislam sim` and `omnislam run`
//! do by themselves. `OUT/` receives `data/` (the sequence, OmniMVS layout,
//! with its ground truth) and `run/` (what `omnislam run` writes:
//! `trajectory.tum`, `keyframes.tum`, `depth/`, `mesh.ply`, `run.json`,
//! `metrics.json`, `map_gt/` — the map of the true depth at the true poses
//! that the map is measured against — and `report.html`).

use super::progress::Bar;
use super::run::{interrupt_flag, print_summary, score, RUN_BAR};
use crate::depth::Backend;
use crate::io::OwnedDir;
use crate::run::{number, run_system, RunJob};
use crate::sim::scenes::SceneKind;
use crate::sim::{simulate, SimParams};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `omnislam demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder. Other files in it stay; the entries a demo writes
    /// (`data/`, `run/`, and those of former versions: `depth/`, `map/`,
    /// `map_gt/`, `metrics.json`) are replaced
    /// when the folder is a former demo's (it holds `.omnislam-demo`),
    /// and refused otherwise.
    #[arg(long, default_value = "omnislam-demo")]
    pub out: PathBuf,
    /// Scene to simulate: urban, indoor or things.
    #[arg(long, default_value = "urban")]
    pub scene: SceneKind,
    /// Number of frame sets (30: about 15 m of street, enough for the
    /// trajectory error to mean something).
    #[arg(long, default_value_t = 30)]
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
    entries: &["data", "run", "depth", "map", "map_gt", "metrics.json"],
};

/// One step's banner on stderr (the steps print their own progress).
fn banner(step: usize, what: &str) {
    eprintln!("\n== demo step {step}/2: {what}");
}

/// Runs `omnislam demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let data = args.out.join("data");
    let out = args.out.join("run");
    // Every step's parameters first, and what can be checked before any
    // work (nothing of a former run is removed for a typo).
    let sim_params = SimParams {
        seed: args.seed,
        ..SimParams::new(args.scene, args.frames)
    };
    sim_params.spec()?;
    if let Some(t) = args
        .thresholds
        .iter()
        .find(|t| !(t.is_finite() && **t > 0.0))
    {
        anyhow::bail!("--thresholds must be positive metres, got {t}");
    }
    let job = RunJob {
        backend: args.backend,
        thresholds: args.thresholds.clone(),
        ..RunJob::new(data.clone(), out.clone())
    };
    DEMO_DIR.prepare(&args.out)?;
    let stop = interrupt_flag()?;
    let start = Instant::now();

    banner(1, "simulate a sequence of the built-in rig");
    let bar = Bar::new(super::sim::SIM_SETS).with_message(format!("sim {}", args.scene));
    let sim = simulate(&sim_params, &data, &bar)?;
    super::sim::print_report(&sim, args.scene, args.seed);
    banner(
        2,
        "the system: odometry, 360° depth on keyframes, TSDF at the estimated poses",
    );
    let summary = run_system(&job, &Bar::new(RUN_BAR), &stop)?;
    print_summary(&summary);
    let secs = start.elapsed().as_secs_f64();
    println!(
        "\ndemo: `{}`, {} frame sets (seed {}) in {:.1} s, written to {}",
        args.scene,
        summary.frames,
        args.seed,
        secs,
        args.out.display()
    );
    if let Some(m) = &summary.metrics {
        let pct = |p: &[&str]| number(m, p).map_or_else(|| "–".into(), |x| format!("{x:.3} %"));
        println!(
            "  depth: mean E {}, rays with E > 3 %: {}",
            pct(&["depth", "metrics", "mean_e"]),
            pct(&["depth", "metrics", "share_e_gt_3"])
        );
        println!(
            "  trajectory: ATE {} of the path, {} m RMS",
            pct(&["trajectory", "ate", "rmse_percent_of_path"]),
            number(m, &["trajectory", "ate", "translation_m", "rmse"])
                .map_or_else(|| "–".into(), |x| format!("{x:.3}"))
        );
        let scores: Vec<String> = args
            .thresholds
            .iter()
            .map(|&t| {
                format!(
                    "{t} m: completeness {}, accuracy {}",
                    score(m, t, "completeness"),
                    score(m, t, "accuracy")
                )
            })
            .collect();
        println!(
            "  map against the map of the true depth at the true poses: {}",
            scores.join("; ")
        );
    }
    println!(
        "  files: data/ (sequence with ground truth), run/ (trajectory.tum, depth/, mesh.ply, metrics.json, report.html)"
    );
    Ok(())
}
