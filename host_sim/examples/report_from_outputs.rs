//! Fills a [`ReportData`] from the outputs of the separate subcommands
//! (`omnislam sim`, `vo`, `map`, `depth`, `eval traj`, `eval depth`) and
//! writes `report.html`: an example of the report on a real little run
//! until `omnislam run` writes its own. See `docs/report.md` for the
//! commands.

use anyhow::Context;
use clap::Parser;
use omnislam_sim::dataset::Dataset;
use omnislam_sim::depth::colour::turbo;
use omnislam_sim::io::depth_output::DepthMeta;
use omnislam_sim::io::read_tum;
use omnislam_sim::map::read_ply;
use omnislam_sim::report::{
    tracking_state_from_name, write_report, DepthImage, DepthPreview, MetricRow, MetricSection,
    ReportData, ReportPose, TrackingState,
};
use std::path::PathBuf;
use std::time::Instant;

/// Where the outputs are.
#[derive(Debug, Parser)]
struct Args {
    /// Dataset folder (OmniMVS layout, with ground truth).
    #[arg(long)]
    data: PathBuf,
    /// `omnislam vo` output folder (trajectory.tum, keyframes.tum, vo.json).
    #[arg(long)]
    vo: PathBuf,
    /// A mesh (`omnislam map`'s mesh.ply).
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// `omnislam depth` output folder: its colourised maps are shown.
    #[arg(long)]
    depth: Option<PathBuf>,
    /// `omnislam eval traj` JSON.
    #[arg(long)]
    traj_eval: Option<PathBuf>,
    /// `omnislam eval depth` JSON.
    #[arg(long)]
    depth_eval: Option<PathBuf>,
    /// The report to write.
    #[arg(long)]
    out: PathBuf,
}

fn json(path: &PathBuf) -> anyhow::Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}

fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    path.iter()
        .try_fold(v, |v, k| v.get(k))
        .and_then(|v| v.as_f64())
        .unwrap_or(f64::NAN)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let dataset = Dataset::open(&args.data)?;
    let vo = json(&args.vo.join("vo.json"))?;
    let estimate = read_tum(&args.vo.join("trajectory.tum"))?;
    let per_frame = vo["per_frame"].as_array().cloned().unwrap_or_default();
    let trajectory = estimate
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            let f = per_frame.get(i);
            let state = f
                .and_then(|f| f["state"].as_str())
                .and_then(tracking_state_from_name)
                .unwrap_or(TrackingState::Tracking);
            let p = pose.T_world_rig.translation;
            ReportPose {
                t: pose.t,
                position: [p.x, p.y, p.z],
                keyframe: f.and_then(|f| f["keyframe"].as_bool()).unwrap_or(false),
                state,
            }
        })
        .collect::<Vec<_>>();
    let ground_truth = dataset.load_gt_trajectory()?.map(|gt| {
        gt.iter()
            .map(|p| {
                let t = p.T_world_rig.translation;
                [t.x, t.y, t.z]
            })
            .collect()
    });

    // Previews: the estimated maps where there are some, and the ground
    // truth of the last frame set (coloured as an index map would be).
    let mut depth_previews = Vec::new();
    if let Some(dir) = &args.depth {
        let meta = DepthMeta::read(dir)?.context("no depth.json")?;
        for &number in meta.frames.iter().take(2) {
            let index = dataset
                .frames
                .iter()
                .position(|&f| f == number)
                .context("frame")?;
            depth_previews.push(DepthPreview {
                frame: number,
                images: dataset.load_frame_set(index)?,
                depth: DepthImage::Png(std::fs::read(dir.join(format!("{number:05}.png")))?),
                caption: format!("estimated ({})", meta.backend),
            });
        }
    }
    let last = dataset.len() - 1;
    if let Some(gt) = dataset.load_gt_inverse_depth(last)? {
        depth_previews.push(DepthPreview {
            frame: dataset.frames[last],
            images: dataset.load_frame_set(last)?,
            depth: DepthImage::Rgb {
                width: gt.width,
                height: gt.height,
                pixels: gt.data.iter().flat_map(|&inv| turbo(inv)).collect(),
            },
            caption: "ground truth (inverse depth 0 … 1 /m)".into(),
        });
    }

    let mut metrics = Vec::new();
    if let Some(path) = &args.depth_eval {
        let d = json(path)?;
        metrics.push(MetricSection {
            title: "Depth (against the ground truth)".into(),
            rows: vec![
                MetricRow::number(
                    "mean E",
                    num(&d, &["metrics", "mean_e"]),
                    "% of the index range",
                ),
                MetricRow::number("E > 3", num(&d, &["metrics", "share_e_gt_3"]), "% of rays"),
                MetricRow::number("frames", num(&d, &["metrics", "frames"]), ""),
            ],
        });
    }
    if let Some(path) = &args.traj_eval {
        let t = json(path)?;
        metrics.push(MetricSection {
            title: "Trajectory (after SE(3) alignment)".into(),
            rows: vec![
                MetricRow::number("ATE RMSE", num(&t, &["ate", "translation_m", "rmse"]), "m"),
                MetricRow::number("ATE max", num(&t, &["ate", "translation_m", "max"]), "m"),
                MetricRow::number(
                    "ATE RMSE",
                    num(&t, &["ate", "rmse_percent_of_path"]),
                    "% of the path",
                ),
                MetricRow::number(
                    "RPE translation",
                    num(&t, &["rpe", "translation_percent", "rmse"]),
                    "% over 10 m",
                ),
                MetricRow::number("ground-truth path", num(&t, &["gt_path_length_m"]), "m"),
            ],
        });
    }

    let frames = num(&vo, &["frames"]).max(1.0);
    let stages = [
        "load", "warp", "klt", "ransac", "pose_ba", "orb", "matching", "local_ba", "odometry",
    ]
    .iter()
    .map(|s| {
        (
            s.replace('_', " "),
            num(&vo, &["times", &format!("{s}_ms")]) / frames,
        )
    })
    .collect();
    let mesh = args.mesh.as_deref().map(read_ply).transpose()?;
    let data = ReportData {
        title: format!(
            "omnislam: {} frame sets of {}",
            dataset.len(),
            args.data.display()
        ),
        data_path: args.data.display().to_string(),
        settings: vec![
            (
                "odometry depth".into(),
                vo["depth"].as_str().unwrap_or("?").into(),
            ),
            ("features per camera".into(), vo["features"].to_string()),
            (
                "mesh".into(),
                args.mesh
                    .as_ref()
                    .map_or("none".into(), |m| m.display().to_string()),
            ),
        ],
        trajectory,
        ground_truth,
        depth_previews,
        mesh,
        metrics,
        stages,
        notes: vec![
            "assembled from the subcommands' outputs by examples/report_from_outputs.rs".into(),
        ],
        ..ReportData::default()
    };
    let start = Instant::now();
    write_report(&args.out, &data)?;
    eprintln!(
        "wrote {} ({} bytes) in {:.0} ms",
        args.out.display(),
        std::fs::metadata(&args.out)?.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}
