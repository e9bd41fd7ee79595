//! Trajectory evaluation: an estimated trajectory against ground truth, with
//! the definitions of the `evo` tool (Grupp, `evo_ape` / `evo_rpe`).
//!
//! The steps, one file each:
//!
//! * [`associate`] — pairs of estimate and ground-truth poses whose
//!   timestamps differ by at most `max_dt` (evo's `associate`);
//! * [`align_umeyama`] — the least-squares rigid (SE(3), the default: the
//!   rig is metric) or similarity (Sim(3)) transform of the estimate's
//!   positions onto the ground truth's (Umeyama 1991);
//! * [`ate_errors`] — the absolute trajectory error: translation distance
//!   of each aligned estimate pose from its ground-truth pose (evo's APE,
//!   translation part);
//! * [`segment_pairs`], [`relative_errors`], [`rpe`] — the relative pose
//!   error over segments of a given ground-truth path length (evo's RPE
//!   with `--delta_unit m`), in % and °/m;
//! * [`start_to_end`] — the end-point error, aligned and from the first pose;
//! * [`evaluate`] — all of it for two TUM trajectories, as the serialisable
//!   [`TrajReport`] that `omnislam eval traj` prints.
//!
//! Poses are `T_world_rig` (rig→world, metres), positions their
//! translations. `docs/eval-traj.md` states every definition.

mod associate;
mod ate;
mod endpoint;
mod path;
mod report;
mod rpe;
mod stats;
mod umeyama;

pub use associate::{associate, Association};
pub use ate::ate_errors;
pub use endpoint::{start_to_end, StartToEnd};
pub use path::{accumulated_distances, path_length};
pub use report::{
    evaluate, AlignmentReport, AssociationReport, AteReport, EvalOptions, TrajReport,
};
pub use rpe::{relative_errors, rpe, segment_pairs, RelativeError, Rpe, RpePairs};
pub use stats::ErrorStats;
pub use umeyama::{align_umeyama, Alignment, Degeneracy};

/// The minimum number of matched poses the alignment accepts (Umeyama's
/// rotation needs three points in general position; fewer is refused even
/// where a degenerate configuration could be handled).
pub const MIN_MATCHED_POSES: usize = 3;

/// Why a trajectory evaluation cannot be done.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A trajectory has no poses.
    #[error("the {trajectory} has no poses")]
    Empty {
        /// `"estimate"` or `"ground truth"`.
        trajectory: &'static str,
    },
    /// A timestamp, translation or quaternion is NaN or infinite.
    #[error("pose {index} of the {trajectory} is not finite")]
    NonFinite {
        /// `"estimate"` or `"ground truth"`.
        trajectory: &'static str,
        /// 0-based index of the pose in its trajectory.
        index: usize,
    },
    /// The timestamps do not strictly increase (association and path
    /// length need the poses in time order).
    #[error(
        "the timestamps of the {trajectory} must increase: pose {index} at {t} s follows {previous} s"
    )]
    NotIncreasing {
        /// `"estimate"` or `"ground truth"`.
        trajectory: &'static str,
        /// 0-based index of the offending pose.
        index: usize,
        /// The timestamp before it, seconds.
        previous: f64,
        /// Its timestamp, seconds.
        t: f64,
    },
    /// No estimate pose has a ground-truth pose within `max_dt`.
    #[error(
        "no common timestamps: the estimate spans [{est_first}, {est_last}] s (after a time offset of {t_offset} s), the ground truth [{gt_first}, {gt_last}] s, and no pair is within the maximum time difference of {max_dt} s"
    )]
    NoCommonTimestamps {
        /// The estimate's first timestamp plus the offset, seconds.
        est_first: f64,
        /// The estimate's last timestamp plus the offset, seconds.
        est_last: f64,
        /// The ground truth's first timestamp, seconds.
        gt_first: f64,
        /// The ground truth's last timestamp, seconds.
        gt_last: f64,
        /// The offset added to the estimate's timestamps, seconds.
        t_offset: f64,
        /// The association's maximum time difference, seconds.
        max_dt: f64,
    },
    /// Fewer poses matched than the alignment needs.
    #[error(
        "only {matched} poses matched the ground truth; the alignment needs at least {needed}"
    )]
    TooFewMatches {
        /// Poses matched.
        matched: usize,
        /// [`MIN_MATCHED_POSES`].
        needed: usize,
    },
    /// The Sim(3) scale has no solution: the estimate or the ground truth
    /// does not move.
    #[error(
        "the Sim(3) scale is undetermined: the {trajectory}'s matched positions are all one point"
    )]
    ScaleUndetermined {
        /// `"estimate"` or `"ground truth"`.
        trajectory: &'static str,
    },
    /// An option is out of its range.
    #[error("{name} = {value}: {why}")]
    InvalidParameter {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        why: &'static str,
    },
}

#[cfg(test)]
mod tests;
