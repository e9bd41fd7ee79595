//! `OUT/report.html` of a run: the report module's page filled from what
//! the run computed (its trajectory and states, a few depth maps beside
//! their images, the mesh, the metrics, the time per stage).

use super::{number, RunJob, RunSummary};
use crate::dataset::Dataset;
use crate::io::depth_output::colour_path;
use crate::io::TumPose;
use crate::map::Mesh;
use crate::report::tracking_state_from_name;
use crate::report::{
    write_report, DepthImage, DepthPreview, MeshView, MetricRow, MetricSection, ReportData,
    ReportPose, TrackingState,
};
use serde_json::Value;

/// The metric tables of `metrics.json` (a metric that could not be
/// computed shows its reason).
fn metric_sections(m: &Value, thresholds: &[f64]) -> Vec<MetricSection> {
    let row = |name: &str, path: &[&str], unit: &str, section: &str| -> MetricRow {
        match number(m, path) {
            Some(x) => MetricRow::number(name, x, unit),
            None => MetricRow::text(
                name,
                m[section]["error"].as_str().unwrap_or("not computed"),
                "",
            ),
        }
    };
    let depth = MetricSection {
        title: "Depth (E = 100/N·|n − n*|, over the depth maps written)".into(),
        rows: vec![
            row("mean E", &["depth", "metrics", "mean_e"], "%", "depth"),
            row("RMS E", &["depth", "metrics", "rms_e"], "%", "depth"),
            row(
                "rays with E > 3 %",
                &["depth", "metrics", "share_e_gt_3"],
                "%",
                "depth",
            ),
            row("frames", &["depth", "metrics", "frames"], "", "depth"),
        ],
    };
    let t = "trajectory";
    let trajectory = MetricSection {
        title: "Trajectory (SE(3)-aligned)".into(),
        rows: vec![
            row("ATE RMS", &[t, "ate", "translation_m", "rmse"], "m", t),
            row("ATE / path", &[t, "ate", "rmse_percent_of_path"], "%", t),
            row("path length", &[t, "gt_path_length_m"], "m", t),
            row(
                "end drift (origin-aligned)",
                &[t, "start_to_end", "origin_aligned_m"],
                "m",
                t,
            ),
        ],
    };
    let scores = m["map"]["scores"].as_array().cloned().unwrap_or_default();
    let mut map_rows = Vec::new();
    for &th in thresholds {
        let s = scores.iter().find(|s| s["threshold"].as_f64() == Some(th));
        for key in ["completeness", "accuracy"] {
            map_rows.push(match s.and_then(|s| s[key].as_f64()) {
                Some(x) => MetricRow::number(format!("{key} at {th} m"), x, ""),
                None => MetricRow::text(
                    format!("{key} at {th} m"),
                    m["map"]["error"].as_str().unwrap_or("not computed"),
                    "",
                ),
            });
        }
    }
    let map = MetricSection {
        title: "Map against the map of the true depth at the true poses".into(),
        rows: map_rows,
    };
    let mut sections = vec![depth, trajectory, map];
    if m.get("trajectory_closed").is_some() {
        let t = "trajectory_closed";
        sections.push(MetricSection {
            title: "Trajectory after loop closing (SE(3)-aligned)".into(),
            rows: vec![
                row("ATE RMS", &[t, "ate", "translation_m", "rmse"], "m", t),
                row("ATE / path", &[t, "ate", "rmse_percent_of_path"], "%", t),
            ],
        });
    }
    sections
}

/// The loop-closing table: what was searched and every loop accepted.
fn loop_section(summary: &RunSummary) -> Option<MetricSection> {
    let lc = summary.loop_closing.as_ref()?;
    let d = &lc.detection;
    let count = |name: &str, n: usize| MetricRow::text(name, n.to_string(), "");
    let mut rows = vec![
        count("keyframes", lc.keyframes),
        count("queries", d.queries),
        count("candidates checked", d.checked),
        count("loops accepted", d.loops.len()),
    ];
    for l in &d.loops {
        rows.push(MetricRow::text(
            format!("frame set {} ↔ {}", l.query_frame, l.candidate_frame),
            format!(
                "shift {}, {} inliers, score {:.3}",
                l.shift, l.inliers, l.score
            ),
            "",
        ));
    }
    Some(MetricSection {
        title: "Loop closing".into(),
        rows,
    })
}

/// Writes `job.out/report.html` for the run `summary` of `ds`.
pub fn write_run_report(
    job: &RunJob,
    ds: &Dataset,
    summary: &RunSummary,
    trajectory: &[TumPose],
    gt: Option<&[TumPose]>,
    mesh: Mesh,
) -> anyhow::Result<()> {
    let trajectory = trajectory
        .iter()
        .zip(&summary.per_frame)
        .map(|(p, f)| ReportPose {
            t: p.t,
            position: p.T_world_rig.translation.into(),
            keyframe: f.keyframe,
            state: tracking_state_from_name(f.state).unwrap_or(TrackingState::Initializing),
        })
        .collect();
    // A few depth maps, evenly spread over those written.
    let with_depth: Vec<usize> = (0..summary.per_frame.len())
        .filter(|&i| summary.per_frame[i].depth)
        .collect();
    let shown = job.previews.min(with_depth.len());
    let mut depth_previews = Vec::with_capacity(shown);
    for k in 0..shown {
        let index = with_depth[k * with_depth.len() / shown];
        let line = &summary.per_frame[index];
        let png = std::fs::read(colour_path(&job.out.join("depth"), line.frame))?;
        depth_previews.push(DepthPreview {
            frame: line.frame,
            images: ds.load_frame_set(index)?,
            depth: DepthImage::Png(png),
            caption: format!(
                "frame {} ({}{})",
                line.frame,
                line.state,
                if line.keyframe { ", keyframe" } else { "" }
            ),
        });
    }
    let b = &summary.beside;
    let stages = summary
        .stages_ms
        .rows()
        .into_iter()
        .map(|(n, v)| (n.to_string(), v))
        .collect();
    let data = ReportData {
        title: format!("omnislam run: {}", job.data.display()),
        data_path: job.data.display().to_string(),
        settings: vec![
            ("backend".into(), summary.backend.clone()),
            ("depth".into(), job.schedule_name()),
            ("voxel".into(), format!("{} m", job.voxel)),
            ("ORB features per camera".into(), job.features.to_string()),
            ("seed".into(), job.seed.to_string()),
            (
                "frame sets".into(),
                format!(
                    "{} of {}{}",
                    summary.frames,
                    summary.frames_total,
                    if summary.interrupted { " (interrupted)" } else { "" }
                ),
            ),
        ],
        trajectory,
        ground_truth: gt.map(|g| {
            g.iter()
                .take(summary.frames)
                .map(|p| p.T_world_rig.translation.into())
                .collect()
        }),
        closed_trajectory: summary.loop_closing.as_ref().map(|lc| {
            lc.trajectory
                .iter()
                .map(|p| p.T_world_rig.translation.into())
                .collect()
        }),
        loops: summary.loop_closing.as_ref().map_or_else(Vec::new, |lc| {
            lc.detection
                .loops
                .iter()
                .map(|l| [l.query_frame, l.candidate_frame])
                .collect()
        }),
        depth_previews,
        mesh: Some(mesh),
        mesh_view: MeshView::default(),
        metrics: summary
            .metrics
            .as_ref()
            .map_or_else(Vec::new, |m| metric_sections(m, &job.thresholds))
            .into_iter()
            .chain(loop_section(summary))
            .collect(),
        stages,
        notes: vec![
            format!(
                "{:.2} frame sets per second; {} depth maps at {:.0} ms each beside the odometry ({:.0} % of it hidden), {} fused at {:.0} ms each",
                summary.frames_per_second,
                b.depth_maps,
                b.depth_ms_per_map,
                100.0 * b.depth_overlap,
                b.fused,
                b.integration_ms_per_map
            ),
            format!(
                "mesh: {} vertices, {} triangles (meshing {:.0} ms)",
                summary.mesh_vertices, summary.mesh_triangles, summary.meshing_ms
            ),
        ],
    };
    write_report(&job.out.join("report.html"), &data)
}
