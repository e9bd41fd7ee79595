//! Smooth closed-loop trajectories: a rounded-rectangle route driven at a
//! fixed lateral offset (the lane), heading along the route (yaw changes in
//! the corners), with a little pitch, roll and vertical bobbing; optionally a
//! U-turn after one loop and a revisit in the opposite direction.
//!
//! Poses are `T_world_rig` (rig→world). World and rig frames are both y
//! down; the route lies in the plane `y = 0` (plus bobbing); yaw turns about
//! y; the rig's +z (camera 1's axis) points along the direction of travel.

use nalgebra::{UnitQuaternion, Vector3};
use omnislam_core::math::Se3;
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A closed route: the centreline of a rounded rectangle (half extents
/// `half_x`, `half_z`, corner radius `corner_radius`, metres, centred on the
/// world origin), driven `lane_offset` metres outside it (the central block
/// on the left); the revisit drives `lane_offset` inside it the other way.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoopRoute {
    /// Half extent along x (metres).
    pub half_x: f64,
    /// Half extent along z (metres).
    pub half_z: f64,
    /// Corner radius (metres), at most `min(half_x, half_z)`.
    pub corner_radius: f64,
    /// Lateral offset of the driving line from the centreline (metres).
    pub lane_offset: f64,
    /// Pitch amplitude (radians).
    pub pitch_amplitude: f64,
    /// Roll amplitude (radians).
    pub roll_amplitude: f64,
    /// Vertical bobbing amplitude (metres).
    pub bob_amplitude: f64,
}

/// Position `(x, z)` and unit tangent `(tx, tz)` at arc length `s` along a
/// rounded rectangle `(a, b, r)`, starting at `(a, −(b − r))` heading +z.
fn rounded_rect(a: f64, b: f64, r: f64, s: f64) -> ([f64; 2], [f64; 2]) {
    let (sa, sb) = (2.0 * (a - r), 2.0 * (b - r));
    let arc = FRAC_PI_2 * r;
    let total = 2.0 * (sa + sb) + 4.0 * arc;
    let mut s = s.rem_euclid(total);
    // Corner centres and straight sides, in order.
    let sides: [(f64, [f64; 2], [f64; 2]); 4] = [
        (sb, [a, -(b - r)], [0.0, 1.0]),
        (sa, [a - r, b], [-1.0, 0.0]),
        (sb, [-a, b - r], [0.0, -1.0]),
        (sa, [-(a - r), -b], [1.0, 0.0]),
    ];
    let centres = [
        [a - r, b - r],
        [-(a - r), b - r],
        [-(a - r), -(b - r)],
        [a - r, -(b - r)],
    ];
    for k in 0..4 {
        let (len, start, dir) = sides[k];
        if s < len {
            return ([start[0] + dir[0] * s, start[1] + dir[1] * s], dir);
        }
        s -= len;
        if s < arc || k == 3 {
            let th = k as f64 * FRAC_PI_2 + (s / arc.max(1e-12)).min(1.0) * FRAC_PI_2;
            let c = centres[k];
            return (
                [c[0] + r * th.cos(), c[1] + r * th.sin()],
                [-th.sin(), th.cos()],
            );
        }
        s -= arc;
    }
    unreachable!("arc length wraps into the loop")
}

impl LoopRoute {
    fn lane(&self, offset: f64) -> (f64, f64, f64) {
        (
            self.half_x + offset,
            self.half_z + offset,
            (self.corner_radius + offset).max(0.0),
        )
    }

    /// Length of one loop of the driving line (metres).
    pub fn loop_length(&self) -> f64 {
        let (a, b, r) = self.lane(self.lane_offset);
        4.0 * (a - r) + 4.0 * (b - r) + TAU * r
    }

    /// Position `(x, z)` and heading tangent at route arc length `sigma`
    /// (metres); with `revisit`, after one loop a U-turn and then the loop in
    /// the opposite direction on the other side of the centreline.
    pub fn ground_track(&self, sigma: f64, revisit: bool) -> ([f64; 2], [f64; 2]) {
        let len = self.loop_length();
        let d = self.lane_offset;
        if !revisit || sigma < len {
            let (a, b, r) = self.lane(d);
            return rounded_rect(a, b, r, sigma);
        }
        let uturn = PI * d.abs();
        let s = sigma - len;
        if s < uturn {
            // Semicircle about the centreline's start point, from the outer
            // lane (heading +z) to the inner one (heading −z).
            let c = [self.half_x, -(self.half_z - self.corner_radius)];
            let th = s / d.abs().max(1e-12);
            let pos = [c[0] + d * th.cos(), c[1] + d.abs() * th.sin()];
            let tan = [-d.signum() * th.sin(), th.cos()];
            return (pos, tan);
        }
        let (a, b, r) = self.lane(-d);
        let (pos, tan) = rounded_rect(a, b, r, -(s - uturn));
        (pos, [-tan[0], -tan[1]])
    }

    /// The rig pose `T_world_rig` at route arc length `sigma`.
    pub fn pose_at(&self, sigma: f64, revisit: bool) -> Se3 {
        let (p, t) = self.ground_track(sigma, revisit);
        let yaw = t[0].atan2(t[1]);
        let pitch = self.pitch_amplitude * (TAU * sigma / 37.0).sin();
        let roll = self.roll_amplitude * (TAU * sigma / 23.0 + 1.0).sin();
        let bob = self.bob_amplitude * (TAU * sigma / 11.0 + 0.4).sin();
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), pitch)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
        Se3::from_quaternion_translation(q, Vector3::new(p[0], bob, p[1]))
    }

    /// `frames` poses `step` metres apart along the route, with timestamps
    /// `i · dt` seconds: `(time, T_world_rig)`.
    pub fn poses(&self, frames: usize, step: f64, revisit: bool, dt: f64) -> Vec<(f64, Se3)> {
        (0..frames)
            .map(|i| (i as f64 * dt, self.pose_at(i as f64 * step, revisit)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn route() -> LoopRoute {
        LoopRoute {
            half_x: 50.0,
            half_z: 30.0,
            corner_radius: 10.0,
            lane_offset: 2.5,
            pitch_amplitude: 0.01,
            roll_amplitude: 0.01,
            bob_amplitude: 0.01,
        }
    }

    #[test]
    fn route_is_closed_continuous_and_heads_along_the_tangent() {
        let r = route();
        let len = r.loop_length();
        let mut prev = r.ground_track(0.0, false);
        let n = 4000;
        for i in 1..=n {
            let s = len * i as f64 / n as f64;
            let cur = r.ground_track(s, false);
            let step = ((cur.0[0] - prev.0[0]).powi(2) + (cur.0[1] - prev.0[1]).powi(2)).sqrt();
            assert!((step - len / n as f64).abs() < 1e-6, "jump at s = {s}");
            prev = cur;
        }
        let (a, b) = (r.ground_track(0.0, false), r.ground_track(len, false));
        assert!((a.0[0] - b.0[0]).abs() < 1e-9 && (a.0[1] - b.0[1]).abs() < 1e-9);
        // The rig's +z follows the tangent.
        let pose = r.pose_at(3.0, false);
        let z = pose.transform_vector(&Vector3::z());
        let (_, t) = r.ground_track(3.0, false);
        assert!((z.x - t[0]).abs() < 0.05 && (z.z - t[1]).abs() < 0.05);
    }

    #[test]
    fn revisit_is_continuous_and_opposite() {
        let r = route();
        let len = r.loop_length();
        let mut prev = r.ground_track(len - 0.5, true);
        for i in 0..200 {
            let s = len - 0.5 + i as f64 * 0.1;
            let cur = r.ground_track(s, true);
            let step = ((cur.0[0] - prev.0[0]).powi(2) + (cur.0[1] - prev.0[1]).powi(2)).sqrt();
            assert!(step < 0.11, "jump {step} at {s}");
            prev = cur;
        }
        // Later, back at the start area heading the other way.
        let (_, t0) = r.ground_track(1.0, false);
        let (p1, t1) = r.ground_track(len + PI * 2.5 + 0.0, true);
        assert!((p1[0] - 47.5).abs() < 1e-6);
        assert!(t0[0] * t1[0] + t0[1] * t1[1] < -0.99);
    }
}
