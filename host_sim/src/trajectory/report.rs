//! The whole evaluation of an estimate against its ground truth, as the
//! JSON result `omnislam eval traj` prints.

use super::associate::associate;
use super::ate::ate_errors;
use super::endpoint::{start_to_end, StartToEnd};
use super::path::path_length;
use super::rpe::{rpe, Rpe, RpePairs};
use super::stats::ErrorStats;
use super::umeyama::{align_umeyama, Degeneracy};
use super::{TrajectoryError, MIN_MATCHED_POSES};
use crate::io::TumPose;
use omnislam_core::math::Se3;

/// The options of [`evaluate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalOptions {
    /// The largest timestamp difference of a matched pair, seconds (evo's
    /// `--t_max_diff`, default 0.01).
    pub max_dt: f64,
    /// Added to the estimate's timestamps before matching, seconds (evo's
    /// `--t_offset`, default 0).
    pub t_offset: f64,
    /// The RPE segment length, metres of ground-truth path (default 10).
    pub segment_m: f64,
    /// Which pose pairs the RPE compares (default [`RpePairs::Every`]).
    pub rpe_pairs: RpePairs,
    /// Align with a scale, Sim(3) (evo's `--correct_scale`), for an
    /// estimate without metric scale; default false: SE(3), the rig is
    /// metric.
    pub with_scale: bool,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            max_dt: 0.01,
            t_offset: 0.0,
            segment_m: 10.0,
            rpe_pairs: RpePairs::Every,
            with_scale: false,
        }
    }
}

/// How the poses were matched.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AssociationReport {
    /// [`EvalOptions::max_dt`], seconds.
    pub max_dt_s: f64,
    /// [`EvalOptions::t_offset`], seconds.
    pub t_offset_s: f64,
    /// The largest time difference of a matched pair, seconds.
    pub max_matched_dt_s: f64,
    /// Pairs of matched poses.
    pub poses_matched: usize,
    /// Estimate poses without a ground-truth pose.
    pub est_unmatched: usize,
    /// Ground-truth poses without an estimate pose.
    pub gt_unmatched: usize,
}

/// The alignment found (estimate world → ground-truth world).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AlignmentReport {
    /// `"se3"` or `"sim3"`.
    pub kind: &'static str,
    /// Whether the rotation was unique (see [`Degeneracy`]).
    pub degeneracy: Degeneracy,
    /// The scale (1 for SE(3)).
    pub scale: f64,
    /// The angle of its rotation, degrees.
    pub rotation_deg: f64,
    /// Its translation, metres.
    pub translation_m: [f64; 3],
}

/// The absolute trajectory error.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AteReport {
    /// The translation errors after the alignment, metres.
    pub translation_m: ErrorStats,
    /// `100 · rmse / gt_path_length_m`, % (`None` for a path of length 0).
    pub rmse_percent_of_path: Option<f64>,
}

/// Everything `omnislam eval traj` reports (see `docs/eval-traj.md`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrajReport {
    /// How the poses were matched.
    pub association: AssociationReport,
    /// The length of the matched ground-truth poses' path, metres.
    pub gt_path_length_m: f64,
    /// The alignment of the estimate onto the ground truth.
    pub alignment: AlignmentReport,
    /// The absolute trajectory error after the alignment.
    pub ate: AteReport,
    /// The relative pose error per segment length.
    pub rpe: Rpe,
    /// The end-point errors.
    pub start_to_end: StartToEnd,
}

/// Whether every number of the pose is finite.
fn is_finite(p: &TumPose) -> bool {
    let q = p.T_world_rig.rotation.quaternion();
    p.t.is_finite()
        && p.T_world_rig.translation.iter().all(|v| v.is_finite())
        && q.coords.iter().all(|v| v.is_finite())
}

/// Checks a trajectory is non-empty, finite and in strictly increasing time.
fn check(poses: &[TumPose], trajectory: &'static str) -> Result<(), TrajectoryError> {
    if poses.is_empty() {
        return Err(TrajectoryError::Empty { trajectory });
    }
    for (index, p) in poses.iter().enumerate() {
        if !is_finite(p) {
            return Err(TrajectoryError::NonFinite { trajectory, index });
        }
        if index > 0 && !(p.t > poses[index - 1].t) {
            return Err(TrajectoryError::NotIncreasing {
                trajectory,
                index,
                previous: poses[index - 1].t,
                t: p.t,
            });
        }
    }
    Ok(())
}

/// Checks an option is finite and in range.
fn check_option(
    name: &'static str,
    value: f64,
    ok: bool,
    why: &'static str,
) -> Result<(), TrajectoryError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(TrajectoryError::InvalidParameter { name, value, why })
    }
}

/// Evaluates the estimate `est` against the ground truth `gt` (both
/// `T_world_rig`, timestamps strictly increasing): matches them by time,
/// aligns the estimate (SE(3), or Sim(3) with
/// [`EvalOptions::with_scale`]), and measures the ATE, the RPE over
/// [`EvalOptions::segment_m`] of path and the end-point errors.
///
/// Errors: an empty, non-finite or unordered trajectory, an option out of
/// range, no pair within `max_dt`, fewer than [`MIN_MATCHED_POSES`] pairs,
/// an undetermined Sim(3) scale ([`TrajectoryError`]).
pub fn evaluate(
    est: &[TumPose],
    gt: &[TumPose],
    opts: &EvalOptions,
) -> Result<TrajReport, TrajectoryError> {
    check_option("max_dt", opts.max_dt, opts.max_dt >= 0.0, "must be >= 0 s")?;
    check_option("t_offset", opts.t_offset, true, "must be finite")?;
    check_option(
        "segment",
        opts.segment_m,
        opts.segment_m > 0.0,
        "must be > 0 m",
    )?;
    check(est, "estimate")?;
    check(gt, "ground truth")?;

    let est_t: Vec<f64> = est.iter().map(|p| p.t).collect();
    let gt_t: Vec<f64> = gt.iter().map(|p| p.t).collect();
    let assoc = associate(&est_t, &gt_t, opts.max_dt, opts.t_offset);
    let matched = assoc.pairs.len();
    if matched == 0 {
        return Err(TrajectoryError::NoCommonTimestamps {
            est_first: est_t[0] + opts.t_offset,
            est_last: est_t[est_t.len() - 1] + opts.t_offset,
            gt_first: gt_t[0],
            gt_last: gt_t[gt_t.len() - 1],
            t_offset: opts.t_offset,
            max_dt: opts.max_dt,
        });
    }
    if matched < MIN_MATCHED_POSES {
        return Err(TrajectoryError::TooFewMatches {
            matched,
            needed: MIN_MATCHED_POSES,
        });
    }
    let est_m: Vec<Se3> = assoc.pairs.iter().map(|p| est[p.0].T_world_rig).collect();
    let gt_m: Vec<Se3> = assoc.pairs.iter().map(|p| gt[p.1].T_world_rig).collect();
    let est_pos: Vec<_> = est_m.iter().map(|p| p.translation).collect();
    let gt_pos: Vec<_> = gt_m.iter().map(|p| p.translation).collect();

    let alignment = align_umeyama(&est_pos, &gt_pos, opts.with_scale)?;
    let aligned: Vec<Se3> = est_m.iter().map(|p| alignment.apply_pose(p)).collect();
    let aligned_pos: Vec<_> = aligned.iter().map(|p| p.translation).collect();
    let gt_path_length_m = path_length(&gt_pos);

    let errors = ate_errors(&aligned_pos, &gt_pos);
    let translation_m = ErrorStats::of(&errors).ok_or(TrajectoryError::TooFewMatches {
        matched,
        needed: MIN_MATCHED_POSES,
    })?;
    let percent = |v: f64| (gt_path_length_m > 0.0).then(|| 100.0 * v / gt_path_length_m);
    let ate = AteReport {
        translation_m,
        rmse_percent_of_path: percent(translation_m.rmse),
    };
    // The RPE is invariant to the rigid part; the aligned poses carry the
    // Sim(3) scale where there is one.
    let rpe = rpe(&aligned, &gt_m, opts.segment_m, opts.rpe_pairs);
    let start_to_end = start_to_end(&est_m, &aligned, &gt_m, gt_path_length_m).ok_or(
        TrajectoryError::TooFewMatches {
            matched,
            needed: MIN_MATCHED_POSES,
        },
    )?;
    let t = alignment.T_gt_est.translation;
    Ok(TrajReport {
        association: AssociationReport {
            max_dt_s: opts.max_dt,
            t_offset_s: opts.t_offset,
            max_matched_dt_s: assoc.max_abs_dt,
            poses_matched: matched,
            est_unmatched: est.len() - matched,
            gt_unmatched: gt.len() - matched,
        },
        gt_path_length_m,
        alignment: AlignmentReport {
            kind: if opts.with_scale { "sim3" } else { "se3" },
            degeneracy: alignment.degeneracy,
            scale: alignment.scale,
            rotation_deg: alignment.T_gt_est.rotation.angle().to_degrees(),
            translation_m: [t.x, t.y, t.z],
        },
        ate,
        rpe,
        start_to_end,
    })
}
