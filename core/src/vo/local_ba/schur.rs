//! The reduced camera system: the landmarks' 3 × 3 blocks eliminated from
//! the damped normal equations by the Schur complement, and the landmark
//! steps recovered from the pose steps.
//!
//! With poses `p` and landmarks `l`, the damped normal equations are
//! `[U W; Wᵀ V] [δp; δl] = −[b; g]`, `V` block-diagonal (one 3 × 3 block per
//! landmark). Eliminating `δl = V⁻¹(−g − Wᵀδp)` leaves
//! `(U − W V⁻¹ Wᵀ) δp = −b + W V⁻¹ g`, dense of side `6·K_free`. Each
//! landmark subtracts `W_a V⁻¹ W_bᵀ` for every pair of free keyframes `a`,
//! `b` that observe it (`W_a` summed over the cameras of keyframe `a` that
//! see it); only the lower block triangle is formed (the LDLᵀ reads no
//! more).

use super::workspace::{Workspace, LM_FREE, NOT_FREE};
use crate::math::Ldlt;
use nalgebra::{Matrix3, Matrix6, Matrix6x3, Vector3, Vector6};

/// Marquardt's damping uses `diag(H)` clamped to this range, so a parameter
/// with a vanishing diagonal is still damped (as Ceres does).
const MIN_DIAGONAL: f64 = 1e-6;
/// Upper clamp of the damping diagonal.
const MAX_DIAGONAL: f64 = 1e32;

/// `x + λ·clamp(x)`: a damped diagonal entry.
pub(crate) fn damped(x: f64, lambda: f64) -> f64 {
    x + lambda * x.clamp(MIN_DIAGONAL, MAX_DIAGONAL)
}

/// The damping term `λ·clamp(x)` of a diagonal entry.
pub(crate) fn damping(x: f64, lambda: f64) -> f64 {
    lambda * x.clamp(MIN_DIAGONAL, MAX_DIAGONAL)
}

/// Landmark `j`'s positions in `ws.order`.
fn range(ws: &Workspace<'_>, j: usize) -> core::ops::Range<usize> {
    ws.lm_start[j]..ws.lm_start[j + 1]
}

/// Writes the reduced camera system for damping `lambda` into
/// `ws.reduced` (`6·n_free` square, lower triangle) and `ws.rhs`, and each
/// free landmark's damped inverse into `ws.lm_vinv`. `false` when a damped
/// landmark block is not positive definite.
pub(crate) fn build_reduced_system(ws: &mut Workspace<'_>, n_free: usize, lambda: f64) -> bool {
    let n = 6 * n_free;
    ws.reduced[..n * n].fill(0.0);
    ws.rhs[..n].fill(0.0);
    for (k, &f) in ws.kf_free.iter().enumerate() {
        if f == NOT_FREE {
            continue;
        }
        let u = &ws.kf_u[36 * k..36 * k + 36];
        for r in 0..6 {
            let row = &mut ws.reduced[(6 * f + r) * n + 6 * f..(6 * f + r) * n + 6 * f + 6];
            for c in 0..=r {
                row[c] = u[c * 6 + r];
            }
            row[r] = damped(u[r * 6 + r], lambda);
            ws.rhs[6 * f + r] = -ws.kf_b[6 * k + r];
        }
    }
    for j in 0..ws.lm_state.len() {
        if ws.lm_state[j] != LM_FREE {
            continue;
        }
        let mut v = Matrix3::from_column_slice(&ws.lm_v[9 * j..9 * j + 9]);
        for d in 0..3 {
            v[(d, d)] = damped(v[(d, d)], lambda);
        }
        let Some(f) = Ldlt::<3>::new(&v) else {
            return false;
        };
        let vinv = Matrix3::from_columns(&[
            f.solve(&Vector3::x()),
            f.solve(&Vector3::y()),
            f.solve(&Vector3::z()),
        ]);
        ws.lm_vinv[9 * j..9 * j + 9].copy_from_slice(vinv.as_slice());
        let g = Vector3::from_column_slice(&ws.lm_g[3 * j..3 * j + 3]);
        for pa in range(ws, j) {
            let fa = ws.obs_free[pa];
            if fa == NOT_FREE {
                continue;
            }
            let wa = Matrix6x3::from_column_slice(&ws.obs_w[18 * pa..18 * pa + 18]);
            let y = wa * vinv;
            let ry = y * g;
            for r in 0..6 {
                ws.rhs[6 * fa + r] += ry[r];
            }
            for pb in range(ws, j) {
                let fb = ws.obs_free[pb];
                if fb == NOT_FREE || fb > fa {
                    continue;
                }
                let wb = Matrix6x3::from_column_slice(&ws.obs_w[18 * pb..18 * pb + 18]);
                let block: Matrix6<f64> = y * wb.transpose();
                for r in 0..6 {
                    let row =
                        &mut ws.reduced[(6 * fa + r) * n + 6 * fb..(6 * fa + r) * n + 6 * fb + 6];
                    for c in 0..6 {
                        row[c] -= block[(r, c)];
                    }
                }
            }
        }
    }
    true
}

/// With the pose steps solved in `ws.rhs`, writes every keyframe's step to
/// `ws.kf_step` and every landmark's to `ws.lm_step` (zero when fixed):
/// `δl = V⁻¹(−g − Σ W_aᵀ δp_a)`.
pub(crate) fn back_substitute(ws: &mut Workspace<'_>) {
    for (k, &f) in ws.kf_free.iter().enumerate() {
        for r in 0..6 {
            ws.kf_step[6 * k + r] = if f == NOT_FREE {
                0.0
            } else {
                ws.rhs[6 * f + r]
            };
        }
    }
    for j in 0..ws.lm_state.len() {
        if ws.lm_state[j] != LM_FREE {
            ws.lm_step[3 * j..3 * j + 3].fill(0.0);
            continue;
        }
        let mut t = -Vector3::from_column_slice(&ws.lm_g[3 * j..3 * j + 3]);
        for pa in range(ws, j) {
            let fa = ws.obs_free[pa];
            if fa == NOT_FREE {
                continue;
            }
            let wa = Matrix6x3::from_column_slice(&ws.obs_w[18 * pa..18 * pa + 18]);
            let dp = Vector6::from_column_slice(&ws.rhs[6 * fa..6 * fa + 6]);
            t -= wa.transpose() * dp;
        }
        let vinv = Matrix3::from_column_slice(&ws.lm_vinv[9 * j..9 * j + 9]);
        ws.lm_step[3 * j..3 * j + 3].copy_from_slice((vinv * t).as_slice());
    }
}
