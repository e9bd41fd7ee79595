//! Per-rig cache of the sub-pixel camera rays.
//!
//! A rig's rays never change between frames, so the renderer unprojects
//! every sub-sample of every pixel once (through the core camera model, in
//! `f64`) and keeps the unit directions in the rig frame as `f32`. A frame
//! then only rotates them into the world.

use super::beam::TileCones;
use glam::Vec3;
use nalgebra::Vector2;
use omnislam_core::camera::{CameraModel, Rig};
use rayon::prelude::*;

/// The rays of one camera.
#[derive(Clone, Debug)]
pub struct CameraRays {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Sub-samples per pixel side (`s × s` per pixel).
    pub supersample: usize,
    /// The camera centre in the rig frame (metres).
    pub origin: Vec3,
    /// Unit directions in the rig frame, `s²` per pixel, row-major by pixel;
    /// NaN for sub-samples outside the field of view.
    pub dirs: Vec<Vec3>,
    /// 255 where the pixel centre is inside the field of view, else 0.
    pub valid: Vec<u8>,
    /// Angle of the pixel-centre ray from the optical axis over half the
    /// field of view (0 on the axis, 1 at the edge; for vignetting).
    pub radius: Vec<f32>,
    /// The cones of the pixel tiles (see [`super::beam`]).
    pub cones: TileCones,
}

/// The rays of every camera of a rig.
#[derive(Clone, Debug)]
pub struct RigRays {
    /// One per camera, in rig order.
    pub cameras: Vec<CameraRays>,
}

/// Sub-sample offsets (pixels) of an `s × s` grid centred on the pixel.
pub fn subsample_offsets(s: usize) -> Vec<(f64, f64)> {
    let mut v = Vec::with_capacity(s * s);
    for j in 0..s {
        for i in 0..s {
            v.push((
                (i as f64 + 0.5) / s as f64 - 0.5,
                (j as f64 + 0.5) / s as f64 - 0.5,
            ));
        }
    }
    v
}

impl RigRays {
    /// Unprojects every sub-sample (`supersample²` per pixel) of every camera.
    pub fn new<const N: usize>(rig: &Rig<N>, supersample: usize) -> Self {
        let s = supersample.max(1);
        let offsets = subsample_offsets(s);
        let cameras = (0..N)
            .filter_map(|k| {
                let cam = rig.camera(k)?;
                let pose = rig.T_rig_cam(k)?;
                let size = cam.image_size();
                let (w, h) = (size.width as usize, size.height as usize);
                let half_fov = 0.5 * cam.max_fov();
                let rows: Vec<(Vec<Vec3>, Vec<u8>, Vec<f32>)> = (0..h)
                    .into_par_iter()
                    .map(|r| {
                        let mut dirs = Vec::with_capacity(w * s * s);
                        let mut valid = Vec::with_capacity(w);
                        let mut radius = Vec::with_capacity(w);
                        for c in 0..w {
                            for &(du, dv) in &offsets {
                                let px = Vector2::new(c as f64 + du, r as f64 + dv);
                                dirs.push(match cam.unproject(&px) {
                                    Some(d) => {
                                        let d = pose.transform_vector(&d);
                                        Vec3::new(d.x as f32, d.y as f32, d.z as f32)
                                    }
                                    None => Vec3::NAN,
                                });
                            }
                            match cam.unproject(&Vector2::new(c as f64, r as f64)) {
                                Some(d) => {
                                    valid.push(255);
                                    let ang = d.z.clamp(-1.0, 1.0).acos();
                                    radius.push((ang / half_fov) as f32);
                                }
                                None => {
                                    valid.push(0);
                                    radius.push(1.0);
                                }
                            }
                        }
                        (dirs, valid, radius)
                    })
                    .collect();
                let mut cr = CameraRays {
                    width: w,
                    height: h,
                    supersample: s,
                    origin: Vec3::new(
                        pose.translation.x as f32,
                        pose.translation.y as f32,
                        pose.translation.z as f32,
                    ),
                    dirs: Vec::with_capacity(w * h * s * s),
                    valid: Vec::with_capacity(w * h),
                    radius: Vec::with_capacity(w * h),
                    cones: TileCones::default(),
                };
                for (d, v, rr) in rows {
                    cr.dirs.extend(d);
                    cr.valid.extend(v);
                    cr.radius.extend(rr);
                }
                cr.cones = TileCones::new(w, h, s, &cr.dirs);
                Some(cr)
            })
            .collect();
        Self { cameras }
    }
}
