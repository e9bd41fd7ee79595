//! The caller's scratch slices, cut into the named arrays of the solver.

use super::problem::{
    scratch_len, LocalBaError, CAMERA_REALS, KEYFRAME_REALS, LANDMARK_REALS, OBS_REALS, PAIR_REALS,
};

/// Value of [`Workspace::kf_free`] for a keyframe that is not optimised.
pub(crate) const NOT_FREE: usize = usize::MAX;

/// [`Workspace::lm_state`]: fixed by the caller.
pub(crate) const LM_FIXED: usize = 0;
/// [`Workspace::lm_state`]: optimised.
pub(crate) const LM_FREE: usize = 1;
/// [`Workspace::lm_state`]: left fixed by the solver (too few observations
/// or too little parallax).
pub(crate) const LM_LEFT_FIXED: usize = 2;

/// Named views into the scratch. Per-observation arrays are indexed by the
/// observation's position in [`Workspace::order`]; per-landmark and
/// per-keyframe arrays by the landmark and keyframe index.
pub(crate) struct Workspace<'s> {
    /// `w·J_poseᵀ·J_landmark` (6 × 3, column-major), summed over the
    /// observations of one keyframe in one landmark's list and stored at the
    /// first of them.
    pub obs_w: &'s mut [f64],
    /// Tangent basis (2 × 3, column-major) of each active observation's
    /// bearing.
    pub obs_basis: &'s mut [f64],
    /// `V = Σ w·J_landmarkᵀ·J_landmark` (3 × 3) per landmark.
    pub lm_v: &'s mut [f64],
    /// Landmark gradient `Σ w·J_landmarkᵀ·r`.
    pub lm_g: &'s mut [f64],
    /// `(V + λ·D)⁻¹` of the last reduced system.
    pub lm_vinv: &'s mut [f64],
    /// Landmark step.
    pub lm_step: &'s mut [f64],
    /// Landmark position before the step.
    pub lm_backup: &'s mut [f64],
    /// `U = Σ w·J_poseᵀ·J_pose` (6 × 6) per keyframe.
    pub kf_u: &'s mut [f64],
    /// Pose gradient `Σ w·J_poseᵀ·r`.
    pub kf_b: &'s mut [f64],
    /// Pose step `[υ; ω]`.
    pub kf_step: &'s mut [f64],
    /// Pose before the step: quaternion `(i, j, k, w)`, translation.
    pub kf_backup: &'s mut [f64],
    /// `T_cam_world` of every (keyframe, camera) pair, at the current state.
    pub pairs: &'s mut [f64],
    /// `T_rig_cam` of every camera.
    pub cameras: &'s mut [f64],
    /// The reduced camera system, `6·K_free` square, row-major.
    pub reduced: &'s mut [f64],
    /// Its right-hand side, then its solution.
    pub rhs: &'s mut [f64],
    /// Active observations, grouped by landmark.
    pub order: &'s mut [usize],
    /// Free position of each active observation's keyframe, or [`NOT_FREE`]
    /// when the keyframe is fixed or the observation is not the first of its
    /// keyframe in its landmark's list (its `W` block is summed into that
    /// first one's).
    pub obs_free: &'s mut [usize],
    /// Landmark `j`'s observations are `order[lm_start[j]..lm_start[j + 1]]`.
    pub lm_start: &'s mut [usize],
    /// `LM_FIXED`, `LM_FREE` or `LM_LEFT_FIXED` per landmark.
    pub lm_state: &'s mut [usize],
    /// Position of a keyframe among the free ones, or [`NOT_FREE`].
    pub kf_free: &'s mut [usize],
}

fn take<'s, T>(rest: &mut &'s mut [T], n: usize) -> &'s mut [T] {
    let (head, tail) = core::mem::take(rest).split_at_mut(n);
    *rest = tail;
    head
}

impl<'s> Workspace<'s> {
    /// Cuts the scratch for the given problem size; errors when a slice is
    /// shorter than [`scratch_len`] says.
    pub fn new(
        reals: &'s mut [f64],
        indices: &'s mut [usize],
        keyframes: usize,
        cameras: usize,
        landmarks: usize,
        observations: usize,
    ) -> Result<Self, LocalBaError> {
        let need = scratch_len(keyframes, cameras, landmarks, observations);
        if reals.len() < need.reals {
            return Err(LocalBaError::RealScratchTooShort {
                needed: need.reals,
                got: reals.len(),
            });
        }
        if indices.len() < need.indices {
            return Err(LocalBaError::IndexScratchTooShort {
                needed: need.indices,
                got: indices.len(),
            });
        }
        let n = 6 * keyframes;
        let mut r = reals;
        let mut i = indices;
        Ok(Self {
            obs_w: take(&mut r, 18 * observations),
            obs_basis: take(&mut r, (OBS_REALS - 18) * observations),
            lm_v: take(&mut r, 9 * landmarks),
            lm_g: take(&mut r, 3 * landmarks),
            lm_vinv: take(&mut r, 9 * landmarks),
            lm_step: take(&mut r, 3 * landmarks),
            lm_backup: take(&mut r, (LANDMARK_REALS - 24) * landmarks),
            kf_u: take(&mut r, 36 * keyframes),
            kf_b: take(&mut r, 6 * keyframes),
            kf_step: take(&mut r, 6 * keyframes),
            kf_backup: take(&mut r, (KEYFRAME_REALS - 48) * keyframes),
            pairs: take(&mut r, PAIR_REALS * keyframes * cameras),
            cameras: take(&mut r, CAMERA_REALS * cameras),
            reduced: take(&mut r, n * n),
            rhs: take(&mut r, n),
            order: take(&mut i, observations),
            obs_free: take(&mut i, observations),
            lm_start: take(&mut i, landmarks + 1),
            lm_state: take(&mut i, landmarks),
            kf_free: take(&mut i, keyframes),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arrays_fill_exactly_the_advertised_lengths() {
        let (k, c, m, o) = (3, 4, 5, 7);
        let need = scratch_len(k, c, m, o);
        let mut reals = [0.0; 2048];
        let mut idx = [0usize; 64];
        let ws = Workspace::new(
            &mut reals[..need.reals],
            &mut idx[..need.indices],
            k,
            c,
            m,
            o,
        )
        .unwrap();
        let used = ws.obs_w.len()
            + ws.obs_basis.len()
            + ws.lm_v.len()
            + ws.lm_g.len()
            + ws.lm_vinv.len()
            + ws.lm_step.len()
            + ws.lm_backup.len()
            + ws.kf_u.len()
            + ws.kf_b.len()
            + ws.kf_step.len()
            + ws.kf_backup.len()
            + ws.pairs.len()
            + ws.cameras.len()
            + ws.reduced.len()
            + ws.rhs.len();
        assert_eq!(used, need.reals);
        assert_eq!(ws.lm_backup.len(), 3 * m);
        assert_eq!(ws.kf_backup.len(), 7 * k);
        let iused = ws.order.len()
            + ws.obs_free.len()
            + ws.lm_start.len()
            + ws.lm_state.len()
            + ws.kf_free.len();
        assert_eq!(iused, need.indices);
        // Sizes past usize::MAX saturate: a short-scratch error, not a panic.
        let huge = scratch_len(usize::MAX / 2, 4, 1, 1);
        assert_eq!(huge.reals, usize::MAX);
        assert!(matches!(
            Workspace::new(&mut reals, &mut idx, usize::MAX / 2, 4, 1, 1),
            Err(LocalBaError::RealScratchTooShort { .. })
        ));
        assert_eq!(
            Workspace::new(&mut reals[..need.reals - 1], &mut idx, k, c, m, o).err(),
            Some(LocalBaError::RealScratchTooShort {
                needed: need.reals,
                got: need.reals - 1
            })
        );
        assert_eq!(
            Workspace::new(&mut reals, &mut idx[..need.indices - 1], k, c, m, o).err(),
            Some(LocalBaError::IndexScratchTooShort {
                needed: need.indices,
                got: need.indices - 1
            })
        );
    }
}
