//! A pose kept in a caller's scratch of reals, as local BA's step backup
//! and the extrinsics refinement's free poses keep it: 7 reals, the unit
//! quaternion `x, y, z, w` then the translation; and the renormalisation
//! that keeps repeated updates on the unit sphere.

use crate::math::{Se3, So3};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Reals one pose takes.
pub(crate) const POSE_REALS: usize = 7;

/// Writes `t` into `p[..7]`.
pub(crate) fn write_pose(p: &mut [f64], t: &Se3) {
    p[..4].copy_from_slice(t.rotation.quaternion().coords.as_slice());
    p[4..POSE_REALS].copy_from_slice(t.translation.as_slice());
}

/// The pose [`write_pose`] wrote into `p[..7]` (its quaternion is taken as
/// written: unit).
pub(crate) fn read_pose(p: &[f64]) -> Se3 {
    let q = Quaternion::new(p[3], p[0], p[1], p[2]);
    Se3::new(
        So3::from_quaternion(UnitQuaternion::new_unchecked(q)),
        Vector3::new(p[4], p[5], p[6]),
    )
}

/// `t` with its quaternion renormalised (repeated updates must not drift
/// off the unit sphere).
pub(crate) fn renormalised(t: &Se3) -> Se3 {
    let q = UnitQuaternion::new_normalize(*t.rotation.quaternion().quaternion());
    Se3::new(So3::from_quaternion(q), t.translation)
}
