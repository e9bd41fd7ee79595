//! The odometry's landmarks: points in the world with the descriptor of the
//! feature that made them, in a fixed-capacity slot store.
//!
//! Tracks and keyframe observations refer to a landmark by its slot
//! ([`LandmarkId`]). A slot is freed when nothing refers to it any more
//! (the odometry counts references), and reused by the next landmark; the
//! store never grows past its capacity `M`, and a full store is an error the
//! odometry reports (it then makes fewer landmarks), not a panic.

use nalgebra::Vector3;

/// Slot of a landmark in a [`Landmarks`] store.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct LandmarkId(pub u32);

/// Where a landmark's position came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LandmarkOrigin {
    /// The 360° depth map along the feature's ray (ROVO+).
    Depth,
    /// Triangulated between two cameras of the rig (inter-view match).
    InterView,
    /// Triangulated between two poses of one camera (a KLT track).
    Temporal,
}

/// A point of the map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landmark {
    /// Position in the world frame, metres.
    pub point: Vector3<f64>,
    /// How the position was found.
    pub origin: LandmarkOrigin,
    /// Number of tracks and keyframe observations that refer to it.
    pub references: u32,
}

/// The store is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LandmarksFull;

/// Up to `M` landmarks in stable slots.
#[derive(Clone, Debug)]
pub struct Landmarks<const M: usize> {
    slots: heapless::Vec<Option<Landmark>, M>,
    free: heapless::Vec<u32, M>,
    live: usize,
}

impl<const M: usize> Default for Landmarks<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const M: usize> Landmarks<M> {
    /// An empty store.
    pub const fn new() -> Self {
        Self {
            slots: heapless::Vec::new(),
            free: heapless::Vec::new(),
            live: 0,
        }
    }

    /// Number of live landmarks.
    pub fn len(&self) -> usize {
        self.live
    }

    /// `true` without landmarks.
    pub fn is_empty(&self) -> bool {
        self.live == 0
    }

    /// Removes every landmark.
    pub fn clear(&mut self) {
        self.slots.clear();
        self.free.clear();
        self.live = 0;
    }

    /// Adds a landmark with no references yet.
    pub fn insert(
        &mut self,
        point: Vector3<f64>,
        origin: LandmarkOrigin,
    ) -> Result<LandmarkId, LandmarksFull> {
        let landmark = Landmark {
            point,
            origin,
            references: 0,
        };
        let id = if let Some(slot) = self.free.pop() {
            if let Some(s) = self.slots.get_mut(slot as usize) {
                *s = Some(landmark);
            }
            slot
        } else {
            let slot = self.slots.len() as u32;
            self.slots.push(Some(landmark)).map_err(|_| LandmarksFull)?;
            slot
        };
        self.live += 1;
        Ok(LandmarkId(id))
    }

    /// The landmark in slot `id`, if live.
    pub fn get(&self, id: LandmarkId) -> Option<&Landmark> {
        self.slots.get(id.0 as usize).and_then(Option::as_ref)
    }

    /// The landmark in slot `id` for changing, if live.
    pub fn get_mut(&mut self, id: LandmarkId) -> Option<&mut Landmark> {
        self.slots.get_mut(id.0 as usize).and_then(Option::as_mut)
    }

    /// Counts one more reference to `id`.
    pub fn retain(&mut self, id: LandmarkId) {
        if let Some(l) = self.get_mut(id) {
            l.references += 1;
        }
    }

    /// Drops one reference to `id`; the landmark is removed with its last.
    pub fn release(&mut self, id: LandmarkId) {
        let Some(l) = self.get_mut(id) else { return };
        l.references = l.references.saturating_sub(1);
        if l.references == 0 {
            if let Some(s) = self.slots.get_mut(id.0 as usize) {
                *s = None;
            }
            // Capacity: `free` holds at most as many slots as `slots`.
            let _ = self.free.push(id.0);
            self.live -= 1;
        }
    }

    /// Live landmarks with their ids.
    pub fn iter(&self) -> impl Iterator<Item = (LandmarkId, &Landmark)> {
        self.slots
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.as_ref().map(|l| (LandmarkId(i as u32), l)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_reused_after_the_last_reference_goes() {
        let mut s = Landmarks::<2>::new();
        let a = s.insert(Vector3::x(), LandmarkOrigin::Depth).unwrap();
        let b = s.insert(Vector3::y(), LandmarkOrigin::Temporal).unwrap();
        assert_eq!(
            s.insert(Vector3::z(), LandmarkOrigin::Depth),
            Err(LandmarksFull)
        );
        s.retain(a);
        s.retain(a);
        s.release(a);
        assert_eq!(s.len(), 2);
        s.release(a);
        assert_eq!(s.len(), 1);
        assert!(s.get(a).is_none());
        let c = s.insert(Vector3::z(), LandmarkOrigin::InterView).unwrap();
        assert_eq!(c, a);
        assert_eq!(s.get(b).unwrap().point, Vector3::y());
        assert_eq!(s.iter().count(), 2);
        s.release(LandmarkId(7)); // unknown: nothing happens
        s.clear();
        assert!(s.is_empty());
    }
}
