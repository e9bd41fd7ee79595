//! `omnislam eval traj`: an estimated trajectory against its ground truth
//! (TUM files), with the `evo` tool's definitions: ATE after an SE(3)
//! Umeyama alignment, RPE per 10 m of path, end-point errors; prints JSON.
//! The definitions are in `docs/eval-traj.md`, the work in
//! [`crate::trajectory`].

use crate::io::read_tum;
use crate::trajectory::{evaluate, EvalOptions, RpePairs};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `omnislam eval traj`.
#[derive(Debug, Args)]
pub struct EvalTrajArgs {
    /// The estimated trajectory (TUM: `t x y z qx qy qz qw`, T_world_rig).
    #[arg(long)]
    pub est: PathBuf,
    /// The ground-truth trajectory (TUM, e.g. `DATA/trajectory_gt.tum`).
    #[arg(long)]
    pub gt: PathBuf,
    /// The largest timestamp difference of a matched pair, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_dt: f64,
    /// Added to the estimate's timestamps before matching, seconds.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub t_offset: f64,
    /// RPE segment length, metres of ground-truth path.
    #[arg(long, default_value_t = 10.0)]
    pub segment: f64,
    /// RPE pairs: a segment from every pose, or segments end to end from
    /// the first (evo's default).
    #[arg(long, value_enum, default_value_t = RpePairs::Every)]
    pub rpe_pairs: RpePairs,
    /// Also fit a scale (Sim(3)), for an estimate without metric scale.
    #[arg(long)]
    pub scale: bool,
}

/// Runs `omnislam eval traj`: prints [`evaluate_files`]'s JSON.
pub fn run(args: &EvalTrajArgs) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(&evaluate_files(args)?)?);
    Ok(())
}

/// The report `omnislam eval traj` prints, as JSON: the files' names and
/// [`crate::trajectory::TrajReport`].
pub fn evaluate_files(args: &EvalTrajArgs) -> anyhow::Result<serde_json::Value> {
    let est = read_tum(&args.est)?;
    let gt = read_tum(&args.gt)?;
    let opts = EvalOptions {
        max_dt: args.max_dt,
        t_offset: args.t_offset,
        segment_m: args.segment,
        rpe_pairs: args.rpe_pairs,
        with_scale: args.scale,
    };
    let report = evaluate(&est, &gt, &opts).map_err(|e| {
        anyhow::anyhow!("{} against {}: {e}", args.est.display(), args.gt.display())
    })?;
    let mut out = serde_json::json!({
        "est": args.est.display().to_string(),
        "gt": args.gt.display().to_string(),
    });
    if let (Some(o), serde_json::Value::Object(r)) =
        (out.as_object_mut(), serde_json::to_value(report)?)
    {
        o.extend(r);
    }
    Ok(out)
}
