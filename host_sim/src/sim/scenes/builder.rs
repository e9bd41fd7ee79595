//! Helpers shared by the scene builders: object and material lists, and
//! shape constructors in the y-down world (heights above the ground).

use crate::sim::noise::NoiseTexture;
use crate::sim::shape::Shape;
use crate::sim::texture::Material;
use crate::sim::world::{Lighting, Object, World};
use glam::Vec3;

/// Collects objects and materials.
#[derive(Default)]
pub(super) struct Builder {
    pub objects: Vec<Object>,
    pub materials: Vec<Material>,
}

impl Builder {
    /// Adds a material, returning its index.
    pub fn material(&mut self, m: Material) -> u16 {
        self.materials.push(m);
        (self.materials.len() - 1) as u16
    }

    /// Adds an object.
    pub fn add(&mut self, shape: Shape, material: u16) {
        self.objects.push(Object { shape, material });
    }

    /// A box `[x0, x1] × [z0, z1]` standing on the ground at `y = ground`,
    /// from `h0` to `h1` metres above it.
    pub fn block(&mut self, x: [f32; 2], z: [f32; 2], ground: f32, h: [f32; 2], material: u16) {
        self.add(
            Shape::Box {
                min: Vec3::new(x[0].min(x[1]), ground - h[1], z[0].min(z[1])),
                max: Vec3::new(x[0].max(x[1]), ground - h[0], z[0].max(z[1])),
            },
            material,
        );
    }

    /// A cylinder along `axis` through the point `p`, radius `r`, from `lo`
    /// to `hi` along the axis.
    pub fn cylinder(&mut self, axis: usize, p: Vec3, r: f32, lo: f32, hi: f32, material: u16) {
        let a = p.to_array();
        self.add(
            Shape::Cylinder {
                axis,
                center: [a[(axis + 1) % 3], a[(axis + 2) % 3]],
                radius: r,
                lo: lo.min(hi),
                hi: lo.max(hi),
            },
            material,
        );
    }

    /// A sphere.
    pub fn sphere(&mut self, c: Vec3, r: f32, material: u16) {
        self.add(
            Shape::Sphere {
                center: c,
                radius: r,
            },
            material,
        );
    }

    /// The finished world.
    pub fn finish(
        self,
        lighting: Lighting,
        noise: NoiseTexture,
        cell: f32,
        global_extent: f32,
    ) -> World {
        World::new(
            self.objects,
            self.materials,
            lighting,
            noise,
            cell,
            global_extent,
        )
    }
}

/// The noise every scene bakes (512², 6 octaves: 1 MiB, so that lookups
/// stay in cache).
pub(super) fn scene_noise(seed: u64) -> NoiseTexture {
    NoiseTexture::bake(seed ^ 0x6e6f_6973_6521, 512, 8, 6, 0.55)
}
