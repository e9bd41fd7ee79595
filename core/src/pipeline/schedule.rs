//! Which frame sets get a depth map.

/// Which frame sets the pipeline asks a depth map of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DepthSchedule {
    /// Every keyframe: the maps the odometry uses, the fewest that serve
    /// it. Known for certain only after the frame set is tracked; the
    /// pipeline asks ahead, before the tracking, where the odometry expects
    /// a keyframe from its motion ([`Odometry::keyframe_expected`]), so
    /// the depth runs beside the tracking too (a frame set that then does
    /// not become a keyframe still has its map fused).
    ///
    /// [`Odometry::keyframe_expected`]: crate::vo::odometry::Odometry::keyframe_expected
    Keyframes,
    /// Every `k`-th frame set (the first, then `k`, `2k`, …), known before
    /// the frame set is tracked, so an asynchronous estimator works beside
    /// the whole odometry; `k = 1` is every frame set. `k = 0` is read as 1.
    Every(u32),
}

impl DepthSchedule {
    /// Frame set `frame` gets a map before it is tracked.
    pub fn before_tracking(&self, frame: u32) -> bool {
        match *self {
            Self::Keyframes => false,
            Self::Every(k) => frame % k.max(1) == 0,
        }
    }

    /// Frame set `frame`, tracked and found to be (or not to be) a
    /// keyframe, gets a map it does not have yet.
    pub fn after_tracking(&self, keyframe: bool) -> bool {
        match self {
            Self::Keyframes => keyframe,
            Self::Every(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_k_picks_multiples_of_k_from_the_first() {
        let s = DepthSchedule::Every(3);
        let picked: heapless::Vec<u32, 8> = (0..9).filter(|&f| s.before_tracking(f)).collect();
        assert_eq!(picked.as_slice(), &[0, 3, 6]);
        assert!(!s.after_tracking(true));
        assert!((0..5).all(|f| DepthSchedule::Every(0).before_tracking(f)));
    }

    #[test]
    fn keyframes_are_picked_after_tracking_only() {
        let s = DepthSchedule::Keyframes;
        assert!((0..5).all(|f| !s.before_tracking(f)));
        assert!(s.after_tracking(true));
        assert!(!s.after_tracking(false));
    }
}
