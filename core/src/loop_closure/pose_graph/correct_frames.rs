//! The correction of every frame's pose through its keyframe after the
//! pose graph moved the keyframes.

use crate::math::Se3;

/// Why a frame correction was refused. Nothing is modified when one is
/// returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FrameCorrectionError {
    /// The keyframe poses before and after optimisation differ in number.
    KeyframeCount {
        /// Keyframe poses before.
        before: usize,
        /// Keyframe poses after.
        after: usize,
    },
    /// The frames' keyframe indices and their poses differ in number.
    FrameCount {
        /// Keyframe indices given.
        keyframe_indices: usize,
        /// Frame poses given.
        frames: usize,
    },
    /// A frame names a keyframe that does not exist.
    KeyframeIndex {
        /// Index of the frame.
        frame: usize,
    },
    /// A keyframe pose (before or after) is not finite.
    NonFiniteKeyframe {
        /// Index of the keyframe.
        keyframe: usize,
    },
    /// A frame pose is not finite.
    NonFiniteFrame {
        /// Index of the frame.
        frame: usize,
    },
}

fn finite(t: &Se3) -> bool {
    t.rotation
        .quaternion()
        .coords
        .iter()
        .chain(t.translation.iter())
        .all(|v| v.is_finite())
}

/// Moves every frame rigidly with its keyframe: frame `i`, attached to
/// keyframe `k = frame_keyframe[i]`, becomes
/// `T_world_frame ← T_world_kf_new[k] · T_world_kf_old[k]⁻¹ · T_world_frame`,
/// so its pose relative to its keyframe (`T_kf_frame`, what the odometry
/// measured) is kept and the keyframe's correction is carried over.
///
/// `T_world_kf_old` are the keyframe poses the frames were estimated
/// against (before the pose graph), `T_world_kf_new` the optimised ones;
/// `T_world_frame` is corrected in place. On an error nothing is modified.
pub fn correct_frames(
    T_world_kf_old: &[Se3],
    T_world_kf_new: &[Se3],
    frame_keyframe: &[usize],
    T_world_frame: &mut [Se3],
) -> Result<(), FrameCorrectionError> {
    if T_world_kf_old.len() != T_world_kf_new.len() {
        return Err(FrameCorrectionError::KeyframeCount {
            before: T_world_kf_old.len(),
            after: T_world_kf_new.len(),
        });
    }
    if frame_keyframe.len() != T_world_frame.len() {
        return Err(FrameCorrectionError::FrameCount {
            keyframe_indices: frame_keyframe.len(),
            frames: T_world_frame.len(),
        });
    }
    for (keyframe, (old, new)) in T_world_kf_old.iter().zip(T_world_kf_new).enumerate() {
        if !finite(old) || !finite(new) {
            return Err(FrameCorrectionError::NonFiniteKeyframe { keyframe });
        }
    }
    for (frame, (&k, t)) in frame_keyframe.iter().zip(T_world_frame.iter()).enumerate() {
        if k >= T_world_kf_old.len() {
            return Err(FrameCorrectionError::KeyframeIndex { frame });
        }
        if !finite(t) {
            return Err(FrameCorrectionError::NonFiniteFrame { frame });
        }
    }
    for (&k, t) in frame_keyframe.iter().zip(T_world_frame.iter_mut()) {
        let T_kf_frame = T_world_kf_old[k].inverse().compose(t);
        *t = T_world_kf_new[k].compose(&T_kf_frame);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;
    use nalgebra::Vector6;

    fn random_pose(rng: &mut Rng) -> Se3 {
        let mut xi = Vector6::zeros();
        for i in 0..3 {
            xi[i] = rng.uniform(-5.0, 5.0);
            xi[i + 3] = rng.uniform(-1.5, 1.5);
        }
        Se3::exp(&xi)
    }

    #[test]
    fn frames_keep_their_pose_relative_to_the_corrected_keyframe() {
        let mut rng = Rng::new(21);
        let old: [Se3; 3] = core::array::from_fn(|_| random_pose(&mut rng));
        let new: [Se3; 3] = core::array::from_fn(|_| random_pose(&mut rng));
        // Ground truth: each frame at a known offset from its keyframe.
        let keyframe_of = [0usize, 0, 1, 2, 2, 1];
        let T_kf_frame: [Se3; 6] = core::array::from_fn(|_| random_pose(&mut rng));
        let mut frames: [Se3; 6] = core::array::from_fn(|i| old[keyframe_of[i]] * T_kf_frame[i]);
        correct_frames(&old, &new, &keyframe_of, &mut frames).unwrap();
        for i in 0..6 {
            let want = new[keyframe_of[i]] * T_kf_frame[i];
            assert!(
                (frames[i].matrix() - want.matrix()).abs().max() < 1e-10,
                "frame {i}"
            );
        }
        // A keyframe itself (offset identity) lands on its new pose.
        let mut kf = [old[1]];
        correct_frames(&old, &new, &[1], &mut kf).unwrap();
        assert!((kf[0].matrix() - new[1].matrix()).abs().max() < 1e-12);
    }

    #[test]
    fn bad_input_is_refused_and_nothing_moves() {
        let mut rng = Rng::new(2);
        let old = [random_pose(&mut rng), random_pose(&mut rng)];
        let new = [random_pose(&mut rng), random_pose(&mut rng)];
        let original = [random_pose(&mut rng), random_pose(&mut rng)];
        let mut frames = original;
        assert_eq!(
            correct_frames(&old, &new[..1], &[0, 1], &mut frames),
            Err(FrameCorrectionError::KeyframeCount {
                before: 2,
                after: 1
            })
        );
        assert_eq!(
            correct_frames(&old, &new, &[0], &mut frames),
            Err(FrameCorrectionError::FrameCount {
                keyframe_indices: 1,
                frames: 2
            })
        );
        assert_eq!(
            correct_frames(&old, &new, &[0, 2], &mut frames),
            Err(FrameCorrectionError::KeyframeIndex { frame: 1 })
        );
        let mut bad_new = new;
        bad_new[1].translation.y = f64::NAN;
        assert_eq!(
            correct_frames(&old, &bad_new, &[0, 1], &mut frames),
            Err(FrameCorrectionError::NonFiniteKeyframe { keyframe: 1 })
        );
        let mut bad_frames = frames;
        bad_frames[1].translation.x = f64::INFINITY;
        assert_eq!(
            correct_frames(&old, &new, &[0, 1], &mut bad_frames),
            Err(FrameCorrectionError::NonFiniteFrame { frame: 1 })
        );
        assert_eq!(frames, original);
        assert_eq!(bad_frames[0], original[0]);
    }
}
