//! Generating a whole synthetic sequence in the OmniMVS layout: rig config,
//! masks, rendered frames, ground-truth inverse depth, trajectory,
//! `scene.json` and a ground-truth surface sample `scene_gt.ply`.

use super::ground_truth::omnidepth;
use super::ply::write_points;
use super::rays::RigRays;
use super::render::{render_rig_into, RenderOptions};
use super::scenes::{build, Scene, SceneParams};
use crate::calib::{omnimvs, RigConfig};
use crate::dataset::{
    DatasetError, DatasetWriter, GT_DEPTH_DIR, GT_TRAJECTORY, SCENE_JSON, WRITER_IMG_FMT,
};
use crate::io::{remove_entries, MapF32, TumPose};
use nalgebra::Vector3;
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// File of the ground-truth surface sample.
pub const SCENE_GT_PLY: &str = "scene_gt.ply";

/// The entries of an output folder that [`generate`] writes, relative to
/// it: the rig config, the frames of the (default) four cameras, their
/// masks, the ground-truth depth folder and trajectory, `scene.json` and
/// [`SCENE_GT_PLY`]. A rig whose cameras have other ids adds `cam<id>/`
/// and `mask<id>.png` for them (see [`written_entries`]).
pub const SEQUENCE_ENTRIES: &[&str] = &[
    "config.yaml",
    "cam1",
    "cam2",
    "cam3",
    "cam4",
    "mask1.png",
    "mask2.png",
    "mask3.png",
    "mask4.png",
    GT_DEPTH_DIR,
    GT_TRAJECTORY,
    SCENE_JSON,
    SCENE_GT_PLY,
];

/// [`SEQUENCE_ENTRIES`] and the camera folders and masks of `rig`'s camera
/// ids (the writer's `cam%d/%05d.png` and `mask<id>.png`).
pub fn written_entries(rig: &RigConfig) -> Vec<String> {
    let mut v: Vec<String> = SEQUENCE_ENTRIES.iter().map(|s| s.to_string()).collect();
    for cam in &rig.cameras {
        for name in [
            format!("cam{}", cam.cam_id),
            format!("mask{}.png", cam.cam_id),
        ] {
            if !v.contains(&name) {
                v.push(name);
            }
        }
    }
    v
}

/// Removes from `out` the [`written_entries`] of `rig` that exist (folders
/// with their contents; a link is removed, not followed), and those of a
/// former run's rig when `out/config.yaml` is one the simulator wrote (its
/// `img_fmt` is the writer's), so that a new run leaves no frames, maps or
/// files of a former one. Nothing else in `out` is touched. Returns the
/// entries removed.
pub fn remove_written_entries(out: &Path, rig: &RigConfig) -> Result<Vec<PathBuf>, DatasetError> {
    let mut names = written_entries(rig);
    if let Ok(former) = omnimvs::read_config(&out.join("config.yaml")) {
        if former.img_fmt == WRITER_IMG_FMT {
            for name in written_entries(&former) {
                if !names.contains(&name) {
                    names.push(name);
                }
            }
        }
    }
    remove_entries(out, &names).map_err(|(path, source)| DatasetError::Io { path, source })
}

/// A sudden turn of the rig about its vertical axis, on top of the route's
/// heading from one frame set on (a hand-held rig jolted, a car swerving):
/// the motion a constant-velocity prediction cannot foresee.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Jolt {
    /// Index (0-based) of the first frame set turned.
    pub frame: usize,
    /// The turn, degrees (positive: about the rig's +y, which points down).
    pub degrees: f64,
}

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SequenceSpec {
    /// The scene.
    pub scene: SceneParams,
    /// Number of frame sets.
    pub frames: usize,
    /// Distance between frames along the route (metres); `None`: the
    /// scene's default (urban 1 m, indoor 0.25 m, things 0.1 m).
    pub step: Option<f64>,
    /// After one loop, U-turn and revisit in the opposite direction.
    pub revisit: bool,
    /// A sudden turn of the rig (none by default).
    pub jolt: Option<Jolt>,
    /// Time between frames (seconds; the TUM timestamps are `i · dt`).
    pub frame_interval: f64,
    /// Sampling and camera effects.
    pub render: RenderOptions,
    /// Ground-truth grid width (default 640).
    pub gt_width: usize,
    /// Ground-truth grid height (default 160).
    pub gt_height: usize,
    /// Ground-truth latitude limit (degrees, default 45).
    pub gt_max_latitude_deg: f64,
    /// Whether to write the ground-truth surface sample `scene_gt.ply`.
    pub write_ply: bool,
}

impl SequenceSpec {
    /// `frames` frame sets of `scene` with the defaults.
    pub fn new(scene: SceneParams, frames: usize) -> Self {
        Self {
            scene,
            frames,
            step: None,
            revisit: false,
            jolt: None,
            frame_interval: 0.1,
            render: RenderOptions::realistic(scene.seed),
            gt_width: 640,
            gt_height: 160,
            gt_max_latitude_deg: 45.0,
            write_ply: true,
        }
    }

    /// The ground-truth grid.
    pub fn gt_grid(&self) -> EquirectGrid {
        EquirectGrid::new(
            self.gt_width,
            self.gt_height,
            self.gt_max_latitude_deg.to_radians(),
        )
    }
}

/// The poses `(time, T_world_rig)` of the sequence in `scene`.
pub fn sequence_poses(scene: &Scene, spec: &SequenceSpec) -> Vec<(f64, Se3)> {
    let step = spec.step.unwrap_or(scene.default_step);
    let mut poses = scene
        .route
        .poses(spec.frames, step, spec.revisit, spec.frame_interval);
    if let Some(jolt) = spec.jolt {
        let turn = Se3::from_axis_angle_translation(
            &(Vector3::y() * jolt.degrees.to_radians()),
            &Vector3::zeros(),
        );
        for (_, T_world_rig) in poses.iter_mut().skip(jolt.frame) {
            *T_world_rig = T_world_rig.compose(&turn);
        }
    }
    poses
}

/// Writes the sequence into `out`, calling `progress(frames_done)` after
/// each frame set.
pub fn generate(
    spec: &SequenceSpec,
    rig: &RigConfig,
    out: &Path,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(), DatasetError> {
    let scene = build(&spec.scene);
    let core_rig = rig.rig()?;
    let rays = RigRays::new(&core_rig, spec.render.supersample);
    let writer = DatasetWriter::create(out, rig, spec.frames)?;
    for (k, cam) in rays.cameras.iter().enumerate() {
        let invalid: Vec<u8> = cam.valid.iter().map(|&v| 255 - v).collect();
        writer.write_mask(k, &invalid, cam.width, cam.height)?;
    }
    let poses = sequence_poses(&scene, spec);
    let grid = spec.gt_grid();
    let mut samples: Vec<[f32; 3]> = Vec::new();
    // Reused from frame to frame (no page faults of fresh buffers).
    let mut images: Vec<Vec<u8>> = Vec::new();
    for (i, (_, pose)) in poses.iter().enumerate() {
        let number = i as u64 + 1;
        render_rig_into(&scene.world, &rays, pose, &spec.render, number, &mut images);
        images.par_iter().enumerate().try_for_each(|(k, img)| {
            writer.write_image(
                k,
                number,
                img,
                rays.cameras[k].width,
                rays.cameras[k].height,
            )
        })?;
        let inv = omnidepth(&scene.world, &grid, pose);
        if spec.write_ply {
            // Surface sample: every 4th GT ray (rows and columns) of every frame.
            for y in (0..grid.height).step_by(4) {
                for x in (0..grid.width).step_by(4) {
                    let v = inv[y * grid.width + x];
                    if v > 0.0 {
                        let ray = grid.ray(x as f64, y as f64) / f64::from(v);
                        let p = pose.transform_point(&ray);
                        samples.push([p.x as f32, p.y as f32, p.z as f32]);
                    }
                }
            }
        }
        writer.write_gt_inverse_depth(
            number,
            &MapF32 {
                width: grid.width,
                height: grid.height,
                data: inv,
            },
        )?;
        progress(i + 1);
    }
    let tum: Vec<TumPose> = poses
        .iter()
        .map(|&(t, p)| TumPose { t, T_world_rig: p })
        .collect();
    writer.write_trajectory(&tum)?;
    if spec.write_ply {
        let ply = out.join(SCENE_GT_PLY);
        write_points(&ply, &samples).map_err(|source| DatasetError::Io { path: ply, source })?;
    }
    writer.write_scene_json(&describe(&scene, spec, rig))?;
    Ok(())
}

/// The `scene.json` of a sequence.
pub fn describe(scene: &Scene, spec: &SequenceSpec, rig: &RigConfig) -> serde_json::Value {
    serde_json::json!({
        "generator": format!("omnislam sim {}", env!("CARGO_PKG_VERSION")),
        "scene": scene.params.kind,
        "seed": scene.params.seed,
        "scene_params": scene.params,
        "frames": spec.frames,
        "step_m": spec.step.unwrap_or(scene.default_step),
        "revisit": spec.revisit,
        "jolt": spec.jolt,
        "frame_interval_s": spec.frame_interval,
        "route": scene.route,
        "route_loop_length_m": scene.route.loop_length(),
        "render": spec.render,
        "rig": rig.name(),
        "rig_min_depth_m": rig.min_depth,
        "objects": scene.world.objects.len(),
        "materials": scene.world.materials.len(),
        "lighting": scene.world.lighting,
        "world_frame": "metres, y down (like the rig frame); ground plane y = ground_y; the route at y = 0; poses T_world_rig",
        "ground_y_m": scene.ground_y,
        "omnidepth_gt": {
            "dir": GT_DEPTH_DIR,
            "width": spec.gt_width,
            "height": spec.gt_height,
            "max_latitude_deg": spec.gt_max_latitude_deg,
            "value": "float32 inverse depth 1/rho in 1/m, rho = distance from the rig centre along the equirectangular ray (DESIGN.md grid); 0 = no surface (sky)",
        },
        "masks": "maskN.png per camera: 255 = outside the field of view (invalid), 0 = valid; invalid pixels are black in the frames",
        "trajectory": "trajectory_gt.tum: t x y z qx qy qz qw, T_world_rig, one line per frame in frame order, t = frame index * frame_interval_s",
        "surface_sample": if spec.write_ply { "scene_gt.ply: world points (float32 x y z, metres, world frame) of every 4th ground-truth ray (rows and columns) of every frame" } else { "not written" },
    })
}
