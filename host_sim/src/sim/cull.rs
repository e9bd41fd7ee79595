//! Culling spheres: the bounding spheres that stand for a world's bounded
//! objects when the renderer lists the candidates of a tile
//! ([`super::beam`]). A long object is covered by the spheres of its
//! sub-boxes, so that a sphere stays close to the surface it holds. The
//! world builds them once ([`super::world::World::culling_spheres`]); the
//! candidate lists read them each frame.

use glam::Vec3;

/// Longest side (metres) of the sub-box of one culling sphere.
pub const CHUNK: f32 = 8.0;

/// A culling sphere of an object (world frame, metres), padded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CullSphere {
    /// Centre.
    pub center: Vec3,
    /// Radius, padded for rounding.
    pub radius: f32,
    /// Index into `World::objects`.
    pub object: u32,
}

/// The padded culling spheres of the objects of `bounds` (each object's
/// world-frame box `(lo, hi)`, `None` for an unbounded one): its boxes of at
/// most [`CHUNK`] metres a side on the boundary of its box, one sphere each
/// (interior boxes hold no surface). Their order is the objects' order.
pub fn cull_spheres(bounds: &[Option<(Vec3, Vec3)>]) -> Vec<CullSphere> {
    let mut out = Vec::new();
    for (i, b) in bounds.iter().enumerate() {
        let Some((lo, hi)) = b else { continue };
        let ext = *hi - *lo;
        let n = |e: f32| ((e / CHUNK).ceil() as usize).max(1);
        let (nx, ny, nz) = (n(ext.x), n(ext.y), n(ext.z));
        let step = ext / Vec3::new(nx as f32, ny as f32, nz as f32);
        for iz in 0..nz {
            for iy in 0..ny {
                for ix in 0..nx {
                    let interior =
                        ix > 0 && ix + 1 < nx && iy > 0 && iy + 1 < ny && iz > 0 && iz + 1 < nz;
                    if interior {
                        continue;
                    }
                    let a = *lo + step * Vec3::new(ix as f32, iy as f32, iz as f32);
                    let c = a + 0.5 * step;
                    let r = 0.5 * step.length();
                    out.push(CullSphere {
                        center: c,
                        radius: r * (1.0 + 1e-4) + 1e-3,
                        object: i as u32,
                    });
                }
            }
        }
    }
    out
}
