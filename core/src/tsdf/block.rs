//! Blocks of `S × S × S` voxels and the integer indices that address them.

use super::voxel::Voxel;

/// Integer index of a block: block `b` covers the global voxel indices
/// `b·S … b·S + S − 1` along each axis (world frame).
pub type BlockIndex = [i32; 3];

/// Integer index of a voxel in the world grid: voxel `g` is the cube
/// `[g·v, (g+1)·v)` (v the voxel size, metres); its centre is `(g + ½)·v`.
pub type GlobalVoxelIndex = [i32; 3];

/// A cube of `S × S × S` voxels (`S` = 8 or 16 in practice), stored
/// `voxels[z][y][x]` by local index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Block<const S: usize> {
    /// Which block of the world grid this is.
    pub index: BlockIndex,
    /// The voxels, `voxels[z][y][x]`.
    pub voxels: [[[Voxel; S]; S]; S],
}

impl<const S: usize> Block<S> {
    /// A block with every voxel unobserved (index 0, 0, 0): the value to fill
    /// a caller-provided block slice with.
    pub const EMPTY: Self = Self {
        index: [0; 3],
        voxels: [[[Voxel::EMPTY; S]; S]; S],
    };

    /// The voxel at local index `l` (each component `< S`, else `None`).
    #[inline]
    pub fn voxel(&self, l: [usize; 3]) -> Option<&Voxel> {
        self.voxels.get(l[2])?.get(l[1])?.get(l[0])
    }

    /// Mutable access to the voxel at local index `l` (each component `< S`).
    #[inline]
    pub fn voxel_mut(&mut self, l: [usize; 3]) -> Option<&mut Voxel> {
        self.voxels.get_mut(l[2])?.get_mut(l[1])?.get_mut(l[0])
    }

    /// Resets every voxel to unobserved and sets the index.
    pub fn reset(&mut self, index: BlockIndex) {
        self.index = index;
        self.voxels = [[[Voxel::EMPTY; S]; S]; S];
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
}
