//! One landmark's part of the joint extrinsics system: its observations
//! linearised with respect to the landmark, to each observing camera's
//! extrinsics and to each observing keyframe's pose, and the landmark
//! eliminated by its Schur complement.
//!
//! The variables other than the landmarks are 6-dof *blocks*: the free
//! keyframes' poses first, then the cameras (see the module
//! documentation of [`super`]). For landmark `X` and the blocks `b` its
//! observations touch, with `V` its 3 × 3 information (observations and the
//! prior about its adjusted position), `W_b = Σ Jₓᵀ w J_b` (3 × 6) its
//! coupling to block `b` and `g` its gradient, eliminating `X` leaves
//! `H_bd −= W_bᵀ V⁻¹ W_d` and `r_b −= W_bᵀ V⁻¹ g` in the blocks' system;
//! once the blocks' step `δ` is solved, the landmark's own step is
//! `Δx = −V⁻¹ (g + Σ W_b δ_b)`.

use super::super::pose_reals::{read_pose, POSE_REALS};
use super::super::residual::huber;
use super::super::BaObservation;
use crate::math::{hat, Se3};
use crate::vo::{bearing_residual, tangent_basis};
use nalgebra::{Matrix2x3, Matrix2x6, Matrix3, Matrix3x6, Matrix6, Vector2, Vector3, Vector6};

/// Marks a keyframe whose pose is held (no block of its own).
pub(super) const HELD: usize = usize::MAX;

/// The parts of the window and the weights a landmark's linearisation
/// reads.
pub(super) struct Linearisation<'a> {
    /// The keyframes' current poses `T_world_rig`, [`POSE_REALS`] each.
    pub poses: &'a [f64],
    /// Per keyframe its block, or [`HELD`].
    pub pose_block: &'a [usize],
    /// All the window's observations.
    pub observations: &'a [BaObservation],
    /// The cameras' current extrinsics.
    pub T_rig_cam: &'a [Se3],
    /// Bit `c` set: camera `c` is refined, as block `first_camera + c`.
    pub moving: u32,
    /// The block of camera 0 (the number of pose blocks).
    pub first_camera: usize,
    /// `1/σ_bearing²`.
    pub w_bearing: f64,
    /// Huber scale (radians).
    pub huber_scale: f64,
    /// `1/σ_landmark²`.
    pub w_landmark: f64,
}

/// A landmark's blocks: `V⁻¹`, the gradient `g`, and in the caller's
/// `coupling` slice `W_b` of each block its observations touch.
pub(super) struct LandmarkBlocks {
    /// `V⁻¹` (3 × 3).
    pub v_inverse: Matrix3<f64>,
    /// `g = Σ Jₓᵀ w r + (X − X₀)/σ²`.
    pub gradient: Vector3<f64>,
    /// Bit `b` set: the landmark touches block `b` (its `W_b` is in
    /// `coupling[18b..18b + 18]`, column-major).
    pub blocks: u64,
}

/// The blocks' own part of the system, `Σ J_bᵀ w J_d` and `Σ J_bᵀ w r`,
/// added for each observation when the caller asks for it.
pub(super) struct OwnTerms<'s> {
    /// The system, `6·B` square for `B` blocks, row-major.
    pub system: &'s mut [f64],
    /// Its right-hand side (the gradient).
    pub rhs: &'s mut [f64],
}

impl Linearisation<'_> {
    /// Linearises the observations `group` (indices into
    /// [`Self::observations`]) of the landmark at `X`, adjusted at `X0`,
    /// for a system of `blocks` blocks; the couplings go into `coupling`
    /// and, with `terms`, the blocks' own terms into the system. `None` when
    /// `V` is not positive invertible (cannot happen with a positive prior
    /// weight).
    pub fn landmark(
        &self,
        group: &[usize],
        X: &Vector3<f64>,
        X0: &Vector3<f64>,
        blocks: usize,
        coupling: &mut [f64],
        mut terms: Option<OwnTerms<'_>>,
    ) -> Option<LandmarkBlocks> {
        let n = 6 * blocks;
        let mut v = Matrix3::identity() * self.w_landmark;
        let mut gradient = (X - X0) * self.w_landmark;
        let mut seen = 0u64;
        for &i in group {
            let o = &self.observations[i];
            let k = o.keyframe;
            let T_world_rig = read_pose(&self.poses[POSE_REALS * k..POSE_REALS * (k + 1)]);
            let Some(lin) = linearise(&T_world_rig, &self.T_rig_cam[o.camera], X, &o.bearing)
            else {
                continue;
            };
            let (_, robust) = huber(lin.residual.norm_squared(), self.huber_scale);
            let w = robust * self.w_bearing;
            let jx_t = lin.point.transpose() * w;
            v += jx_t * lin.point;
            gradient += jx_t * lin.residual;
            let camera =
                (self.moving & (1 << o.camera) != 0).then_some(self.first_camera + o.camera);
            let pose = Some(self.pose_block[o.keyframe]).filter(|&b| b != HELD);
            let both = [(camera, &lin.camera), (pose, &lin.pose)];
            let touched = || both.iter().filter_map(|&(b, j)| Some((b?, j)));
            for (b, j) in touched() {
                let block = &mut coupling[18 * b..18 * b + 18];
                if seen & (1 << b) == 0 {
                    block.fill(0.0);
                    seen |= 1 << b;
                }
                let w_b: Matrix3x6<f64> = jx_t * j;
                for (x, y) in block.iter_mut().zip(w_b.iter()) {
                    *x += y;
                }
            }
            if let Some(t) = terms.as_mut() {
                for (b, jb) in touched() {
                    let jb_t = jb.transpose() * w;
                    let g: Vector6<f64> = jb_t * lin.residual;
                    for (d, x) in g.iter().enumerate() {
                        t.rhs[6 * b + d] += x;
                    }
                    for (e, je) in touched() {
                        add_block(t.system, n, b, e, &(jb_t * je));
                    }
                }
            }
        }
        let v_inverse = v.try_inverse()?;
        if let Some(t) = terms {
            eliminate(t, n, &v_inverse, &gradient, seen, coupling);
        }
        Some(LandmarkBlocks {
            v_inverse,
            gradient,
            blocks: seen,
        })
    }
}

/// `W_b` of block `b` from the coupling slice.
pub(super) fn coupling_block(coupling: &[f64], b: usize) -> Matrix3x6<f64> {
    Matrix3x6::from_column_slice(&coupling[18 * b..18 * b + 18])
}

/// Subtracts the landmark's Schur complement from the blocks' system.
fn eliminate(
    t: OwnTerms<'_>,
    n: usize,
    v_inverse: &Matrix3<f64>,
    gradient: &Vector3<f64>,
    seen: u64,
    coupling: &[f64],
) {
    let touched = |b: &usize| seen & (1 << b) != 0;
    for b in (0..n / 6).filter(touched) {
        let a = coupling_block(coupling, b).transpose() * v_inverse;
        let g = a * gradient;
        for (d, x) in g.iter().enumerate() {
            t.rhs[6 * b + d] -= x;
        }
        for e in (0..n / 6).filter(touched) {
            let h = a * coupling_block(coupling, e);
            add_block(t.system, n, b, e, &(-h));
        }
    }
}

/// Adds `h` to block `(b, e)` of the `n`-square row-major system.
pub(super) fn add_block(system: &mut [f64], n: usize, b: usize, e: usize, h: &Matrix6<f64>) {
    for r in 0..6 {
        let row = &mut system[(6 * b + r) * n + 6 * e..(6 * b + r) * n + 6 * e + 6];
        for (s, x) in row.iter_mut().enumerate() {
            *x += h[(r, s)];
        }
    }
}

/// One observation linearised: the bearing residual and its Jacobians.
pub(super) struct Linearised {
    /// The residual in the bearing's tangent plane.
    pub residual: Vector2<f64>,
    /// With respect to the landmark's world position.
    pub point: Matrix2x3<f64>,
    /// With respect to the camera's right perturbation,
    /// `T_rig_cam ← T_rig_cam·exp(δ)`.
    pub camera: Matrix2x6<f64>,
    /// With respect to the keyframe's right perturbation,
    /// `T_world_rig ← T_world_rig·exp(ε)`.
    pub pose: Matrix2x6<f64>,
}

/// The bearing residual of the world point `X` seen along `bearing` by the
/// camera at `T_rig_cam` of the rig at `T_world_rig`, with its Jacobians;
/// `None` when the point is more than 90° off the bearing.
///
/// With `p_rig = T_world_rig⁻¹·X` and `p_cam = T_rig_cam⁻¹·p_rig`, a right
/// perturbation `exp(δ)` of either pose moves its point by `−υ + [p]×ω` in
/// that pose's frame: `∂p_cam/∂δ = [−I | [p_cam]×]` and
/// `∂p_cam/∂ε = R_cam_rig·[−I | [p_rig]×]`.
pub(super) fn linearise(
    T_world_rig: &Se3,
    T_rig_cam: &Se3,
    X: &Vector3<f64>,
    bearing: &Vector3<f64>,
) -> Option<Linearised> {
    let T_rig_world = T_world_rig.inverse();
    let T_cam_rig = T_rig_cam.inverse();
    let p_rig = T_rig_world.transform_point(X);
    let p_cam = T_cam_rig.transform_point(&p_rig);
    let (residual, dr_dp) = bearing_residual(&tangent_basis(bearing), bearing, &p_cam)?;
    let r_cam_rig = T_cam_rig.rotation.matrix();
    let point = dr_dp * r_cam_rig * T_rig_world.rotation.matrix();
    let mut camera = Matrix2x6::zeros();
    camera.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-dr_dp));
    camera
        .fixed_view_mut::<2, 3>(0, 3)
        .copy_from(&(dr_dp * hat(&p_cam)));
    let dr_dp_rig = dr_dp * r_cam_rig;
    let mut pose = Matrix2x6::zeros();
    pose.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-dr_dp_rig));
    pose.fixed_view_mut::<2, 3>(0, 3)
        .copy_from(&(dr_dp_rig * hat(&p_rig)));
    Some(Linearised {
        residual,
        point,
        camera,
        pose,
    })
}
