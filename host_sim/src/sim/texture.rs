//! Procedural materials: deterministic albedo patterns on surface
//! coordinates (metres) — multi-octave noise, facades with windows, bricks,
//! tiles, stripes, and the urban ground with its road markings.
//!
//! Every pattern is a pure function of the surface point, its face normal
//! and the scene's baked [`NoiseTexture`], so a test can look up the exact
//! value the renderer shaded. Albedo is in `[0, 1]`, already in display
//! (8-bit) space.

use super::noise::{floor_fast, NoiseTexture};
use glam::{Vec3, Vec4};
use serde::Serialize;

/// A cheap 32-bit integer hash of a lattice cell to `[0, 1)` (per-window,
/// per-tile variation).
#[inline]
pub fn cell_hash(a: i32, b: i32, seed: u32) -> f32 {
    let mut h = (a as u32).wrapping_mul(0x8da6_b343)
        ^ (b as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// The street layout the urban ground pattern paints: a closed loop whose
/// centreline is a rounded rectangle centred on the world origin in the xz
/// plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StreetLayout {
    /// Half extent of the centreline rectangle along x (metres).
    pub half_x: f32,
    /// Half extent along z (metres).
    pub half_z: f32,
    /// Corner radius of the centreline (metres).
    pub corner_radius: f32,
    /// Half width of the carriageway (metres).
    pub road_half_width: f32,
    /// Width of each sidewalk (metres).
    pub sidewalk_width: f32,
}

impl StreetLayout {
    /// Signed distance (metres) from the ground point `(x, z)` to the loop's
    /// centreline: negative inside the loop (towards the central block).
    #[inline]
    pub fn centreline_distance(&self, x: f32, z: f32) -> f32 {
        let qx = x.abs() - (self.half_x - self.corner_radius);
        let qz = z.abs() - (self.half_z - self.corner_radius);
        let outside = (qx.max(0.0) * qx.max(0.0) + qz.max(0.0) * qz.max(0.0)).sqrt();
        outside + qx.max(qz).min(0.0) - self.corner_radius
    }

    /// [`StreetLayout::centreline_distance`] of 4 points `(x, z)` at once
    /// (the same operations per lane).
    #[inline]
    pub fn centreline_distance4(&self, x: Vec4, z: Vec4) -> Vec4 {
        let qx = x.abs() - Vec4::splat(self.half_x - self.corner_radius);
        let qz = z.abs() - Vec4::splat(self.half_z - self.corner_radius);
        let (mx, mz) = (qx.max(Vec4::ZERO), qz.max(Vec4::ZERO));
        let outside = sqrt4(mx * mx + mz * mz);
        outside + qx.max(qz).min(Vec4::ZERO) - Vec4::splat(self.corner_radius)
    }

    /// Length of the centreline loop (metres).
    pub fn loop_length(&self) -> f64 {
        let (a, b, r) = (
            f64::from(self.half_x),
            f64::from(self.half_z),
            f64::from(self.corner_radius),
        );
        4.0 * (a - r) + 4.0 * (b - r) + std::f64::consts::TAU * r
    }
}

/// The pattern of a [`Material`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Pattern {
    /// Plain multi-octave noise.
    Noise,
    /// A building facade: a grid of windows, `bay` metres wide and `floor`
    /// metres high per window cell, counted from the ground at `y = ground_y`;
    /// a taller shop-window storey at the bottom. Horizontal faces get noise.
    Facade {
        /// Window cell width (metres).
        bay: f32,
        /// Storey height (metres).
        floor: f32,
        /// Window width as a fraction of the bay.
        win_w: f32,
        /// Window height as a fraction of the storey.
        win_h: f32,
        /// Ground height (world y, metres, y down).
        ground_y: f32,
    },
    /// Running-bond bricks of `w × h` metres with mortar joints.
    Bricks {
        /// Brick width (metres).
        w: f32,
        /// Brick height (metres).
        h: f32,
    },
    /// Square tiles of `size` metres with grout lines.
    Tiles {
        /// Tile size (metres).
        size: f32,
    },
    /// Stripes along u of `period` metres.
    Stripes {
        /// Period (metres).
        period: f32,
    },
    /// The urban ground: asphalt with double yellow centre lines and white
    /// edge lines, kerbs, tiled sidewalks, concrete beyond.
    StreetGround(StreetLayout),
    /// A garage floor: concrete with parking bay lines every `bay` metres
    /// along x in bands `|z| > lane` (metres).
    GarageFloor {
        /// Bay width (metres).
        bay: f32,
        /// Half width of the central driving lane (metres).
        lane: f32,
    },
}

/// A material: a pattern with its brightness, contrast and noise settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Material {
    /// The pattern.
    pub pattern: Pattern,
    /// Mean albedo of the base surface, `[0, 1]`.
    pub base: f32,
    /// Noise contrast (0: flat, 1: strong).
    pub contrast: f32,
    /// Noise period in metres (size of one noise tile).
    pub noise_period: f32,
    /// Offset into the noise (texels) so objects differ.
    pub offset: [f32; 2],
    /// Seed of per-cell variation.
    pub seed: u32,
}

impl Material {
    /// A plain noise material.
    pub fn noise(base: f32, contrast: f32, noise_period: f32, seed: u32) -> Self {
        Self {
            pattern: Pattern::Noise,
            base,
            contrast,
            noise_period,
            offset: [(seed % 997) as f32 * 7.31, (seed % 389) as f32 * 13.7],
            seed,
        }
    }

    /// This material with another pattern.
    pub fn with(mut self, pattern: Pattern) -> Self {
        self.pattern = pattern;
        self
    }

    /// Whether [`Material::albedo_with`] reads the surface coordinates
    /// `(u, v)` (the facade, brick, tile and stripe patterns); the others
    /// depend on the point, the normal and the noise only.
    #[inline]
    pub fn uses_uv(&self) -> bool {
        matches!(
            self.pattern,
            Pattern::Facade { .. }
                | Pattern::Bricks { .. }
                | Pattern::Tiles { .. }
                | Pattern::Stripes { .. }
        )
    }

    /// The albedo at surface coordinates `(u, v)` (metres) of the point `p`
    /// (world, metres) with outward normal `n`.
    #[inline]
    pub fn albedo(&self, noise: &NoiseTexture, u: f32, v: f32, p: Vec3, n: Vec3) -> f32 {
        let (coarse, fine) = self.grain_at(noise, u, v);
        self.albedo_with(coarse, fine, u, v, p, n)
    }

    /// The material's two noise lookups (coarse, fine) at surface
    /// coordinates `(u, v)` (metres).
    #[inline]
    pub fn grain_at(&self, noise: &NoiseTexture, u: f32, v: f32) -> (f32, f32) {
        let [(cx, cy), (fx, fy)] = self.grain_texels(noise, u, v);
        (noise.sample(cx, cy), noise.sample(fx, fy))
    }

    /// The texel coordinates of [`Material::grain_at`]'s coarse and fine
    /// lookups at `(u, v)`.
    #[inline(always)]
    fn grain_texels(&self, noise: &NoiseTexture, u: f32, v: f32) -> [(f32, f32); 2] {
        let size = noise.size() as f32;
        let k = size / self.noise_period;
        [
            (u * k + self.offset[0], v * k + self.offset[1]),
            (u * k * 4.0 + self.offset[1], v * k * 4.0 + self.offset[0]),
        ]
    }

    /// Prefetches the texels of [`Material::grain_at`] at `(u, v)` (see
    /// [`NoiseTexture::prefetch`]; no effect on any value).
    #[inline(always)]
    pub fn prefetch_grain(&self, noise: &NoiseTexture, u: f32, v: f32) {
        for (x, y) in self.grain_texels(noise, u, v) {
            noise.prefetch(x, y);
        }
    }

    /// [`Material::albedo`] with its noise lookups `(coarse, fine)` given
    /// (from [`Material::grain_at`], possibly at another point).
    #[inline]
    pub fn albedo_with(&self, coarse: f32, fine: f32, u: f32, v: f32, p: Vec3, n: Vec3) -> f32 {
        let (grain, surface) = self.grain_and_surface(coarse, fine);
        let a = match self.pattern {
            Pattern::Noise => surface,
            Pattern::Facade {
                bay,
                floor,
                win_w,
                win_h,
                ground_y,
            } => {
                if n.y.abs() > 0.5 {
                    surface
                } else {
                    let height = ground_y - p.y;
                    let shop = 4.0;
                    if height < shop {
                        // Shop storey: large dark windows between pillars.
                        let cu = u / (bay * 2.0);
                        let fu = cu - floor_fast(cu);
                        if height > 0.4 && height < shop - 0.6 && fu > 0.12 && fu < 0.88 {
                            let h = cell_hash(floor_fast(cu) as i32, -1, self.seed);
                            0.12 + 0.25 * h + 0.25 * coarse
                        } else {
                            surface * 0.8
                        }
                    } else {
                        let cu = u / bay;
                        let cv = (height - shop) / floor;
                        let (iu, iv) = (floor_fast(cu), floor_fast(cv));
                        let (fu, fv) = (cu - iu, cv - iv);
                        let mu = 0.5 * (1.0 - win_w);
                        let mv = 0.5 * (1.0 - win_h);
                        if fu > mu && fu < 1.0 - mu && fv > mv && fv < 1.0 - mv {
                            let h = cell_hash(iu as i32, iv as i32, self.seed);
                            // Glass: dark, some reflect the sky; a frame bar.
                            let bar = (fu - 0.5).abs() < 0.02 || (fv - 0.62).abs() < 0.025;
                            if bar {
                                surface * 0.55
                            } else {
                                0.1 + 0.5 * h * h + 0.25 * (fine - 0.5) + 0.3 * (coarse - 0.5)
                            }
                        } else if (fv > 1.0 - mv) && fv < 1.0 - mv + 0.05 {
                            surface * 1.2 // sill
                        } else {
                            surface
                        }
                    }
                }
            }
            Pattern::Bricks { w, h } => {
                let row = floor_fast(v / h);
                let shift = if (row as i32) & 1 == 1 { 0.5 } else { 0.0 };
                let cu = u / w + shift;
                let col = floor_fast(cu);
                let (fu, fv) = (cu - col, v / h - row);
                let mortar_u = 0.02 / w;
                let mortar_v = 0.02 / h;
                if fu < mortar_u || fv < mortar_v {
                    0.75 * self.base + 0.1
                } else {
                    surface * (0.8 + 0.4 * cell_hash(col as i32, row as i32, self.seed))
                }
            }
            Pattern::Tiles { size } => tiles(surface, u, v, size, self.seed),
            Pattern::Stripes { period } => {
                let f = u / period - floor_fast(u / period);
                if f < 0.5 {
                    surface
                } else {
                    surface * 0.45
                }
            }
            Pattern::StreetGround(layout) => self.street(
                &layout,
                grain,
                fine,
                surface,
                layout.centreline_distance(p.x, p.z),
                p,
            ),
            Pattern::GarageFloor { bay, lane } => {
                let line = {
                    let f = p.x / bay - floor_fast(p.x / bay);
                    p.z.abs() > lane && p.z.abs() < lane + 5.0 && !(0.04..=0.96).contains(&f)
                };
                if line || (p.z.abs() - lane).abs() < 0.06 {
                    0.8
                } else {
                    surface
                }
            }
        };
        a.clamp(0.0, 1.0)
    }
}

impl Material {
    /// The combined grain (about `[−0.5, 0.5]`) of the noise lookups
    /// `(coarse, fine)` and the plain surface albedo it gives.
    #[inline(always)]
    fn grain_and_surface(&self, coarse: f32, fine: f32) -> (f32, f32) {
        let grain = 0.65 * coarse + 0.35 * fine - 0.5;
        (grain, self.base * (1.0 + self.contrast * 2.0 * grain))
    }

    /// The street ground's albedo (before [`Material::albedo_with`]'s final
    /// clamp) at `p`, whose signed centreline distance is `d` (metres).
    #[inline(always)]
    fn street(
        &self,
        layout: &StreetLayout,
        grain: f32,
        fine: f32,
        surface: f32,
        d: f32,
        p: Vec3,
    ) -> f32 {
        let ad = d.abs();
        let rw = layout.road_half_width;
        if ad < rw {
            // Asphalt.
            let asphalt = 0.34 * (1.0 + 0.9 * grain) + 0.04 * (fine - 0.5);
            if (0.08..0.2).contains(&ad) {
                0.62 + 0.1 * grain // yellow lines, grey
            } else if ad > rw - 0.45 && ad < rw - 0.3 {
                0.8 + 0.1 * grain // white edge line
            } else {
                asphalt
            }
        } else if ad < rw + 0.3 {
            0.72 + 0.2 * grain // kerb stones
        } else if ad < rw + layout.sidewalk_width {
            tiles(0.62 * (1.0 + 0.8 * grain), p.x, p.z, 0.75, self.seed)
        } else {
            surface
        }
    }

    /// [`Material::albedo_with`] at the 4 points `ps` of a
    /// [`Pattern::StreetGround`] material with the shared noise lookups
    /// `(coarse, fine)`, the centreline distances taken 4-wide (the same
    /// operations per lane, so the same values); `None` for other patterns.
    #[inline]
    pub fn street_albedo4(&self, coarse: f32, fine: f32, ps: &[Vec3; 4]) -> Option<[f32; 4]> {
        let Pattern::StreetGround(layout) = self.pattern else {
            return None;
        };
        let (grain, surface) = self.grain_and_surface(coarse, fine);
        let x = Vec4::new(ps[0].x, ps[1].x, ps[2].x, ps[3].x);
        let z = Vec4::new(ps[0].z, ps[1].z, ps[2].z, ps[3].z);
        let d = layout.centreline_distance4(x, z).to_array();
        Some(std::array::from_fn(|j| {
            self.street(&layout, grain, fine, surface, d[j], ps[j])
                .clamp(0.0, 1.0)
        }))
    }
}

/// The correctly rounded square root of each lane (`f32::sqrt` per lane).
#[inline(always)]
fn sqrt4(x: Vec4) -> Vec4 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128, _mm_sqrt_ps};
        // SAFETY: SSE is part of the x86-64 baseline.
        Vec4::from(unsafe { _mm_sqrt_ps(__m128::from(x)) })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let a = x.to_array();
        Vec4::new(a[0].sqrt(), a[1].sqrt(), a[2].sqrt(), a[3].sqrt())
    }
}

#[inline]
fn tiles(surface: f32, u: f32, v: f32, size: f32, seed: u32) -> f32 {
    let (cu, cv) = (u / size, v / size);
    let (iu, iv) = (floor_fast(cu), floor_fast(cv));
    let (fu, fv) = (cu - iu, cv - iv);
    let g = 0.025 / size;
    if fu < g || fv < g {
        surface * 0.55
    } else {
        surface * (0.85 + 0.3 * cell_hash(iu as i32, iv as i32, seed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 m × 60 m loop with 10 m corner arcs.
    fn test_layout() -> StreetLayout {
        StreetLayout {
            half_x: 50.0,
            half_z: 30.0,
            corner_radius: 10.0,
            road_half_width: 5.0,
            sidewalk_width: 3.0,
        }
    }

    #[test]
    fn street_albedo4_gives_the_bits_of_albedo_with() {
        let l = test_layout();
        let m = Material::noise(0.5, 0.4, 3.0, 7).with(Pattern::StreetGround(l));
        let mut h = 1u32;
        let mut next = || {
            h = h.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (h >> 8) as f32 / 16_777_216.0
        };
        let mut kinds = [0usize; 5];
        for _ in 0..20_000 {
            let (coarse, fine) = (next(), next());
            let ps: [Vec3; 4] = std::array::from_fn(|_| {
                Vec3::new(120.0 * next() - 60.0, 1.6, 80.0 * next() - 40.0)
            });
            let got = m.street_albedo4(coarse, fine, &ps).unwrap();
            for (p, g) in ps.iter().zip(got) {
                let want = m.albedo_with(coarse, fine, 0.0, 0.0, *p, Vec3::NEG_Y);
                assert_eq!(g.to_bits(), want.to_bits(), "{p}");
                let ad = l.centreline_distance(p.x, p.z).abs();
                let kind = [0.2, 4.55, 5.0, 5.3, 8.0].iter().position(|&b| ad < b);
                kinds[kind.unwrap_or(4)] += 1;
            }
        }
        // Every zone of the pattern (lines, asphalt, kerb, sidewalk, beyond) was met.
        assert!(kinds.iter().all(|&k| k > 0), "{kinds:?}");
        assert!(Material::noise(0.5, 0.4, 3.0, 7)
            .street_albedo4(0.5, 0.5, &[Vec3::ZERO; 4])
            .is_none());
    }

    #[test]
    fn loop_distance_is_zero_on_the_centreline() {
        let l = test_layout();
        assert!(l.centreline_distance(50.0, 0.0).abs() < 1e-5);
        assert!(l.centreline_distance(0.0, -30.0).abs() < 1e-5);
        assert!((l.centreline_distance(0.0, 0.0) + 30.0).abs() < 1e-5);
        // Corner arc: centre (40, 20), radius 10.
        let a = 0.7f32;
        assert!(
            l.centreline_distance(40.0 + 10.0 * a.cos(), 20.0 + 10.0 * a.sin())
                .abs()
                < 1e-4
        );
        let expect = 4.0 * 40.0 + 4.0 * 20.0 + std::f64::consts::TAU * 10.0;
        assert!((l.loop_length() - expect).abs() < 1e-9);
    }
}
