//! The world: objects (a shape and a material each), the acceleration grid,
//! lighting and sky, with ray casting and shading.
//!
//! World frame: metres, **y down** like the rig frame (DESIGN.md), so "up"
//! is −y and the ground of the urban and indoor scenes is the plane
//! `y = +ground_y` below the rig's path at `y = 0`.

use super::cull::{cull_spheres, CullSphere};
use super::grid::{Grid, BUNDLE};
use super::noise::NoiseTexture;
use super::shape::{Ray, Shape};
use super::texture::{Material, Pattern};
use glam::{Vec3, Vec4};

/// Rays start this far (metres) from their origin, to leave the surface
/// they were cast from.
pub const T_MIN: f32 = 1e-4;

/// One object of the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    /// Its geometry.
    pub shape: Shape,
    /// Index into [`World::materials`].
    pub material: u16,
}

/// The nearest surface a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray, metres.
    pub t: f32,
    /// Index into [`World::objects`].
    pub object: u32,
    /// The shape's face id (see [`Shape::intersect`]).
    pub face: u8,
}

/// A bundle's rays as 4-wide lanes for the box pre-test of
/// [`World::cast_bundle`] and [`World::cast_candidates`]: one lane per ray
/// (lanes past the bundle's length repeat ray 0).
struct BoxLanes {
    inv_x: Vec4,
    inv_y: Vec4,
    inv_z: Vec4,
    origin: Vec3,
    /// Whether every ray starts at `origin` (the pre-test needs it; the
    /// renderer's bundles always do).
    shared: bool,
}

impl BoxLanes {
    /// The lanes of `rays` (1 ..= [`BUNDLE`] rays).
    #[inline]
    fn new(rays: &[Ray]) -> Self {
        let m = rays.len();
        let lane = |j: usize| &rays[if j < m { j } else { 0 }];
        let (r0, r1, r2, r3) = (lane(0), lane(1), lane(2), lane(3));
        let origin = rays[0].origin;
        Self {
            inv_x: Vec4::new(r0.inv_dir.x, r1.inv_dir.x, r2.inv_dir.x, r3.inv_dir.x),
            inv_y: Vec4::new(r0.inv_dir.y, r1.inv_dir.y, r2.inv_dir.y, r3.inv_dir.y),
            inv_z: Vec4::new(r0.inv_dir.z, r1.inv_dir.z, r2.inv_dir.z, r3.inv_dir.z),
            origin,
            shared: rays.iter().all(|r| r.origin == origin),
        }
    }

    /// The slab test of `Shape::intersect` for the box `min ..= max` on all
    /// lanes (the same operations in the same operand order): each lane's
    /// entry and exit distances `(near, far)`, metres; the ray misses the
    /// box where `near > far`.
    #[inline]
    fn slab(&self, min: Vec3, max: Vec3) -> (Vec4, Vec4) {
        let [(nx, fx), (ny, fy), (nz, fz)] = self.axis_slabs(min, max);
        (nz.max(ny.max(nx)), fz.min(fy.min(fx)))
    }

    /// Per axis x, y, z: each lane's entry and exit distances of the slab
    /// `min ..= max` along that axis (metres).
    #[inline]
    fn axis_slabs(&self, min: Vec3, max: Vec3) -> [(Vec4, Vec4); 3] {
        let (lo, hi) = (min - self.origin, max - self.origin);
        let slab = |a: f32, b: f32, inv: Vec4| {
            let (t0, t1) = (Vec4::splat(a) * inv, Vec4::splat(b) * inv);
            (t0.min(t1), t0.max(t1))
        };
        [
            slab(lo.x, hi.x, self.inv_x),
            slab(lo.y, hi.y, self.inv_y),
            slab(lo.z, hi.z, self.inv_z),
        ]
    }

    /// [`BoxLanes::slab`] with the axes of the entry and exit: the choices
    /// of `Shape::intersect` (`maxps`/`minps` pick as its `>`/`<` do, also
    /// for NaN), so lane `j` gives exactly its distances and face.
    #[inline]
    fn slab_hits(&self, min: Vec3, max: Vec3) -> BoxHits {
        let [(nx, fx), (ny, fy), (nz, fz)] = self.axis_slabs(min, max);
        let (nxy, fxy) = (ny.max(nx), fy.min(fx));
        BoxHits {
            near: nz.max(nxy),
            far: fz.min(fxy),
            near_y: ny.cmpgt(nx).bitmask(),
            near_z: nz.cmpgt(nxy).bitmask(),
            far_y: fy.cmplt(fx).bitmask(),
            far_z: fz.cmplt(fxy).bitmask(),
        }
    }
}

/// A candidate's hit `hit` for ray `j` of [`World::cast_candidates`]: it
/// becomes the ray's nearest when it is nearer, or an exact tie with a
/// candidate of higher object index (ties go to the lowest index, as in a
/// grid cell; a global object's hit, tested first, keeps its ties).
#[inline]
fn offer(
    j: usize,
    hit: Hit,
    best: &mut [f32; BUNDLE],
    out: &mut [Option<Hit>; BUNDLE],
    global_hit: &mut [bool; BUNDLE],
) {
    let wins = hit.t < best[j] || out[j].is_some_and(|h| h.object > hit.object && !global_hit[j]);
    if wins {
        best[j] = hit.t;
        out[j] = Some(hit);
        global_hit[j] = false;
    }
}

/// How [`World::finish_bundle`] shades a bundle of rays, as
/// [`World::prepare_bundle`] decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BundleShading {
    /// Every ray meets face `face` of object `object`: one noise lookup at
    /// the surface coordinates `(cu, cv)` (metres) of the mean hit point.
    Face {
        /// Index into [`World::objects`].
        object: u32,
        /// The face (see [`Shape::intersect`]).
        face: u8,
        /// Surface coordinate u of the mean hit point (metres).
        cu: f32,
        /// Surface coordinate v of the mean hit point (metres).
        cv: f32,
    },
    /// Every ray sees the sky above the clouds' horizon: one cloud lookup
    /// at the noise texel coordinates `(su, sv)` of the mean direction.
    Sky {
        /// Texel coordinate u.
        su: f32,
        /// Texel coordinate v.
        sv: f32,
    },
    /// Every ray shaded on its own ([`World::shade_hit`]).
    Each,
}

/// The slab distances of a box on the four lanes of a [`BoxLanes`], with
/// the axes [`Shape::intersect`] picks for them.
struct BoxHits {
    /// Entry distance per lane (metres).
    near: Vec4,
    /// Exit distance per lane (metres).
    far: Vec4,
    /// Lanes whose entry is y's rather than x's (`ny > nx`).
    near_y: u32,
    /// Lanes whose entry is z's (`nz > max(nx, ny)`).
    near_z: u32,
    /// Lanes whose exit is y's rather than x's (`fy < fx`).
    far_y: u32,
    /// Lanes whose exit is z's (`fz < min(fx, fy)`).
    far_z: u32,
}

impl BoxHits {
    /// The axis (0, 1, 2) of lane `j`'s entry.
    #[inline(always)]
    fn near_axis(&self, j: usize) -> usize {
        if self.near_z >> j & 1 == 1 {
            2
        } else {
            (self.near_y >> j & 1) as usize
        }
    }

    /// The axis of lane `j`'s exit.
    #[inline(always)]
    fn far_axis(&self, j: usize) -> usize {
        if self.far_z >> j & 1 == 1 {
            2
        } else {
            (self.far_y >> j & 1) as usize
        }
    }
}

/// Component `axis` (0, 1, 2) of `v`.
#[inline(always)]
fn axis_of(v: Vec3, axis: usize) -> f32 {
    match axis {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

/// Directional sun plus ambient light (Lambertian shading, no shadows).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Lighting {
    /// Unit vector towards the sun, world frame (y down: the sun is at −y).
    pub sun: [f32; 3],
    /// Ambient term.
    pub ambient: f32,
    /// Sun (diffuse) term.
    pub diffuse: f32,
    /// Whether rays that hit nothing see a sky (otherwise black).
    pub sky: bool,
}

/// A renderable world.
#[derive(Clone, Debug)]
pub struct World {
    /// All objects.
    pub objects: Vec<Object>,
    /// All materials.
    pub materials: Vec<Material>,
    /// Light and sky.
    pub lighting: Lighting,
    /// The baked noise every material samples.
    pub noise: NoiseTexture,
    sun: Vec3,
    globals: Vec<u32>,
    grid: Grid,
    culls: Vec<CullSphere>,
}

impl World {
    /// Assembles a world; unbounded objects (planes) and those whose
    /// footprint exceeds `global_extent` metres are tested for every ray,
    /// the rest go into a grid of `cell` metres.
    pub fn new(
        objects: Vec<Object>,
        materials: Vec<Material>,
        lighting: Lighting,
        noise: NoiseTexture,
        cell: f32,
        global_extent: f32,
    ) -> Self {
        let mut globals = Vec::new();
        let bounds: Vec<Option<(Vec3, Vec3)>> = objects
            .iter()
            .enumerate()
            .map(|(i, o)| match o.shape.bounds() {
                Some((lo, hi)) if (hi.x - lo.x).max(hi.z - lo.z) <= global_extent => Some((lo, hi)),
                _ => {
                    globals.push(i as u32);
                    None
                }
            })
            .collect();
        let grid = Grid::build(&bounds, cell);
        let culls = cull_spheres(&bounds);
        let s = lighting.sun;
        Self {
            objects,
            materials,
            lighting,
            noise,
            sun: Vec3::new(s[0], s[1], s[2]).normalize(),
            globals,
            grid,
            culls,
        }
    }

    /// The culling spheres of the bounded (non-global) objects, for
    /// [`super::beam`]: each object's bounds split into sub-boxes of at most
    /// [`CHUNK`](super::cull::CHUNK) metres a side, one padded sphere around each sub-box on
    /// the boundary (interior ones hold no surface).
    pub fn culling_spheres(&self) -> &[CullSphere] {
        &self.culls
    }

    /// The nearest hit along `ray` with `T_MIN < t < tmax`.
    #[inline]
    pub fn cast(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        let mut best_t = tmax;
        let mut best: Option<Hit> = None;
        for &i in &self.globals {
            if let Some((t, face)) = self.objects[i as usize].shape.intersect(ray, T_MIN, best_t) {
                best_t = t;
                best = Some(Hit { t, object: i, face });
            }
        }
        // Objects spanning several cells are met again in later cells: a
        // small ring of the ids already tested skips the repeat (exact: a
        // repeat test with a smaller `best_t` cannot find a new hit).
        let mut seen = [u32::MAX; 8];
        let mut slot = 0usize;
        self.grid.walk(ray, T_MIN, best_t, |items| {
            for &i in items {
                if seen.contains(&i) {
                    continue;
                }
                seen[slot & 7] = i;
                slot += 1;
                if let Some((t, face)) =
                    self.objects[i as usize].shape.intersect(ray, T_MIN, best_t)
                {
                    best_t = t;
                    best = Some(Hit { t, object: i, face });
                }
            }
            best_t
        });
        best
    }

    /// Each ray `j` of `rays` (at most [`BUNDLE`]) against the global
    /// objects (planes), one by one in order: `best[j]` and `out[j]` become
    /// its nearest hit closer than `best[j]`.
    #[inline]
    fn cast_globals(
        &self,
        rays: &[Ray],
        best: &mut [f32; BUNDLE],
        out: &mut [Option<Hit>; BUNDLE],
    ) {
        for (j, ray) in rays.iter().enumerate() {
            for &i in &self.globals {
                if let Some((t, face)) = self.objects[i as usize]
                    .shape
                    .intersect(ray, T_MIN, best[j])
                {
                    best[j] = t;
                    out[j] = Some(Hit { t, object: i, face });
                }
            }
        }
    }

    /// [`World::cast`] of up to [`BUNDLE`] rays from one origin at once
    /// (unbounded, `tmax = ∞`): `out[j]` is the nearest hit of `rays[j]`.
    /// The rays share their grid walk while they cross the same cells (a
    /// pixel's sub-samples nearly always do), so each cell's objects are
    /// fetched once; the hits are those of `cast`.
    #[inline]
    pub fn cast_bundle(&self, rays: &[Ray], out: &mut [Option<Hit>; BUNDLE]) {
        let m = rays.len().min(BUNDLE);
        let mut best_t = [f32::INFINITY; BUNDLE];
        *out = [None; BUNDLE];
        self.cast_globals(&rays[..m], &mut best_t, out);
        // The ring of `cast`, of objects tested for every ray in
        // `ring_mask`; a visit for rays outside it starts a new ring.
        let mut seen = [u32::MAX; 8];
        let mut slot = 0usize;
        let mut ring_mask = 0u32;
        // A 4-wide box pre-test when the rays share an origin (they do in
        // the renderer).
        let lanes = BoxLanes::new(&rays[..m]);
        self.grid
            .walk_bundle(&rays[..m], T_MIN, &mut best_t, |items, mask, best| {
                if mask & !ring_mask != 0 {
                    seen = [u32::MAX; 8];
                    ring_mask = mask;
                } else {
                    ring_mask &= mask;
                }
                for &i in items {
                    if seen.contains(&i) {
                        continue;
                    }
                    seen[slot & 7] = i;
                    slot += 1;
                    let shape = &self.objects[i as usize].shape;
                    let mut bits = mask;
                    if let (true, Shape::Box { min, max }) = (lanes.shared, shape) {
                        // Keep only the rays the box may hit.
                        let (near, far) = lanes.slab(*min, *max);
                        let b = Vec4::from_array(*best);
                        let miss = near.cmpgt(far) | near.cmpge(b) | far.cmple(Vec4::splat(T_MIN));
                        bits &= !miss.bitmask();
                    }
                    while bits != 0 {
                        let j = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        if let Some((t, face)) = shape.intersect(&rays[j], T_MIN, best[j]) {
                            best[j] = t;
                            out[j] = Some(Hit { t, object: i, face });
                        }
                    }
                }
            });
    }

    /// [`World::cast_bundle`] against a tile's candidate list
    /// (`(distance lower bound, object)` sorted by the bound, from
    /// [`super::beam::FrameCandidates`]) instead of the grid: the global
    /// objects, then the candidates in order while some ray's nearest hit
    /// lies beyond the candidate's bound. The same hits when the list holds
    /// every object the rays may hit with its bound (see [`super::beam`]).
    #[inline]
    pub fn cast_candidates(
        &self,
        rays: &[Ray],
        list: &[(f32, u32)],
        out: &mut [Option<Hit>; BUNDLE],
    ) {
        let m = rays.len().min(BUNDLE);
        let mut best = [f32::INFINITY; BUNDLE];
        *out = [None; BUNDLE];
        let lanes = BoxLanes::new(&rays[..m]);
        let all = (1u32 << m) - 1;
        if lanes.shared {
            // The global objects for all rays at once where they are planes
            // (the same operations as `Shape::intersect`; per ray, the
            // objects in the same order).
            for &i in &self.globals {
                let shape = &self.objects[i as usize].shape;
                if let Shape::Plane { axis, value } = *shape {
                    let (o, inv) = match axis {
                        0 => (lanes.origin.x, lanes.inv_x),
                        1 => (lanes.origin.y, lanes.inv_y),
                        _ => (lanes.origin.z, lanes.inv_z),
                    };
                    let t = Vec4::splat(value - o) * inv;
                    let b = Vec4::from_array(best);
                    let mut bits = (t.cmpgt(Vec4::splat(T_MIN)) & t.cmplt(b)).bitmask() & all;
                    let t = t.to_array();
                    while bits != 0 {
                        let j = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        best[j] = t[j];
                        out[j] = Some(Hit {
                            t: t[j],
                            object: i,
                            face: 0,
                        });
                    }
                } else {
                    for (j, ray) in rays.iter().enumerate().take(m) {
                        if let Some((t, face)) = shape.intersect(ray, T_MIN, best[j]) {
                            best[j] = t;
                            out[j] = Some(Hit { t, object: i, face });
                        }
                    }
                }
            }
        } else {
            self.cast_globals(&rays[..m], &mut best, out);
        }
        // Whether each ray's nearest hit so far is a global object's.
        let mut global_hit = out.map(|h| h.is_some());
        for &(lb, i) in list {
            let mut bits = Vec4::from_array(best).cmpgt(Vec4::splat(lb)).bitmask() & all;
            if bits == 0 {
                // Sorted by the bound: no later candidate can be nearer.
                break;
            }
            let shape = &self.objects[i as usize].shape;
            if let (true, Shape::Box { min, max }) = (lanes.shared, shape) {
                // The box pre-test of `cast_bundle`, whose slab distances
                // then give the hits: `Shape::intersect`'s values from the
                // same operations, without its per-ray call.
                let h = lanes.slab_hits(*min, *max);
                let b = Vec4::from_array(best);
                // `near > best` (not `≥`): an exact tie may still win.
                let miss = h.near.cmpgt(h.far) | h.near.cmpgt(b) | h.far.cmple(Vec4::splat(T_MIN));
                bits &= !miss.bitmask();
                let (near, far) = (h.near.to_array(), h.far.to_array());
                while bits != 0 {
                    let j = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let tmax = next_up(best[j]);
                    let (tn, tf) = (near[j], far[j]);
                    let inv = rays[j].inv_dir;
                    let hit = if !(tn <= tf) {
                        None
                    } else if tn > T_MIN && tn < tmax {
                        let na = h.near_axis(j);
                        Some((tn, 2 * na as u8 + u8::from(axis_of(inv, na) < 0.0)))
                    } else if tn <= T_MIN && tf > T_MIN && tf < tmax {
                        let fa = h.far_axis(j);
                        Some((tf, 2 * fa as u8 + u8::from(axis_of(inv, fa) >= 0.0)))
                    } else {
                        None
                    };
                    if let Some((t, face)) = hit {
                        offer(
                            j,
                            Hit { t, object: i, face },
                            &mut best,
                            out,
                            &mut global_hit,
                        );
                    }
                }
                continue;
            }
            while bits != 0 {
                let j = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                // Exact ties go to the lowest object index among the
                // candidates (as in a grid cell, whose objects are in index
                // order); the global objects, tested first, keep theirs.
                if let Some((t, face)) = shape.intersect(&rays[j], T_MIN, next_up(best[j])) {
                    offer(
                        j,
                        Hit { t, object: i, face },
                        &mut best,
                        out,
                        &mut global_hit,
                    );
                }
            }
        }
    }

    /// The intensity seen along a ray whose nearest hit is `hit` (from
    /// [`World::cast`]): [`World::radiance`] after its cast.
    #[inline]
    pub fn shade_hit(&self, ray: &Ray, hit: Option<Hit>) -> f32 {
        match hit {
            Some(h) => self.shade_point(ray.at(h.t), h.object, h.face, ray.dir),
            None => self.sky(ray.dir),
        }
    }

    /// `acc` plus the intensities seen along `rays` whose nearest hits are
    /// `hits` (from [`World::cast_bundle`]), added in order. With
    /// `shared_noise`, when every ray meets the same face of the same
    /// object, the material's noise is looked up once, at the mean hit
    /// point, and the pattern and lighting per ray (point-sampled noise,
    /// anti-aliased geometry and pattern edges); likewise the clouds once
    /// in the mean direction when every ray sees the sky. Otherwise (and
    /// without `shared_noise`) each is [`World::shade_hit`].
    ///
    /// The same as [`World::finish_bundle`] after [`World::prepare_bundle`].
    #[inline]
    pub fn shade_bundle(
        &self,
        acc: f32,
        rays: &[Ray],
        hits: &[Option<Hit>],
        shared_noise: bool,
    ) -> f32 {
        let how = self.prepare_bundle(rays, hits, shared_noise);
        self.finish_bundle(acc, rays, hits, how)
    }

    /// The first half of [`World::shade_bundle`]: decides how the bundle
    /// is shaded and prefetches the noise texels of its shared lookup
    /// (no effect on any value), so that the renderer can cast other
    /// pixels while they arrive and then call [`World::finish_bundle`].
    #[inline]
    pub fn prepare_bundle(
        &self,
        rays: &[Ray],
        hits: &[Option<Hit>],
        shared_noise: bool,
    ) -> BundleShading {
        if shared_noise && rays.len() > 1 {
            if let Some(h0) = hits[0] {
                if hits[1..rays.len()]
                    .iter()
                    .all(|h| matches!(h, Some(h) if h.object == h0.object && h.face == h0.face))
                {
                    let obj = &self.objects[h0.object as usize];
                    let mat = &self.materials[usize::from(obj.material)];
                    let mut centre = Vec3::ZERO;
                    for (ray, h) in rays.iter().zip(hits) {
                        centre += ray.at(h.map_or(0.0, |h| h.t));
                    }
                    let centre = centre / rays.len() as f32;
                    let (cu, cv) = obj.shape.uv(centre, h0.face);
                    mat.prefetch_grain(&self.noise, cu, cv);
                    return BundleShading::Face {
                        object: h0.object,
                        face: h0.face,
                        cu,
                        cv,
                    };
                }
            }
            if self.lighting.sky && hits[..rays.len()].iter().all(Option::is_none) {
                // All sky: one cloud lookup in the mean direction.
                let mean = rays
                    .iter()
                    .fold(Vec3::ZERO, |a, r| a + r.dir)
                    .normalize_or_zero();
                if -mean.y > 0.02 {
                    let (su, sv) = self.cloud_texel(mean);
                    self.noise.prefetch(su, sv);
                    return BundleShading::Sky { su, sv };
                }
            }
        }
        BundleShading::Each
    }

    /// The second half of [`World::shade_bundle`], shading as `how` (from
    /// [`World::prepare_bundle`] of the same rays and hits) says.
    #[inline]
    pub fn finish_bundle(
        &self,
        acc: f32,
        rays: &[Ray],
        hits: &[Option<Hit>],
        how: BundleShading,
    ) -> f32 {
        match how {
            BundleShading::Face {
                object,
                face,
                cu,
                cv,
            } => {
                let obj = &self.objects[object as usize];
                let mat = &self.materials[usize::from(obj.material)];
                let (coarse, fine) = mat.grain_at(&self.noise, cu, cv);
                // Patterns without (u, v) skip their computation (an
                // atan2 on cylinders and spheres); the same albedo.
                let uses_uv = mat.uses_uv();
                let mut sum = acc;
                if let Some(n) = obj.shape.flat_normal(face) {
                    // A flat face: one normal and the light factors of its
                    // two sides once per pixel; for plain noise, whose
                    // albedo depends on the shared lookups alone, one
                    // albedo. The same operations as below, so the same
                    // values.
                    let (front, back) = (self.light_factor(n), self.light_factor(-n));
                    let plain = matches!(mat.pattern, Pattern::Noise);
                    if let (4, Pattern::StreetGround(_)) = (rays.len(), mat.pattern) {
                        // The ground: its centreline distances 4-wide.
                        let ps: [Vec3; 4] =
                            std::array::from_fn(|j| rays[j].at(hits[j].map_or(0.0, |h| h.t)));
                        if let Some(albedos) = mat.street_albedo4(coarse, fine, &ps) {
                            for (ray, albedo) in rays.iter().zip(albedos) {
                                let k = if n.dot(ray.dir) > 0.0 { back } else { front };
                                sum += (albedo * k).clamp(0.0, 1.0);
                            }
                            return sum;
                        }
                    }
                    let p0 = rays[0].at(hits[0].map_or(0.0, |h| h.t));
                    let albedo0 = mat.albedo_with(coarse, fine, 0.0, 0.0, p0, n);
                    for (ray, h) in rays.iter().zip(hits) {
                        let albedo = if plain {
                            albedo0
                        } else {
                            let p = ray.at(h.map_or(0.0, |h| h.t));
                            let (u, v) = if uses_uv {
                                obj.shape.uv(p, face)
                            } else {
                                (0.0, 0.0)
                            };
                            mat.albedo_with(coarse, fine, u, v, p, n)
                        };
                        let k = if n.dot(ray.dir) > 0.0 { back } else { front };
                        sum += (albedo * k).clamp(0.0, 1.0);
                    }
                    return sum;
                }
                for (ray, h) in rays.iter().zip(hits) {
                    let p = ray.at(h.map_or(0.0, |h| h.t));
                    let n = obj.shape.normal(p, face);
                    let (u, v) = if uses_uv {
                        obj.shape.uv(p, face)
                    } else {
                        (0.0, 0.0)
                    };
                    let albedo = mat.albedo_with(coarse, fine, u, v, p, n);
                    sum += self.light(albedo, n, ray.dir);
                }
                sum
            }
            BundleShading::Sky { su, sv } => {
                let c = self.noise.sample(su, sv);
                let mut sum = acc;
                for ray in rays {
                    sum += self.sky_with(ray.dir, c);
                }
                sum
            }
            BundleShading::Each => {
                let mut sum = acc;
                for (ray, hit) in rays.iter().zip(hits) {
                    sum += self.shade_hit(ray, *hit);
                }
                sum
            }
        }
    }

    /// Shaded intensity in `[0, 1]` (display space) of the surface point `p`
    /// on face `face` of object `object`, seen along the direction `view`.
    #[inline]
    pub fn shade_point(&self, p: Vec3, object: u32, face: u8, view: Vec3) -> f32 {
        let obj = &self.objects[object as usize];
        let n = obj.shape.normal(p, face);
        let (u, v) = obj.shape.uv(p, face);
        let albedo = self.materials[usize::from(obj.material)].albedo(&self.noise, u, v, p, n);
        self.light(albedo, n, view)
    }

    /// `albedo` lit on a surface of outward normal `n` seen along `view`.
    #[inline(always)]
    fn light(&self, albedo: f32, mut n: Vec3, view: Vec3) -> f32 {
        if n.dot(view) > 0.0 {
            n = -n;
        }
        (albedo * self.light_factor(n)).clamp(0.0, 1.0)
    }

    /// The light [`World::light`] multiplies the albedo by on a surface
    /// whose normal, turned towards the viewer, is `n`.
    #[inline(always)]
    fn light_factor(&self, n: Vec3) -> f32 {
        let l = &self.lighting;
        let lambert = n.dot(self.sun).max(0.0);
        // Up-facing surfaces (−y) get more sky light than walls and undersides.
        let sky = 0.85 + 0.15 * (-n.y);
        l.ambient * sky + l.diffuse * lambert
    }

    /// Intensity of the sky (or black without one) in direction `dir`.
    #[inline]
    pub fn sky(&self, dir: Vec3) -> f32 {
        if !self.lighting.sky {
            return 0.0;
        }
        let e = -dir.y; // elevation sine, up positive
        if e <= 0.02 {
            return self.sky_with(dir, 0.0);
        }
        self.sky_with(dir, self.cloud_noise(dir))
    }

    /// The cloud noise in direction `dir` (elevation sine `−dir.y > 0`):
    /// clouds lie on a plane 1000 m up.
    #[inline]
    fn cloud_noise(&self, dir: Vec3) -> f32 {
        let (su, sv) = self.cloud_texel(dir);
        self.noise.sample(su, sv)
    }

    /// The noise texel coordinates of [`World::cloud_noise`] in direction
    /// `dir`.
    #[inline]
    fn cloud_texel(&self, dir: Vec3) -> (f32, f32) {
        let e = -dir.y;
        let s = self.noise.size() as f32 / 4000.0;
        let k = 1000.0 / e * s;
        (dir.x * k + 311.0, dir.z * k + 97.0)
    }

    /// [`World::sky`] (with a sky) given the cloud noise `c` (unused below
    /// the clouds' horizon, elevation sine ≤ 0.02).
    #[inline]
    fn sky_with(&self, dir: Vec3, c: f32) -> f32 {
        let e = -dir.y; // elevation sine, up positive
        let base = 0.5 + 0.3 * (1.0 - e.clamp(0.0, 1.0)).powi(3);
        if e <= 0.02 {
            return base;
        }
        let cloud = ((c - 0.48) / 0.22).clamp(0.0, 1.0);
        let cloud = cloud * cloud * (3.0 - 2.0 * cloud) * (e * 6.0).min(1.0);
        base + (0.93 - base) * cloud
    }

    /// Intensity seen along `ray` (one sample).
    #[inline]
    pub fn radiance(&self, ray: &Ray) -> f32 {
        self.shade_hit(ray, self.cast(ray, f32::INFINITY))
    }

    /// Distance (metres) from `p` to the nearest surface of any object
    /// (exact, `f64`): 0 on a surface.
    pub fn surface_distance(&self, p: [f64; 3]) -> f64 {
        self.objects
            .iter()
            .map(|o| o.shape.sdf(p).abs())
            .fold(f64::INFINITY, f64::min)
    }

    /// The surface nearest to `p` (metres, `f64`), found from the exact
    /// signed distances alone (no ray casting): `(object, face, distance)`;
    /// `None` for an empty world. For a point on a surface this names the
    /// object and face whose texture a direct lookup
    /// ([`World::shade_point`]) must use.
    pub fn surface_at(&self, p: [f64; 3]) -> Option<(u32, u8, f64)> {
        let (i, d) = self
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| (i, o.shape.sdf(p).abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        Some((i as u32, self.objects[i].shape.face_at(p), d))
    }

    /// Refines a hit of the unit ray `(origin, dir)` in `f64`: Newton steps
    /// on the hit object's signed distance. Returns the distance (metres).
    pub fn refine_hit(&self, origin: [f64; 3], dir: [f64; 3], hit: &Hit) -> f64 {
        let shape = &self.objects[hit.object as usize].shape;
        let mut t = f64::from(hit.t);
        let at = |t: f64| {
            [
                origin[0] + dir[0] * t,
                origin[1] + dir[1] * t,
                origin[2] + dir[2] * t,
            ]
        };
        for _ in 0..4 {
            let f = shape.sdf(at(t));
            let h = 1e-6 * (1.0 + t);
            let df = (shape.sdf(at(t + h)) - shape.sdf(at(t - h))) / (2.0 * h);
            if !(df.abs() > 1e-3) {
                break;
            }
            let step = f / df;
            if !(step.abs() < 1e-2 * (1.0 + t)) {
                break;
            }
            t -= step;
            if step.abs() < 1e-12 * (1.0 + t) {
                break;
            }
        }
        t
    }
}

/// The next `f32` above the positive `x` (`x` itself for ∞); the
/// `f32::next_up` of Rust 1.86, above this crate's MSRV.
#[inline]
fn next_up(x: f32) -> f32 {
    debug_assert!(x > 0.0);
    if x.is_finite() {
        f32::from_bits(x.to_bits() + 1)
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::rng::SplitMix64;
    use crate::sim::scenes::{build, SceneKind, SceneParams};

    /// A random unit vector.
    fn unit(rng: &mut SplitMix64) -> Vec3 {
        loop {
            let v = Vec3::new(
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
            );
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }

    #[test]
    fn bundles_find_the_hits_of_single_casts() {
        let mut rng = SplitMix64::new(7);
        let (mut rays_checked, mut hits) = (0usize, 0usize);
        for kind in [SceneKind::Urban, SceneKind::Indoor, SceneKind::Things] {
            let scene = build(&SceneParams::new(kind, 3));
            let world = &scene.world;
            for b in 0..6000 {
                let sigma = rng.range(0.0, 50.0);
                let t = scene.route.pose_at(sigma, false).translation;
                let origin = Vec3::new(t.x as f32, t.y as f32, t.z as f32);
                let centre = unit(&mut rng);
                // Pixel-sized bundles (a few mrad) and wide ones that part
                // early; 1 to 4 rays.
                let spread = [2e-3, 2e-2, 0.3][b % 3];
                let m = 1 + (b / 3) % BUNDLE;
                let rays: Vec<Ray> = (0..m)
                    .map(|_| Ray::new(origin, (centre + spread * unit(&mut rng)).normalize()))
                    .collect();
                let mut got = [None; BUNDLE];
                world.cast_bundle(&rays, &mut got);
                for (ray, g) in rays.iter().zip(got) {
                    let want = world.cast(ray, f32::INFINITY);
                    assert_eq!(
                        g.map(|h| (h.t.to_bits(), h.object, h.face)),
                        want.map(|h| (h.t.to_bits(), h.object, h.face)),
                        "{kind}: bundle {b} ray {ray:?}"
                    );
                    rays_checked += 1;
                    hits += usize::from(want.is_some());
                }
            }
        }
        // Not vacuous: most rays hit something.
        assert!(hits * 2 > rays_checked, "{hits} of {rays_checked}");
    }

    #[test]
    fn shared_noise_shading_stays_close_to_full_shading() {
        let mut rng = SplitMix64::new(9);
        let (mut shared_cases, mut sum_diff, mut n) = (0usize, 0.0f64, 0usize);
        for kind in [SceneKind::Urban, SceneKind::Indoor, SceneKind::Things] {
            let scene = build(&SceneParams::new(kind, 2));
            let world = &scene.world;
            for _ in 0..3000 {
                let t = scene.route.pose_at(rng.range(0.0, 30.0), false).translation;
                let origin = Vec3::new(t.x as f32, t.y as f32, t.z as f32);
                let centre = unit(&mut rng);
                // Four sub-samples of a ~4 mrad pixel.
                let rays: Vec<Ray> = (0..BUNDLE)
                    .map(|_| Ray::new(origin, (centre + 1e-3 * unit(&mut rng)).normalize()))
                    .collect();
                let mut hits = [None; BUNDLE];
                world.cast_bundle(&rays, &mut hits);
                // Without sharing: exactly the sub-samples' own shading, in order.
                let mut want = 0.5f32;
                for (ray, hit) in rays.iter().zip(hits) {
                    want += world.shade_hit(ray, hit);
                }
                let full = world.shade_bundle(0.5, &rays, &hits, false);
                assert_eq!(full.to_bits(), want.to_bits(), "{kind}");
                // With sharing: only the noise inside the pixel differs.
                let shared = world.shade_bundle(0.5, &rays, &hits, true);
                let same = hits
                    .iter()
                    .all(|h| h.map(|h| (h.object, h.face)) == hits[0].map(|h| (h.object, h.face)));
                shared_cases += usize::from(same);
                let d = f64::from((shared - full).abs()) / BUNDLE as f64 * 255.0;
                assert!(d < 40.0, "{kind}: {d} levels, hits {hits:?}");
                sum_diff += d;
                n += 1;
            }
        }
        assert!(shared_cases * 2 > n, "{shared_cases} of {n}");
        let mean = sum_diff / n as f64;
        assert!(mean < 1.5, "mean difference {mean} levels");
    }
}
