//! Blocks of `S × S × S` voxels and the integer indices that address them.

use super::voxel::Voxel;

/// Integer index of a block: block `b` covers the global voxel indices
/// `b·S … b·S + S − 1` along each axis (world frame).
pub type BlockIndex = [i32; 3];

/// Integer index of a voxel in the world grid: voxel `g` is the cube
/// `[g·v, (g+1)·v)` (v the voxel size, metres); its centre is `(g + ½)·v`.
pub type GlobalVoxelIndex = [i32; 3];

/// A carving update held once for every voxel of a block (lazy free
/// space): a frame that sees the whole block as free space adds its weight
/// here instead of updating each voxel. The voxels' values are those
/// stored, then this update applied with [`Voxel::update`] (see
/// [`Block::value`]); [`Block::materialise`] writes it into the voxels
/// before any voxel is updated on its own. Held per octant of a block.
///
/// Several frames' carves fold into one update: all carry the same far
/// value `distance` (δ, metres), so their running average is theirs in one
/// step with the summed weight, exactly while the voxels' weight stays
/// below `max_weight`. Past the cap the per-voxel average would weigh each
/// later frame as `w/(cap + w)` while the folded update weighs them all as
/// `Σw/(cap + Σw)`: for `Σw ≪ cap` the two differ by `O((Σw/cap)²)` of
/// `δ − d` (tested against the per-voxel update in this file).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FreeSpace {
    /// The far value every carve of this block writes (metres, `+δ`).
    pub distance: f32,
    /// Summed weight of the carves held (0: none held).
    pub weight: f32,
    /// Cap on a voxel's accumulated weight (the integrator's).
    pub max_weight: f32,
    /// Summed observation counts of the carves held (saturating).
    pub observations: u16,
    /// Frame stamp of the last carve held.
    pub stamp: u16,
}

impl FreeSpace {
    /// No carve held.
    pub const NONE: FreeSpace = FreeSpace {
        distance: 0.0,
        weight: 0.0,
        max_weight: 0.0,
        observations: 0,
        stamp: 0,
    };

    /// `true` when a carve is held.
    #[inline]
    pub fn is_held(&self) -> bool {
        self.weight > 0.0
    }

    /// `voxel` with the held carve applied.
    #[inline]
    pub fn apply(&self, voxel: &mut Voxel) {
        if self.is_held() {
            voxel.update(
                self.distance,
                self.weight,
                self.max_weight,
                self.observations,
                self.stamp,
            );
        }
    }
}

/// A cube of `S × S × S` voxels (`S` = 8 or 16 in practice), stored
/// `voxels[z][y][x]` by local index, with a carve held for each of its
/// eight octants ([`FreeSpace`], lazy free space) and what the incremental
/// mesher needs to know.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Block<const S: usize> {
    /// Which block of the world grid this is.
    pub index: BlockIndex,
    /// The voxels, `voxels[z][y][x]`, before the held carves `free`.
    pub voxels: [[[Voxel; S]; S]; S],
    /// The carve held for every voxel of each octant (index
    /// [`Block::octant`]): octant `o` holds the local indices whose
    /// component `k` is `≥ S/2` where bit `k` of `o` is set.
    pub free: [FreeSpace; 8],
    /// [`BlockStore::epoch`](super::BlockStore::epoch) of the last frame
    /// that changed this block (0: never): the incremental mesher re-meshes
    /// blocks changed since its last pass.
    pub changed: u32,
    /// Some voxel was given a negative distance (behind a surface): only
    /// then can a cell with a corner in this block hold a surface. Set by
    /// the integrators, never cleared (conservative).
    pub surface: bool,
}

impl<const S: usize> Block<S> {
    /// A block with every voxel unobserved (index 0, 0, 0): the value to fill
    /// a caller-provided block slice with.
    pub const EMPTY: Self = Self {
        index: [0; 3],
        voxels: [[[Voxel::EMPTY; S]; S]; S],
        free: [FreeSpace::NONE; 8],
        changed: 0,
        surface: false,
    };

    /// Side of an octant along each axis: `[0, S/2)` and `[S/2, S)`.
    const HALF: usize = S / 2;

    /// The octant (`0..8`) holding local index `l`.
    #[inline(always)]
    pub fn octant(l: [usize; 3]) -> usize {
        (l[0] >= Self::HALF) as usize
            | ((l[1] >= Self::HALF) as usize) << 1
            | ((l[2] >= Self::HALF) as usize) << 2
    }

    /// The local index ranges `[lo, hi)` per axis of octant `o`.
    #[inline]
    fn octant_ranges(o: usize) -> [(usize, usize); 3] {
        [0, 1, 2].map(|k| {
            if (o >> k) & 1 == 1 {
                (Self::HALF, S)
            } else {
                (0, Self::HALF)
            }
        })
    }

    /// The stored voxel at local index `l` (each component `< S`, else
    /// `None`), without the held carve: see [`Block::value`].
    #[inline]
    pub fn voxel(&self, l: [usize; 3]) -> Option<&Voxel> {
        self.voxels.get(l[2])?.get(l[1])?.get(l[0])
    }

    /// The value of the voxel at local index `l`: the stored voxel with the
    /// held carve of its octant applied (what the per-voxel update would
    /// have given, see [`FreeSpace`]).
    #[inline]
    pub fn value(&self, l: [usize; 3]) -> Option<Voxel> {
        let mut v = *self.voxel(l)?;
        self.free[Self::octant(l)].apply(&mut v);
        Some(v)
    }

    /// Mutable access to the stored voxel at local index `l` (each
    /// component `< S`). Call [`Block::materialise`] first when writing.
    #[inline]
    pub fn voxel_mut(&mut self, l: [usize; 3]) -> Option<&mut Voxel> {
        self.voxels.get_mut(l[2])?.get_mut(l[1])?.get_mut(l[0])
    }

    /// Whether any octant holds a carve.
    #[inline]
    pub fn holds_carve(&self) -> bool {
        self.free.iter().any(FreeSpace::is_held)
    }

    /// Writes every held carve into its voxels and holds none.
    #[inline]
    pub fn materialise(&mut self) {
        for o in 0..8 {
            self.materialise_octant(o);
        }
    }

    /// Writes the carve held by octant `o` (`< 8`) into its voxels.
    #[inline]
    pub fn materialise_octant(&mut self, o: usize) {
        if self.free[o & 7].is_held() {
            self.materialise_held(o & 7);
        }
    }

    #[inline(never)]
    fn materialise_held(&mut self, o: usize) {
        let free = self.free[o];
        let [x, y, z] = Self::octant_ranges(o);
        for plane in &mut self.voxels[z.0..z.1] {
            for row in &mut plane[y.0..y.1] {
                for voxel in &mut row[x.0..x.1] {
                    free.apply(voxel);
                }
            }
        }
        self.free[o] = FreeSpace::NONE;
    }

    /// Carves every voxel of octant `o` (`< 8`) at once: a `+distance`
    /// update of weight `w`, `observations` and `stamp`, held in
    /// [`Block::free`] (folded into the carve held, or after writing that
    /// one out when it has another far value or cap).
    #[inline]
    pub fn carve_octant(
        &mut self,
        o: usize,
        distance: f32,
        w: f32,
        max_weight: f32,
        observations: u16,
        stamp: u16,
    ) {
        let o = o & 7;
        let held = self.free[o];
        if held.is_held() && (held.distance != distance || held.max_weight != max_weight) {
            self.materialise_held(o);
        }
        let f = &mut self.free[o];
        f.distance = distance;
        f.max_weight = max_weight;
        f.weight += w;
        f.observations = f.observations.saturating_add(observations);
        f.stamp = stamp;
    }

    /// [`Block::carve_octant`] for all eight octants.
    #[inline]
    pub fn carve_all(
        &mut self,
        distance: f32,
        w: f32,
        max_weight: f32,
        observations: u16,
        stamp: u16,
    ) {
        for o in 0..8 {
            self.carve_octant(o, distance, w, max_weight, observations, stamp);
        }
    }

    /// Resets every voxel to unobserved and sets the index.
    pub fn reset(&mut self, index: BlockIndex) {
        *self = Self::EMPTY;
        self.index = index;
    }
}

/// Splits a global voxel index into its block index and local index.
#[inline]
pub fn split_global<const S: usize>(g: GlobalVoxelIndex) -> (BlockIndex, [usize; 3]) {
    if S.is_power_of_two() {
        // Arithmetic shift and mask: floor division and remainder for
        // negative indices too.
        let sh = S.trailing_zeros();
        let m = S as i32 - 1;
        (
            [g[0] >> sh, g[1] >> sh, g[2] >> sh],
            [
                (g[0] & m) as usize,
                (g[1] & m) as usize,
                (g[2] & m) as usize,
            ],
        )
    } else {
        let s = S as i32;
        (
            [g[0].div_euclid(s), g[1].div_euclid(s), g[2].div_euclid(s)],
            [
                g[0].rem_euclid(s) as usize,
                g[1].rem_euclid(s) as usize,
                g[2].rem_euclid(s) as usize,
            ],
        )
    }
}

/// The global voxel index of local voxel `l` in block `b`.
#[inline]
pub fn join_global<const S: usize>(b: BlockIndex, l: [usize; 3]) -> GlobalVoxelIndex {
    let s = S as i32;
    [
        b[0] * s + l[0] as i32,
        b[1] * s + l[1] as i32,
        b[2] * s + l[2] as i32,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_and_join_round_trip_negative_indices() {
        for g in [[0, 0, 0], [-1, 7, 8], [-9, -8, 17], [123, -456, 789]] {
            let (b, l) = split_global::<8>(g);
            assert!(l.iter().all(|&c| c < 8));
            assert_eq!(join_global::<8>(b, l), g);
        }
        assert_eq!(split_global::<8>([-1, 0, 0]).0, [-1, 0, 0]);
        assert_eq!(split_global::<16>([-1, 15, 16]).1, [15, 15, 0]);
        // A side that is not a power of two takes the division path.
        assert_eq!(split_global::<6>([-1, 13, -7]), ([-1, 2, -2], [5, 1, 5]));
    }

    /// A block of varied voxels (unobserved, behind and in front of a
    /// surface, at the far value) carved lazily, octant by octant, over
    /// many frames, with voxels of some octants updated on their own in
    /// between (which writes the held carve out first), against the same
    /// updates applied voxel by voxel: below the weight cap the values agree
    /// to float rounding, observations and stamps exactly; near the cap
    /// within the bound of [`FreeSpace`].
    #[test]
    fn lazy_carving_equals_the_per_voxel_running_average() {
        const S: usize = 4;
        let delta = 0.3f32;
        for (cap, frames, tol) in [(1.0e4f32, 200u16, 2e-6f32), (60.0, 120, 0.05)] {
            let mut lazy = Block::<S>::EMPTY;
            let mut dense = Block::<S>::EMPTY;
            let mut k = 0u32;
            for z in 0..S {
                for y in 0..S {
                    for x in 0..S {
                        k += 1;
                        let v = &mut dense.voxels[z][y][x];
                        if k % 5 != 0 {
                            let d = (k % 13) as f32 * 0.05 - 0.3;
                            v.update(d, 0.5 + (k % 7) as f32, cap, 1, 1);
                        }
                    }
                }
            }
            lazy.voxels = dense.voxels;
            for f in 0..frames {
                let stamp = f + 2;
                let w = 1.0 + (f % 3) as f32 * 0.25;
                for o in 0..8 {
                    if (o + f as usize) % 3 == 0 {
                        continue;
                    }
                    lazy.carve_octant(o, delta, w, cap, 2, stamp);
                    let [rx, ry, rz] = Block::<S>::octant_ranges(o);
                    for z in rz.0..rz.1 {
                        for y in ry.0..ry.1 {
                            for x in rx.0..rx.1 {
                                dense.voxels[z][y][x].update(delta, w, cap, 2, stamp);
                            }
                        }
                    }
                }
                if f % 17 == 5 {
                    // A surface update in one voxel of octant f % 8.
                    let l = Block::<S>::octant_ranges(f as usize % 8).map(|r| r.0);
                    lazy.materialise_octant(Block::<S>::octant(l));
                    for b in [&mut lazy, &mut dense] {
                        b.voxel_mut(l).unwrap().update(-0.1, 1.0, cap, 1, stamp);
                    }
                }
            }
            assert!(lazy.holds_carve());
            let mut worst = 0.0f32;
            for z in 0..S {
                for y in 0..S {
                    for x in 0..S {
                        let a = lazy.value([x, y, z]).unwrap();
                        let b = dense.voxels[z][y][x];
                        worst = worst.max((a.distance - b.distance).abs());
                        assert!((a.weight - b.weight).abs() <= 1e-5 * b.weight);
                        assert_eq!((a.observations, a.stamp), (b.observations, b.stamp));
                    }
                }
            }
            assert!(worst <= tol * delta, "cap {cap}: {worst}");
            // Writing the carves out gives the values read through them.
            let before = lazy;
            lazy.materialise();
            assert!(!lazy.holds_carve());
            for z in 0..S {
                for y in 0..S {
                    for x in 0..S {
                        assert_eq!(lazy.value([x, y, z]), before.value([x, y, z]));
                    }
                }
            }
        }
    }
}
