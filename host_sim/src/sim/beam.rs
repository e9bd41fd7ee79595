//! Per-tile candidate lists: the renderer's exact alternative to walking
//! the grid for every pixel.
//!
//! A camera's sub-sample rays are fixed in the rig frame, so every tile of
//! [`TILE`]×[`TILE`] pixels has a fixed cone (axis and half-angle) holding
//! all its sub-sample directions ([`TileCones`], built once per rig). Each
//! frame, every bounded object is covered by culling spheres
//! ([`World::culling_spheres`]: its bounding sphere, or for long boxes the
//! spheres of sub-boxes of at most [`CHUNK`](super::cull::CHUNK) metres), and a tile's
//! candidates are the objects with a sphere that meets the tile's cone,
//! each with the lower bound `|c − o| − r` of the distance of any point of
//! that sphere from the camera centre `o`, sorted by that bound
//! ([`FrameCandidates`]). A ray of the tile then tests the candidates in
//! order and stops at the first whose bound is not below its nearest hit
//! so far.
//!
//! Exact: a hit point `p` at distance `t` of a ray of the tile lies on its
//! object, so inside one of the object's (padded) culling spheres, which the
//! ray therefore meets: that sphere passes the cone test and gives the
//! object a bound `≤ t`; so every object that could give a nearer hit is
//! tested before the ray stops, with the same `Shape::intersect` as the
//! grid walk. The nearest hit is the grid walk's (only between two objects
//! whose hits have exactly the same distance may the other be named).

use super::cull::CullSphere;
use super::world::World;
use glam::{Mat3, Vec3};
use rayon::prelude::*;

/// Tile side (pixels): larger tiles mean fewer lists to build per frame,
/// smaller ones shorter lists; 16 is the faster balance on the urban bench
/// (`docs/sim.md`).
pub const TILE: usize = 16;
/// Tiles per side of a coarse tile (the first culling level).
const COARSE: usize = 4;

/// The cones of a camera's tiles (rig frame), row-major by tile.
#[derive(Clone, Debug, Default)]
pub struct TileCones {
    /// Tile side (pixels): [`TILE`].
    pub tile: usize,
    /// Tiles per row.
    pub tiles_x: usize,
    /// Tile rows.
    pub tiles_y: usize,
    /// Cone of each tile (`None`: no valid sub-sample).
    pub tiles: Vec<Option<Cone>>,
    /// Coarse tiles per row.
    pub coarse_x: usize,
    /// Cone of each coarse tile (`COARSE`×`COARSE` tiles).
    pub coarse: Vec<Option<Cone>>,
}

/// A cone of directions: unit axis and half-angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    /// Unit axis (rig frame).
    pub axis: Vec3,
    /// Cosine of the half-angle.
    pub cos: f32,
    /// Sine of the half-angle.
    pub sin: f32,
}

/// Added to every cone's half-angle (radians): covers the `f32` rounding of
/// the rotated directions and of the tests.
const ANGLE_MARGIN: f64 = 1e-3;

impl Cone {
    /// The cone around unit directions `dirs` (at least one): axis their
    /// normalised mean, half-angle the largest angle to it plus a margin;
    /// computed in `f64`.
    fn around(dirs: &[[f64; 3]], extra: &[(Vec3, f64)]) -> Option<Self> {
        let mut s = [0.0f64; 3];
        for d in dirs {
            for (si, di) in s.iter_mut().zip(d) {
                *si += di;
            }
        }
        for (a, _) in extra {
            s[0] += f64::from(a.x);
            s[1] += f64::from(a.y);
            s[2] += f64::from(a.z);
        }
        let n = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        if !(n > 1e-9) {
            return None;
        }
        let a = [s[0] / n, s[1] / n, s[2] / n];
        let ang = |d: [f64; 3]| {
            (a[0] * d[0] + a[1] * d[1] + a[2] * d[2])
                .clamp(-1.0, 1.0)
                .acos()
        };
        let mut half = 0.0f64;
        for d in dirs {
            half = half.max(ang(*d));
        }
        for (e, h) in extra {
            half = half.max(ang([f64::from(e.x), f64::from(e.y), f64::from(e.z)]) + h);
        }
        let half = (half + ANGLE_MARGIN).min(std::f64::consts::PI);
        Some(Self {
            axis: Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32),
            cos: half.cos() as f32,
            sin: half.sin() as f32,
        })
    }

    /// Half-angle (radians).
    fn half(&self) -> f64 {
        f64::from(self.sin).atan2(f64::from(self.cos))
    }
}

impl TileCones {
    /// The cones of a `width × height` camera whose `s²` sub-sample
    /// directions per pixel (row-major by pixel, NaN outside the field of
    /// view) are `dirs`.
    pub fn new(width: usize, height: usize, s: usize, dirs: &[Vec3]) -> Self {
        let n = s * s;
        let tile = TILE;
        let tiles_x = width.div_ceil(tile);
        let tiles_y = height.div_ceil(tile);
        let tiles: Vec<Option<Cone>> = (0..tiles_x * tiles_y)
            .into_par_iter()
            .map(|t| {
                let (tx, ty) = (t % tiles_x, t / tiles_x);
                let mut ds = Vec::with_capacity(tile * tile * n);
                for y in ty * tile..((ty + 1) * tile).min(height) {
                    for x in tx * tile..((tx + 1) * tile).min(width) {
                        let i = y * width + x;
                        for d in &dirs[i * n..(i + 1) * n] {
                            if !d.x.is_nan() {
                                let (x, y, z) = (f64::from(d.x), f64::from(d.y), f64::from(d.z));
                                let l = (x * x + y * y + z * z).sqrt();
                                ds.push([x / l, y / l, z / l]);
                            }
                        }
                    }
                }
                if ds.is_empty() {
                    None
                } else {
                    Cone::around(&ds, &[])
                }
            })
            .collect();
        let coarse_x = tiles_x.div_ceil(COARSE);
        let coarse_y = tiles_y.div_ceil(COARSE);
        let coarse = (0..coarse_x * coarse_y)
            .map(|c| {
                let (cx, cy) = (c % coarse_x, c / coarse_x);
                let mut sub = Vec::new();
                for ty in cy * COARSE..((cy + 1) * COARSE).min(tiles_y) {
                    for tx in cx * COARSE..((cx + 1) * COARSE).min(tiles_x) {
                        if let Some(c) = tiles[ty * tiles_x + tx] {
                            sub.push((c.axis, c.half()));
                        }
                    }
                }
                if sub.is_empty() {
                    None
                } else {
                    Cone::around(&[], &sub)
                }
            })
            .collect();
        Self {
            tile,
            tiles_x,
            tiles_y,
            tiles,
            coarse_x,
            coarse,
        }
    }

    /// The tile of pixel `(x, y)` (tiles are always [`TILE`] pixels a
    /// side: a shift, not the division by a run-time value it was).
    #[inline]
    pub fn tile_of(&self, x: usize, y: usize) -> usize {
        debug_assert_eq!(self.tile, TILE);
        (y / TILE) * self.tiles_x + x / TILE
    }
}

/// A culling sphere seen from the camera centre: the unit direction of its
/// centre, the cosine and sine of its angular radius, and the lower bound
/// of the distance (metres) of its points.
type Seen = (Vec3, f32, f32, f32);

/// A sphere seen from `origin`, or `None` when `origin` lies inside.
#[inline]
fn seen(s: &CullSphere, origin: Vec3) -> Option<Seen> {
    let v = s.center - origin;
    let d = v.length();
    if d <= s.radius {
        return None;
    }
    let sin = s.radius / d;
    let cos = (1.0 - sin * sin).max(0.0).sqrt();
    // The bound, lowered by more than the rounding of `d` and of a hit's `t`.
    Some((v / d, cos, sin, d - s.radius - 1e-3 - 1e-5 * d))
}

/// Whether cone `c` (axis `a` in the world) meets the sphere seen in
/// direction `u` with angular radius `(cos_s, sin_s)`: the angle between the
/// axes is at most the sum of the half-angles (with a small slack).
#[inline]
fn meets(a: Vec3, c: &Cone, u: Vec3, cos_s: f32, sin_s: f32) -> bool {
    // cos(α + β); α + β ≥ π when it falls to −1 or below.
    let lim = c.cos * cos_s - c.sin * sin_s;
    a.dot(u) >= lim - 1e-5
}

/// One frame's candidate lists of a camera's tiles.
#[derive(Clone, Debug, Default)]
pub struct FrameCandidates {
    /// `starts[t]..starts[t + 1]` indexes tile `t`'s candidates in `items`.
    pub starts: Vec<u32>,
    /// `(distance lower bound, object)`, sorted by the bound per tile.
    pub items: Vec<(f32, u32)>,
}

impl FrameCandidates {
    /// The candidates of the tiles of `cones` (rig frame, rotated by `r`
    /// into the world) for the camera centre `origin` (world).
    pub fn build(world: &World, cones: &TileCones, r: &Mat3, origin: Vec3) -> Self {
        let spheres = world.culling_spheres();
        // Each sphere as seen from the camera; `None` ones hold the origin.
        let views: Vec<(Option<Seen>, u32)> = spheres
            .iter()
            .map(|s| (seen(s, origin), s.object))
            .collect();
        let coarse: Vec<Vec<usize>> = cones
            .coarse
            .par_iter()
            .map(|c| match c {
                None => Vec::new(),
                Some(c) => {
                    let a = *r * c.axis;
                    (0..views.len())
                        .filter(|&i| match views[i].0 {
                            None => true,
                            Some((u, cs, sn, _)) => meets(a, c, u, cs, sn),
                        })
                        .collect()
                }
            })
            .collect();
        let lists: Vec<Vec<(f32, u32)>> = cones
            .tiles
            .par_iter()
            .enumerate()
            .map(|(t, c)| {
                let Some(c) = c else {
                    return Vec::new();
                };
                let (tx, ty) = (t % cones.tiles_x, t / cones.tiles_x);
                let parent = &coarse[(ty / COARSE) * cones.coarse_x + tx / COARSE];
                let a = *r * c.axis;
                let mut list: Vec<(f32, u32)> = Vec::with_capacity(parent.len());
                for &i in parent {
                    let (v, object) = views[i];
                    let lb = match v {
                        None => 0.0,
                        Some((u, cs, sn, lb)) => {
                            if !meets(a, c, u, cs, sn) {
                                continue;
                            }
                            lb
                        }
                    };
                    list.push((lb.max(0.0), object));
                }
                list.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
                // Keep each object's first (smallest) bound.
                let mut out: Vec<(f32, u32)> = Vec::with_capacity(list.len());
                for e in list {
                    if !out.iter().any(|o| o.1 == e.1) {
                        out.push(e);
                    }
                }
                out
            })
            .collect();
        let mut starts = Vec::with_capacity(lists.len() + 1);
        let mut items = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        starts.push(0);
        for l in lists {
            items.extend_from_slice(&l);
            starts.push(items.len() as u32);
        }
        Self { starts, items }
    }

    /// Tile `t`'s candidates.
    #[inline]
    pub fn tile(&self, t: usize) -> &[(f32, u32)] {
        &self.items[self.starts[t] as usize..self.starts[t + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::default_rig;
    use crate::sim::grid::BUNDLE;
    use crate::sim::rays::RigRays;
    use crate::sim::render::pose_f32;
    use crate::sim::rigs::scaled;
    use crate::sim::scenes::{build, SceneKind, SceneParams};
    use crate::sim::shape::Ray;

    /// Every valid pixel of a small rig (the default one at 1/8 scale), in
    /// several poses of every scene: the candidate lists give exactly the
    /// grid walk's hits.
    #[test]
    fn candidate_lists_find_the_grid_walks_hits() {
        let rig = scaled(&default_rig(), 0.125).unwrap().rig().unwrap();
        let rays = RigRays::new(&rig, 2);
        let (mut checked, mut hits, mut ties) = (0usize, 0usize, 0usize);
        for kind in [SceneKind::Urban, SceneKind::Indoor, SceneKind::Things] {
            let ties_before = ties;
            let scene = build(&SceneParams::new(kind, 4));
            let world = &scene.world;
            for sigma in [0.0, 3.7, 11.0, 26.5] {
                let pose = scene.route.pose_at(sigma, false);
                let (r, t) = pose_f32(&pose);
                for cam in &rays.cameras {
                    let origin = r * cam.origin + t;
                    let cands = FrameCandidates::build(world, &cam.cones, &r, origin);
                    for y in 0..cam.height {
                        for x in 0..cam.width {
                            let i = y * cam.width + x;
                            let sub: Vec<Ray> = cam.dirs[i * 4..i * 4 + 4]
                                .iter()
                                .filter(|d| !d.x.is_nan())
                                .map(|d| Ray::new(origin, r * *d))
                                .collect();
                            if sub.is_empty() {
                                continue;
                            }
                            let (mut a, mut b) = ([None; BUNDLE], [None; BUNDLE]);
                            world.cast_bundle(&sub, &mut a);
                            let list = cands.tile(cam.cones.tile_of(x, y));
                            world.cast_candidates(&sub, list, &mut b);
                            let key = |h: &Option<crate::sim::world::Hit>| {
                                h.map(|h| (h.t.to_bits(), h.object, h.face))
                            };
                            for j in 0..sub.len() {
                                let (ka, kb) = (key(&a[j]), key(&b[j]));
                                // The same distance always; another object
                                // (or face) only at an exact tie, where two
                                // surfaces meet at the hit point.
                                assert_eq!(
                                    ka.map(|k| k.0),
                                    kb.map(|k| k.0),
                                    "{kind} σ {sigma} px {x},{y}"
                                );
                                ties += usize::from(ka != kb);
                                checked += 1;
                                hits += usize::from(a[j].is_some());
                            }
                        }
                    }
                }
            }
            println!(
                "{kind}: {} exact ties named another object",
                ties - ties_before
            );
        }
        assert!(hits * 2 > checked, "{hits} of {checked}");
        assert!(ties * 1000 <= checked, "{ties} ties of {checked}");
        println!("{checked} rays, {hits} hits, {ties} exact ties named another object");
    }
}
