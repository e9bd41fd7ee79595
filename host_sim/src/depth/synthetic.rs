//! The depth tests' world: the simulator's box room
//! ([`crate::sim::scenes::analytic::box_room`]: textured walls and spheres)
//! seen by a rig at its origin, rendered by the simulator's renderer (2×2
//! supersampling, no camera effects) and with the simulator's ground-truth
//! inverse depth on the equirectangular grid (distance from the rig centre
//! along each ray). Lambertian light, so every camera sees a surface point
//! with the same intensity: a pure geometry test.

use super::CAMERAS;
use crate::dataset::GreyImage;
use crate::sim::ground_truth::omnidepth;
use crate::sim::scenes::analytic::box_room;
use crate::sim::{render_rig, RenderOptions, RigRays, World};
use nalgebra::Vector3;
use omnislam_core::camera::{Camera, ImageSize, KannalaBrandt, Rig};
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;

/// The box room with the rig frame as its world frame (metres, y down).
#[derive(Clone, Debug)]
pub struct SyntheticWorld {
    /// The simulator world.
    pub world: World,
}

impl SyntheticWorld {
    /// The room of [`box_room`] with the textures of `seed`.
    pub fn demo(seed: u32) -> Self {
        Self {
            world: box_room(u64::from(seed)),
        }
    }

    /// Renders every camera of `rig`, the rig frame on the world frame, as
    /// grey images in camera order (2×2 supersampled, no camera effects);
    /// pixels outside a camera's field of view are black.
    pub fn render_images(&self, rig: &Rig<CAMERAS>) -> Vec<GreyImage> {
        let rays = RigRays::new(rig, 2);
        let images = render_rig(
            &self.world,
            &rays,
            &Se3::identity(),
            &RenderOptions::default(),
            0,
        );
        images
            .into_iter()
            .zip(&rays.cameras)
            .map(|(data, cam)| GreyImage {
                width: cam.width,
                height: cam.height,
                data,
            })
            .collect()
    }

    /// Ground-truth inverse depth (1/m) of every ray of `grid` from the rig
    /// centre, row-major; 0 where nothing is hit.
    pub fn inverse_depth(&self, grid: &EquirectGrid) -> Vec<f32> {
        omnidepth(&self.world, grid, &Se3::identity())
    }
}

/// A rig of four 220° Kannala–Brandt (equidistant) cameras of
/// `width × height` pixels, `radius` metres from the centre, facing +z, +x,
/// −z, −x (camera `k` yawed by `k·90°`).
pub fn test_rig(width: u32, height: u32, radius: f64) -> Rig<CAMERAS> {
    let fov = 220f64.to_radians();
    let f = 0.98 * 0.5 * f64::from(width.min(height)) / (0.5 * fov);
    let cam = Camera::KannalaBrandt(
        KannalaBrandt::new(
            [f, f],
            [0.5 * f64::from(width) - 0.5, 0.5 * f64::from(height) - 0.5],
            [0.0; 4],
            ImageSize { width, height },
            fov,
        )
        .expect("valid test camera"),
    );
    let poses: [Se3; CAMERAS] = core::array::from_fn(|k| {
        let yaw = k as f64 * core::f64::consts::FRAC_PI_2;
        Se3::from_axis_angle_translation(
            &Vector3::new(0.0, yaw, 0.0),
            &(Vector3::new(yaw.sin(), 0.0, yaw.cos()) * radius),
        )
    });
    Rig::new(core::array::from_fn(|_| cam.clone()), poses)
}
