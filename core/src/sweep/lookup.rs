//! Sweep lookup tables: where each ray's point on each sphere lands in a camera.
//!
//! For camera `k`, hypothesis `n` and equirectangular ray `(x, y)` the point is
//! `P_rig = ray(x, y) / inv_depth(n)` (rig frame, metres); its pixel in camera
//! `k` is `project(T_rig_cam⁻¹ · P_rig)`. At `inv_depth = 0` (the sphere at
//! infinity) only the direction counts: the ray is rotated into the camera
//! and its translation ignored. Both cases are one formula,
//! `p_cam ∝ R_rig_camᵀ·(ray − inv·t_rig_cam)`, since the models are central.
//!
//! Tables are computed in `f64` and stored as `f32` pairs `(col, row)`
//! (pixels, 0-based, centres on integers) in the hypothesis-major layout of
//! [`super::VolumeDims`]; a ray the camera does not see at that hypothesis
//! stores `(NaN, NaN)`.
//!
//! A camera mask (non-zero = seen) then unsees the entries whose bilinear
//! footprint leaves it ([`mask_footprints`]), so that no sample mixes in a
//! masked pixel.

use super::volume::{check_len, SweepError, VolumeDims};
use super::{EquirectGrid, InverseDepthHypotheses};
use crate::camera::CameraModel;
use crate::math::Se3;

/// Fills `out` with the lookup table of one camera for the hypotheses
/// `first .. first + out.len() / (2·W·H)`.
///
/// `T_rig_cam` is the camera's cam→rig pose. `out` must hold a whole number
/// of hypothesis slices (`2·W·H` floats each). Returns the number of valid
/// entries written.
pub fn lookup_table<C: CameraModel>(
    camera: &C,
    T_rig_cam: &Se3,
    grid: &EquirectGrid,
    hypotheses: &InverseDepthHypotheses,
    first: usize,
    out: &mut [f32],
) -> Result<usize, SweepError> {
    let dims = VolumeDims::new(grid.width, grid.height, hypotheses.count);
    dims.check()?;
    let slice = 2 * dims.slice_len();
    let count = out.len() / slice;
    check_len("lookup table", out.len(), count * slice)?;
    if first.checked_add(count).is_none_or(|end| end > dims.count) {
        return Err(SweepError::Range {
            what: "lookup hypotheses",
        });
    }
    let T_cam_rig = T_rig_cam.inverse();
    let t = T_rig_cam.translation;
    let mut valid = 0;
    for (i, table) in out.chunks_exact_mut(slice).enumerate() {
        let inv = hypotheses.inverse_depth((first + i) as f64);
        for y in 0..grid.height {
            for x in 0..grid.width {
                let ray = grid.ray(x as f64, y as f64);
                let dir_cam = T_cam_rig.transform_vector(&(ray - t * inv));
                let e = 2 * (y * grid.width + x);
                match camera.project(&dir_cam) {
                    Some(px) => {
                        table[e] = px.x as f32;
                        table[e + 1] = px.y as f32;
                        valid += 1;
                    }
                    None => {
                        table[e] = f32::NAN;
                        table[e + 1] = f32::NAN;
                    }
                }
            }
        }
    }
    Ok(valid)
}

/// Whether the bilinear footprint of the pixel `(u, v)` — the four pixels
/// `super::warp::sample_bilinear` reads, clamped into the image — lies in
/// the seen part of `mask` (`width × height`, row-major, non-zero = seen).
/// A pixel outside `mask`'s slice counts as unseen.
pub fn footprint_seen(mask: &[u8], width: usize, height: usize, u: f32, v: f32) -> bool {
    let seen = |x: i32, y: i32| {
        let x = x.clamp(0, width as i32 - 1) as usize;
        let y = y.clamp(0, height as i32 - 1) as usize;
        mask.get(y * width + x).is_some_and(|&m| m != 0)
    };
    let (x0, y0) = (libm::floorf(u) as i32, libm::floorf(v) as i32);
    seen(x0, y0) && seen(x0 + 1, y0) && seen(x0, y0 + 1) && seen(x0 + 1, y0 + 1)
}

/// Marks unseen (NaN) every entry of `entries` (`(col, row)` pairs of a
/// lookup table, or any run of whole pairs of one) whose
/// [`footprint_seen`] is false in `mask` (`width × height`, non-zero =
/// seen). Entries already unseen stay so; an empty image masks nothing.
pub fn mask_footprints(
    entries: &mut [f32],
    mask: &[u8],
    width: usize,
    height: usize,
) -> Result<(), SweepError> {
    check_len("lookup entries", entries.len(), entries.len() / 2 * 2)?;
    check_len("camera mask", mask.len(), width * height)?;
    if width == 0 || height == 0 {
        return Ok(());
    }
    for e in entries.chunks_exact_mut(2) {
        let (u, v) = (e[0], e[1]);
        if u.is_nan() || v.is_nan() {
            continue;
        }
        if !footprint_seen(mask, width, height, u, v) {
            e[0] = f32::NAN;
            e[1] = f32::NAN;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, ImageSize, KannalaBrandt};
    use nalgebra::{Vector2, Vector3};

    fn cam() -> Camera {
        Camera::KannalaBrandt(
            KannalaBrandt::new(
                [120.0, 120.0],
                [199.5, 191.5],
                [0.0; 4],
                ImageSize {
                    width: 400,
                    height: 384,
                },
                220f64.to_radians(),
            )
            .unwrap(),
        )
    }

    #[test]
    fn table_matches_ground_truth_points() {
        // Camera looking along rig +x, 0.6 m out.
        let pose = Se3::from_axis_angle_translation(
            &Vector3::new(0.0, core::f64::consts::FRAC_PI_2, 0.0),
            &Vector3::new(0.6, 0.0, 0.0),
        );
        let grid = EquirectGrid::new(64, 16, core::f64::consts::FRAC_PI_4);
        let hyps = InverseDepthHypotheses::from_min_depth(8, 0.5);
        let mut table = [0f32; 2 * 64 * 16 * 3];
        let valid = lookup_table(&cam(), &pose, &grid, &hyps, 4, &mut table).unwrap();
        assert!(valid > 0 && valid < 64 * 16 * 3);
        let c = cam();
        for n in 4..7 {
            let depth = hyps.depth(n as f64);
            for &(x, y) in &[(48usize, 7usize), (40, 0), (60, 15), (5, 3)] {
                let p_rig = grid.ray(x as f64, y as f64) * depth;
                let p_cam = pose.inverse().transform_point(&p_rig);
                let e = 2 * (((n - 4) * 16 + y) * 64 + x);
                match c.project(&p_cam) {
                    Some(px) => {
                        let got = Vector2::new(table[e] as f64, table[e + 1] as f64);
                        assert!((got - px).norm() < 1e-3, "{got} vs {px}");
                    }
                    None => assert!(table[e].is_nan() && table[e + 1].is_nan()),
                }
            }
        }
    }

    #[test]
    fn infinity_ignores_translation() {
        let pose =
            Se3::from_axis_angle_translation(&Vector3::zeros(), &Vector3::new(5.0, 1.0, 0.0));
        let grid = EquirectGrid::new(32, 8, core::f64::consts::FRAC_PI_4);
        let hyps = InverseDepthHypotheses::from_min_depth(4, 0.5);
        let mut table = [0f32; 2 * 32 * 8];
        lookup_table(&cam(), &pose, &grid, &hyps, 0, &mut table).unwrap();
        // Column W/2, middle rows look along +z: the image centre.
        let e = 2 * (3 * 32 + 16);
        let px = cam().project(&grid.ray(16.0, 3.0)).unwrap();
        assert!((table[e] as f64 - px.x).abs() < 1e-3);
        assert!((table[e + 1] as f64 - px.y).abs() < 1e-3);
    }

    #[test]
    fn rejects_bad_buffers() {
        let grid = EquirectGrid::new(8, 4, 0.7);
        let hyps = InverseDepthHypotheses::from_min_depth(4, 0.5);
        let mut short = [0f32; 63];
        assert!(lookup_table(&cam(), &Se3::identity(), &grid, &hyps, 0, &mut short).is_err());
        let mut two = [0f32; 128];
        assert_eq!(
            lookup_table(&cam(), &Se3::identity(), &grid, &hyps, 3, &mut two),
            Err(SweepError::Range {
                what: "lookup hypotheses"
            })
        );
    }

    #[test]
    fn footprints_leaving_the_mask_are_unseen() {
        // 8×4, the left half masked.
        let mask: [u8; 32] = core::array::from_fn(|i| u8::from(i % 8 >= 4));
        // Inside the masked half, straddling its edge (footprint 3..4),
        // just clear of it, unseen already, clamped at the right border.
        let mut e = [
            1.0f32,
            1.0,
            3.5,
            1.0,
            4.0,
            1.0,
            f32::NAN,
            f32::NAN,
            7.0,
            3.0,
        ];
        mask_footprints(&mut e, &mask, 8, 4).unwrap();
        assert!(e[..4].iter().all(|v| v.is_nan()));
        assert_eq!(e[4..6], [4.0, 1.0]);
        assert!(e[6].is_nan() && e[7].is_nan());
        assert_eq!(e[8..], [7.0, 3.0]);
        assert!(!footprint_seen(&mask, 8, 4, 3.0, 0.0));
        assert!(footprint_seen(&mask, 8, 4, 4.0, 0.0));
    }

    #[test]
    fn mask_footprints_checks_its_buffers() {
        let mask = [1u8; 6];
        assert_eq!(
            mask_footprints(&mut [0.0; 3], &mask, 3, 2),
            Err(SweepError::BufferSize {
                what: "lookup entries",
                needed: 2,
                got: 3
            })
        );
        assert_eq!(
            mask_footprints(&mut [0.0; 2], &mask, 2, 2),
            Err(SweepError::BufferSize {
                what: "camera mask",
                needed: 4,
                got: 6
            })
        );
    }
}
