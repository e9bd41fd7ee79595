//! One landmark's part of the joint extrinsics system: its observations
//! linearised with respect to the landmark and to each observing camera's
//! extrinsics, and the landmark eliminated by its Schur complement.
//!
//! For landmark `X` and the cameras `c` that see it, with `V` its 3 × 3
//! information (observations and the prior about its adjusted position),
//! `W_c = Σ Jₓᵀ w J_c` (3 × 6) its coupling to camera `c` and `g` its
//! gradient, eliminating `X` leaves `H_cd −= W_cᵀ V⁻¹ W_d` and
//! `b_c −= W_cᵀ V⁻¹ g` in the cameras' system; once the cameras' step `δ`
//! is solved, the landmark's own step is `Δx = −V⁻¹ (g + Σ W_c δ_c)`.

use super::super::residual::huber;
use super::super::{BaKeyframe, BaObservation};
use crate::math::{hat, Se3};
use crate::vo::{bearing_residual, tangent_basis};
use nalgebra::{Matrix2x3, Matrix2x6, Matrix3, Matrix3x6, Matrix6, Vector2, Vector3, Vector6};

/// The held parts of the window and the weights a landmark's linearisation
/// reads.
pub(super) struct Linearisation<'a> {
    /// The window's keyframe poses (held).
    pub keyframes: &'a [BaKeyframe],
    /// All the window's observations.
    pub observations: &'a [BaObservation],
    /// The cameras' current extrinsics.
    pub T_rig_cam: &'a [Se3],
    /// Bit `c` set: camera `c` is refined.
    pub moving: u32,
    /// `1/σ_bearing²`.
    pub w_bearing: f64,
    /// Huber scale (radians).
    pub huber_scale: f64,
    /// `1/σ_landmark²`.
    pub w_landmark: f64,
}

/// A landmark's blocks: `V⁻¹`, the gradient `g`, and in the caller's
/// `coupling` slice `W_c` of each moving camera that sees it.
pub(super) struct LandmarkBlocks {
    /// `V⁻¹` (3 × 3).
    pub v_inverse: Matrix3<f64>,
    /// `g = Σ Jₓᵀ w r + (X − X₀)/σ²`.
    pub gradient: Vector3<f64>,
    /// Bit `c` set: camera `c` moves and sees the landmark (its `W_c` is in
    /// `coupling[18c..18c + 18]`, column-major).
    pub cameras: u32,
}

/// The camera's own part of the system, `Σ J_cᵀ w J_c` and `Σ J_cᵀ w r`,
/// added for each observation when the caller asks for it.
pub(super) struct CameraTerms<'s> {
    /// The system, `6·C` square, row-major.
    pub system: &'s mut [f64],
    /// Its right-hand side (the gradient).
    pub rhs: &'s mut [f64],
}

impl Linearisation<'_> {
    /// Linearises the observations `group` (indices into
    /// [`Self::observations`]) of the landmark at `X`, adjusted at `X0`;
    /// the moving cameras' couplings go into `coupling` and, with `terms`,
    /// their own terms into the system. `None` when `V` is not positive
    /// invertible (cannot happen with a positive prior weight).
    pub fn landmark(
        &self,
        group: &[usize],
        X: &Vector3<f64>,
        X0: &Vector3<f64>,
        coupling: &mut [f64],
        mut terms: Option<CameraTerms<'_>>,
    ) -> Option<LandmarkBlocks> {
        let n = 6 * self.T_rig_cam.len();
        let mut v = Matrix3::identity() * self.w_landmark;
        let mut gradient = (X - X0) * self.w_landmark;
        let mut cameras = 0u32;
        for &i in group {
            let o = &self.observations[i];
            let T_world_cam = self.keyframes[o.keyframe]
                .T_world_rig
                .compose(&self.T_rig_cam[o.camera]);
            let Some((r, j_point, j_camera)) = linearise(&T_world_cam, X, &o.bearing) else {
                continue;
            };
            let (_, robust) = huber(r.norm_squared(), self.huber_scale);
            let w = robust * self.w_bearing;
            let jx_t = j_point.transpose() * w;
            v += jx_t * j_point;
            gradient += jx_t * r;
            let c = o.camera;
            if self.moving & (1 << c) == 0 {
                continue;
            }
            let block = &mut coupling[18 * c..18 * c + 18];
            if cameras & (1 << c) == 0 {
                block.fill(0.0);
                cameras |= 1 << c;
            }
            let w_c: Matrix3x6<f64> = jx_t * j_camera;
            for (b, x) in block.iter_mut().zip(w_c.iter()) {
                *b += x;
            }
            if let Some(t) = terms.as_mut() {
                let jc_t = j_camera.transpose() * w;
                let h: Matrix6<f64> = jc_t * j_camera;
                let g: Vector6<f64> = jc_t * r;
                add_block(t.system, n, c, c, &h);
                for (d, x) in g.iter().enumerate() {
                    t.rhs[6 * c + d] += x;
                }
            }
        }
        let v_inverse = v.try_inverse()?;
        if let Some(t) = terms {
            eliminate(t, n, &v_inverse, &gradient, cameras, coupling);
        }
        Some(LandmarkBlocks {
            v_inverse,
            gradient,
            cameras,
        })
    }
}

/// `W_c` of camera `c` from the coupling slice.
pub(super) fn coupling_block(coupling: &[f64], c: usize) -> Matrix3x6<f64> {
    Matrix3x6::from_column_slice(&coupling[18 * c..18 * c + 18])
}

/// Subtracts the landmark's Schur complement from the cameras' system.
fn eliminate(
    t: CameraTerms<'_>,
    n: usize,
    v_inverse: &Matrix3<f64>,
    gradient: &Vector3<f64>,
    cameras: u32,
    coupling: &[f64],
) {
    let seen = |c: &usize| cameras & (1 << c) != 0;
    for c in (0..n / 6).filter(seen) {
        let a = coupling_block(coupling, c).transpose() * v_inverse;
        let g = a * gradient;
        for (d, x) in g.iter().enumerate() {
            t.rhs[6 * c + d] -= x;
        }
        for e in (0..n / 6).filter(seen) {
            let h = a * coupling_block(coupling, e);
            add_block(t.system, n, c, e, &(-h));
        }
    }
}

/// Adds `h` to block `(c, e)` of the `n`-square row-major system.
pub(super) fn add_block(system: &mut [f64], n: usize, c: usize, e: usize, h: &Matrix6<f64>) {
    for r in 0..6 {
        let row = &mut system[(6 * c + r) * n + 6 * e..(6 * c + r) * n + 6 * e + 6];
        for (s, x) in row.iter_mut().enumerate() {
            *x += h[(r, s)];
        }
    }
}

/// The bearing residual of the world point `X` seen along `bearing` by the
/// camera at `T_world_cam`, and its Jacobians with respect to `X` and to
/// the camera's right perturbation (`T_rig_cam ← T_rig_cam·exp(δ)`);
/// `None` when the point is more than 90° off the bearing.
pub(super) fn linearise(
    T_world_cam: &Se3,
    X: &Vector3<f64>,
    bearing: &Vector3<f64>,
) -> Option<(Vector2<f64>, Matrix2x3<f64>, Matrix2x6<f64>)> {
    let T_cam_world = T_world_cam.inverse();
    let p_cam = T_cam_world.transform_point(X);
    let (r, dr_dp) = bearing_residual(&tangent_basis(bearing), bearing, &p_cam)?;
    let j_point = dr_dp * T_cam_world.rotation.matrix();
    let mut j_camera = Matrix2x6::zeros();
    j_camera.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-dr_dp));
    j_camera
        .fixed_view_mut::<2, 3>(0, 3)
        .copy_from(&(dr_dp * hat(&p_cam)));
    Some((r, j_point, j_camera))
}
