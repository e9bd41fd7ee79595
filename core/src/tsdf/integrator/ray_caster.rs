//! 3D digital differential analyser (Amanatides & Woo, 1987): the voxels a
//! segment passes through, in order.

use crate::math::floor_f32;

/// Iterator over the global voxel indices that the segment from `start` to
/// `end` crosses (coordinates in voxel units, i.e. metres divided by the
/// voxel size; voxel `g` is the unit cube at `g`), from the voxel of
/// `start` to the voxel of `end`, each 6-connected to the previous one.
#[derive(Clone, Debug)]
pub struct RayWalk {
    cur: [i32; 3],
    step: [i32; 3],
    t_max: [f32; 3],
    t_delta: [f32; 3],
    remaining: u32,
}

impl RayWalk {
    /// The walk from `start` to `end` (voxel units), emitting at most
    /// `max_voxels` voxels (a guard against absurd input; a segment of
    /// length `L` voxel units crosses at most `⌈√3·L⌉ + 3`).
    pub fn new(start: [f32; 3], end: [f32; 3], max_voxels: u32) -> Self {
        let mut cur = [0i32; 3];
        let mut step = [0i32; 3];
        let mut t_max = [f32::INFINITY; 3];
        let mut t_delta = [f32::INFINITY; 3];
        let mut manhattan: u64 = 0;
        for k in 0..3 {
            let s = floor_f32(start[k]);
            let e = floor_f32(end[k]);
            cur[k] = s as i32;
            let end_k = e as i32;
            manhattan += (end_k as i64 - cur[k] as i64).unsigned_abs();
            let d = end[k] - start[k];
            if d > 0.0 {
                step[k] = 1;
                t_delta[k] = 1.0 / d;
                t_max[k] = (s + 1.0 - start[k]) / d;
            } else if d < 0.0 {
                step[k] = -1;
                t_delta[k] = -1.0 / d;
                t_max[k] = (start[k] - s) / -d;
            }
        }
        let remaining = if start.iter().chain(end.iter()).all(|c| c.is_finite()) {
            (manhattan + 1).min(max_voxels as u64) as u32
        } else {
            0
        };
        Self {
            cur,
            step,
            t_max,
            t_delta,
            remaining,
        }
    }

    /// The walk's state before its first voxel: the first voxel, the step
    /// (±1 or 0) and the `t_max`, `t_delta` (fractions of the segment) per
    /// axis, and how many voxels it emits. [`Iterator::next`] emits the
    /// current voxel, then steps the axis of the smallest `t_max` (ties
    /// broken as written there); the lean walk of `RayCaster::cast`
    /// repeats it step for step.
    #[inline]
    pub(crate) fn parts(&self) -> ([i32; 3], [i32; 3], [f32; 3], [f32; 3], u32) {
        (
            self.cur,
            self.step,
            self.t_max,
            self.t_delta,
            self.remaining,
        )
    }
}

impl Iterator for RayWalk {
    type Item = [i32; 3];

    #[inline]
    fn next(&mut self) -> Option<[i32; 3]> {
        if self.remaining == 0 {
            return None;
        }
        let out = self.cur;
        self.remaining -= 1;
        if self.remaining > 0 {
            let k = if self.t_max[0] < self.t_max[1] {
                if self.t_max[0] < self.t_max[2] {
                    0
                } else {
                    2
                }
            } else if self.t_max[1] < self.t_max[2] {
                1
            } else {
                2
            };
            // An axis with no motion has t_max = ∞ and is never chosen while
            // steps remain (those come from axes that move).
            self.cur[k] = self.cur[k].wrapping_add(self.step[k]);
            self.t_max[k] += self.t_delta[k];
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn collect(a: [f32; 3], b: [f32; 3]) -> heapless::Vec<[i32; 3], 256> {
        let mut v = heapless::Vec::new();
        for g in RayWalk::new(a, b, 1000) {
            v.push(g).unwrap();
        }
        v
    }

    #[test]
    fn axis_aligned_and_reversed() {
        let v = collect([0.5, 0.5, 0.5], [3.5, 0.5, 0.5]);
        assert_eq!(&v[..], &[[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]);
        let v = collect([0.5, -0.5, 0.5], [0.5, -3.2, 0.5]);
        assert_eq!(&v[..], &[[0, -1, 0], [0, -2, 0], [0, -3, 0], [0, -4, 0]]);
    }

    #[test]
    fn diagonal_is_connected_and_covers_the_segment() {
        let a = [0.3, -1.7, 2.2];
        let b = [7.9, 3.1, -4.6];
        let v = collect(a, b);
        assert_eq!(v[0], [0, -2, 2]);
        assert_eq!(*v.last().unwrap(), [7, 3, -5]);
        for w in v.windows(2) {
            let d: i32 = (0..3).map(|k| (w[1][k] - w[0][k]).abs()).sum();
            assert_eq!(d, 1);
        }
        // Every sample point of the segment lies in a visited voxel.
        for i in 0..=1000 {
            let t = i as f32 / 1000.0;
            let p = [0, 1, 2].map(|k| libm::floorf(a[k] + t * (b[k] - a[k])) as i32);
            assert!(v.contains(&p), "{p:?} missed");
        }
    }

    #[test]
    fn non_finite_input_gives_nothing() {
        assert_eq!(
            RayWalk::new([f32::NAN, 0.0, 0.0], [1.0, 1.0, 1.0], 100).count(),
            0
        );
        assert_eq!(RayWalk::new([0.0; 3], [1e30, 0.0, 0.0], 100).count(), 100);
    }
}
