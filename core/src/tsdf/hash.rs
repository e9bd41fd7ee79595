//! Hashing of integer 3-vectors (block and voxel indices) for the
//! open-addressing tables of the block store, the merged integrator and the
//! mesher.

/// A well-mixed 32-bit hash of an integer index (any table size that is a
/// power of two can take its low bits).
#[inline]
pub fn hash_index(i: [i32; 3]) -> u32 {
    let mut h = (i[0] as u32).wrapping_mul(0x9E37_79B1)
        ^ (i[1] as u32).wrapping_mul(0x85EB_CA77)
        ^ (i[2] as u32).wrapping_mul(0xC2B2_AE3D);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    h
}
