//! The least-squares alignment of the estimate's positions onto the ground
//! truth's (Umeyama 1991, as evo's `geometry.umeyama_alignment`).
//!
//! Umeyama's problem: find `c, R, t` minimising `Σ |y_i − (c R x_i + t)|²`
//! (`x` the estimate, `y` the ground truth; `c = 1` for SE(3)). Its
//! rotation maximises `tr(Rᵀ C)`, `C = Σ (y_i − ȳ)(x_i − x̄)ᵀ`; here it is
//! found with Horn's quaternion form of that maximum (the eigenvector of the
//! largest eigenvalue of a symmetric 4×4 matrix), which is the same optimum
//! and needs no reflection fix. The scale is Umeyama's,
//! `c = tr(Rᵀ C) / Σ |x_i − x̄|²`, and `t = ȳ − c R x̄`.
//!
//! Where the optimum is not unique, evo refuses ("degenerate covariance
//! rank"); here, for positions on one line ([`Degeneracy::Collinear`]) the
//! rotation is the smallest one that turns the estimate's line onto the
//! ground truth's (any turn about that line is equally good and leaves every
//! position error unchanged), and for positions that are all one point
//! ([`Degeneracy::Static`]) it is the identity. The position errors, hence
//! the ATE, are the minimum in every case.

use super::{TrajectoryError, MIN_MATCHED_POSES};
use nalgebra::{Matrix4, SymmetricEigen, UnitQuaternion};
use omnislam_core::math::{Matrix3, Se3, So3, Vector3};

/// The shape of the matched positions, as far as the alignment is
/// concerned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Degeneracy {
    /// Both trajectories span a plane or a volume: a unique rotation.
    None,
    /// The estimate's or the ground truth's positions lie on one line
    /// (spread across it below 1e-6 of the spread along it).
    Collinear,
    /// The estimate's or the ground truth's positions are all one point.
    Static,
}

/// The alignment `p ↦ R (c p) + t` of the estimate onto the ground truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    /// The rigid part: estimate world → ground-truth world.
    pub T_gt_est: Se3,
    /// The scale `c` (1 for SE(3)).
    pub scale: f64,
    /// Whether the rotation was unique.
    pub degeneracy: Degeneracy,
}

impl Alignment {
    /// Maps an estimate position into the ground-truth world: `R (c p) + t`.
    pub fn apply_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.T_gt_est.transform_point(&(p * self.scale))
    }

    /// Maps an estimate pose `T_world_rig` into the ground-truth world:
    /// rotation `R R_i`, position `R (c t_i) + t`.
    pub fn apply_pose(&self, T_world_rig: &Se3) -> Se3 {
        Se3::new(
            self.T_gt_est.rotation.compose(&T_world_rig.rotation),
            self.apply_point(&T_world_rig.translation),
        )
    }
}

/// Relative spread (across / along, in squared metres) below which
/// positions count as on one line.
const COLLINEAR: f64 = 1e-12;

/// The mean of `p`.
fn centroid(p: &[Vector3<f64>]) -> Vector3<f64> {
    p.iter().sum::<Vector3<f64>>() / p.len() as f64
}

/// The shape of centred positions `p − mean` (`mean` for the tolerance).
fn shape(p: &[Vector3<f64>], mean: &Vector3<f64>) -> Degeneracy {
    let scatter: Matrix3<f64> = p.iter().map(|q| (q - mean) * (q - mean).transpose()).sum();
    let mut e = SymmetricEigen::new(scatter).eigenvalues;
    e.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    // Spread below a nanometre per point (relative to the coordinates'
    // magnitude) is one point.
    let tol = 1e-9 * (1.0 + mean.norm());
    if e[0] <= tol * tol * p.len() as f64 {
        Degeneracy::Static
    } else if e[1] <= COLLINEAR * e[0] {
        Degeneracy::Collinear
    } else {
        Degeneracy::None
    }
}

/// The rotation maximising `tr(Rᵀ C)` for a full-rank problem (Horn 1987):
/// with `S = Cᵀ` (`S_ab = Σ x_a y_b`), the unit quaternion `(w, x, y, z)`
/// of the largest eigenvalue of Horn's `N(S)`.
fn horn_rotation(c: &Matrix3<f64>) -> UnitQuaternion<f64> {
    let s = c.transpose();
    let (sxx, sxy, sxz) = (s[(0, 0)], s[(0, 1)], s[(0, 2)]);
    let (syx, syy, syz) = (s[(1, 0)], s[(1, 1)], s[(1, 2)]);
    let (szx, szy, szz) = (s[(2, 0)], s[(2, 1)], s[(2, 2)]);
    #[rustfmt::skip]
    let n = Matrix4::new(
        sxx + syy + szz, syz - szy,       szx - sxz,        sxy - syx,
        syz - szy,       sxx - syy - szz, sxy + syx,        szx + sxz,
        szx - sxz,       sxy + syx,       -sxx + syy - szz, syz + szy,
        sxy - syx,       szx + sxz,       syz + szy,        -sxx - syy + szz,
    );
    let eig = SymmetricEigen::new(n);
    let best = eig.eigenvalues.imax();
    let q = eig.eigenvectors.column(best);
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// The smallest rotation taking the unit vector `from` to the unit vector
/// `to` (a half turn about a perpendicular axis when they are opposite).
fn smallest_rotation(from: &Vector3<f64>, to: &Vector3<f64>) -> UnitQuaternion<f64> {
    if let Some(q) = UnitQuaternion::rotation_between(from, to) {
        return q;
    }
    // Opposite: any axis perpendicular to `from`.
    let helper = if from.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let axis = nalgebra::Unit::new_normalize(from.cross(&helper));
    UnitQuaternion::from_axis_angle(&axis, std::f64::consts::PI)
}

/// The rotation maximising `tr(Rᵀ C)` when `C` has rank one, `C = σ u vᵀ`:
/// the smallest one with `R v = u` (identity when `C` vanishes).
fn rank_one_rotation(c: &Matrix3<f64>) -> UnitQuaternion<f64> {
    let ctc = c.transpose() * c;
    let eig = SymmetricEigen::new(ctc);
    let k = eig.eigenvalues.imax();
    let v = eig.eigenvectors.column(k).into_owned();
    let cv = c * v;
    if !(cv.norm() > 0.0) {
        return UnitQuaternion::identity();
    }
    smallest_rotation(&v.normalize(), &cv.normalize())
}

/// Aligns the estimate's positions `est` onto the ground truth's `gt`
/// (same length, pairs by index): SE(3), or Sim(3) when `with_scale`. See
/// the module doc for the method and the degenerate cases.
///
/// Errors: [`TrajectoryError::TooFewMatches`] for fewer than
/// [`MIN_MATCHED_POSES`] pairs (or unequal lengths, counted as the shorter),
/// [`TrajectoryError::ScaleUndetermined`] with `with_scale` when one side
/// does not move.
pub fn align_umeyama(
    est: &[Vector3<f64>],
    gt: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Alignment, TrajectoryError> {
    let n = est.len().min(gt.len());
    if n < MIN_MATCHED_POSES || est.len() != gt.len() {
        return Err(TrajectoryError::TooFewMatches {
            matched: n,
            needed: MIN_MATCHED_POSES,
        });
    }
    let (mx, my) = (centroid(est), centroid(gt));
    let c: Matrix3<f64> = est
        .iter()
        .zip(gt)
        .map(|(x, y)| (y - my) * (x - mx).transpose())
        .sum();
    let (shape_est, shape_gt) = (shape(est, &mx), shape(gt, &my));
    let degeneracy = if shape_est == Degeneracy::Static || shape_gt == Degeneracy::Static {
        Degeneracy::Static
    } else if shape_est == Degeneracy::Collinear || shape_gt == Degeneracy::Collinear {
        Degeneracy::Collinear
    } else {
        Degeneracy::None
    };
    // A quaternion, not a matrix: `So3::from_matrix` re-orthonormalises
    // iteratively from the identity and misses half turns.
    let q = match degeneracy {
        Degeneracy::None => horn_rotation(&c),
        Degeneracy::Collinear => rank_one_rotation(&c),
        Degeneracy::Static => UnitQuaternion::identity(),
    };
    let rotation = So3::from_quaternion(q);
    let r = rotation.matrix();
    let scale = if with_scale {
        for (shape, trajectory) in [(shape_est, "estimate"), (shape_gt, "ground truth")] {
            if shape == Degeneracy::Static {
                return Err(TrajectoryError::ScaleUndetermined { trajectory });
            }
        }
        let spread: f64 = est.iter().map(|x| (x - mx).norm_squared()).sum();
        (r.transpose() * c).trace() / spread
    } else {
        1.0
    };
    let translation = my - rotation.act(&(mx * scale));
    Ok(Alignment {
        T_gt_est: Se3::new(rotation, translation),
        scale,
        degeneracy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnislam_core::math::Vector6;
    use std::f64::consts::PI;

    fn cloud() -> Vec<Vector3<f64>> {
        // A deterministic spread of points in a 20 m box.
        (0..40)
            .map(|i| {
                let f = i as f64;
                Vector3::new(
                    10.0 * (0.7 * f).sin(),
                    8.0 * (1.3 * f + 0.4).cos(),
                    3.0 * (0.37 * f).sin(),
                )
            })
            .collect()
    }

    fn transforms() -> Vec<Se3> {
        [
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, -2.0, 3.0, 0.3, -0.2, 0.9],
            [-5.0, 0.5, 2.0, 2.0, 1.0, -0.5],
            // Half turns and nearly.
            [0.0, 1.0, 0.0, 0.0, 0.0, PI - 1e-3],
            [0.0, 1.0, 0.0, PI - 1e-6, 0.0, 0.0],
            [2.0, 0.0, 1.0, 0.0, PI, 0.0],
        ]
        .iter()
        .map(|x| Se3::exp(&Vector6::from_row_slice(x)))
        .collect()
    }

    #[test]
    fn recovers_a_rigid_transform_exactly() {
        let gt = cloud();
        for T_gt_est in transforms() {
            let T_est_gt = T_gt_est.inverse();
            let est: Vec<_> = gt.iter().map(|p| T_est_gt.transform_point(p)).collect();
            let a = align_umeyama(&est, &gt, false).unwrap();
            assert_eq!(a.degeneracy, Degeneracy::None);
            assert_eq!(a.scale, 1.0);
            for (x, y) in est.iter().zip(&gt) {
                assert!((a.apply_point(x) - y).norm() < 1e-9);
            }
            let d = (a.T_gt_est.inverse() * T_gt_est).log();
            assert!(d.norm() < 1e-9, "{d}");
        }
    }

    #[test]
    fn recovers_a_similarity_with_scale() {
        let gt = cloud();
        let T = transforms()[2];
        // est = (T · gt) / 1.7, so gt = T⁻¹ (1.7 · est).
        let est: Vec<_> = gt.iter().map(|p| T.transform_point(p) / 1.7).collect();
        let a = align_umeyama(&est, &gt, true).unwrap();
        assert!((a.scale - 1.7).abs() < 1e-12, "{}", a.scale);
        for (x, y) in est.iter().zip(&gt) {
            assert!((a.apply_point(x) - y).norm() < 1e-9);
        }
    }

    #[test]
    fn a_reflected_cloud_gets_a_rotation_not_a_mirror() {
        let gt = cloud();
        let est: Vec<_> = gt.iter().map(|p| Vector3::new(p.x, p.y, -p.z)).collect();
        let a = align_umeyama(&est, &gt, false).unwrap();
        assert!((a.T_gt_est.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        // No rotation does better than the optimum found: compare with
        // small perturbations of it.
        let cost = |al: &Alignment| -> f64 {
            est.iter()
                .zip(&gt)
                .map(|(x, y)| (al.apply_point(x) - y).norm_squared())
                .sum()
        };
        let best = cost(&a);
        for k in 0..6 {
            let mut xi = Vector6::zeros();
            xi[k] = 1e-3;
            let b = Alignment {
                T_gt_est: Se3::exp(&xi) * a.T_gt_est,
                ..a
            };
            assert!(cost(&b) >= best - 1e-9, "{k}");
        }
    }

    #[test]
    fn collinear_and_static_positions_are_handled() {
        // A straight line, rotated and shifted: SE(3) maps it back exactly,
        // by the smallest rotation.
        let gt: Vec<_> = (0..10).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        let T = transforms()[1];
        let est: Vec<_> = gt.iter().map(|p| T.transform_point(p)).collect();
        let a = align_umeyama(&est, &gt, false).unwrap();
        assert_eq!(a.degeneracy, Degeneracy::Collinear);
        for (x, y) in est.iter().zip(&gt) {
            assert!((a.apply_point(x) - y).norm() < 1e-9);
        }
        // A line reversed: a half turn.
        let rev: Vec<_> = gt.iter().map(|p| Vector3::new(-p.x, 0.0, 0.0)).collect();
        let a = align_umeyama(&rev, &gt, false).unwrap();
        for (x, y) in rev.iter().zip(&gt) {
            assert!((a.apply_point(x) - y).norm() < 1e-9);
        }
        // All estimate positions one point: identity rotation, the
        // centroids meet; Sim(3) refuses.
        let still = vec![Vector3::new(1.0, 2.0, 3.0); 5];
        let a = align_umeyama(&still, &gt[..5], false).unwrap();
        assert_eq!(a.degeneracy, Degeneracy::Static);
        assert!((a.apply_point(&still[0]) - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(
            align_umeyama(&still, &gt[..5], true),
            Err(TrajectoryError::ScaleUndetermined {
                trajectory: "estimate"
            })
        );
        assert_eq!(
            align_umeyama(&gt[..2], &gt[..2], false),
            Err(TrajectoryError::TooFewMatches {
                matched: 2,
                needed: 3
            })
        );
    }
}
