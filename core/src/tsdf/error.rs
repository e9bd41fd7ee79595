//! Typed errors of the TSDF subsystem.

/// What can go wrong in TSDF fusion and meshing. Nothing here panics: every
/// capacity limit and every bad input surfaces as one of these.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TsdfError {
    /// The block store has no free block left (its capacity, in blocks).
    StoreFull {
        /// Number of blocks the store holds.
        capacity: usize,
    },
    /// The hash table handed to the block store is not a power of two or is
    /// not larger than the block slice, or (on resume) does not match the
    /// blocks and the state it is resumed with.
    BadHashTable,
    /// A depth map, confidence map or ray table does not match the grid.
    SizeMismatch {
        /// Expected number of elements.
        expected: usize,
        /// Number found.
        found: usize,
    },
    /// A configuration value is out of range (the field's name).
    BadConfig(&'static str),
    /// The mesher's vertex buffer is full (its capacity).
    VerticesFull {
        /// Capacity of the vertex buffer.
        capacity: usize,
    },
    /// The mesher's triangle buffer is full (its capacity).
    TrianglesFull {
        /// Capacity of the triangle buffer.
        capacity: usize,
    },
    /// The mesher's vertex-welding table is full (its capacity).
    WeldTableFull {
        /// Capacity of the welding table.
        capacity: usize,
    },
    /// The scratch buffer handed in (block order, merge table) is too small.
    ScratchTooSmall {
        /// Elements needed.
        needed: usize,
        /// Elements provided.
        provided: usize,
    },
}

impl core::fmt::Display for TsdfError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TsdfError::StoreFull { capacity } => {
                write!(f, "TSDF block store full ({capacity} blocks)")
            }
            TsdfError::BadHashTable => write!(
                f,
                "block hash table must be a power of two longer than the block slice \
                 and, on resume, match the blocks and the stored state"
            ),
            TsdfError::SizeMismatch { expected, found } => {
                write!(
                    f,
                    "size mismatch: expected {expected} elements, found {found}"
                )
            }
            TsdfError::BadConfig(field) => write!(f, "bad TSDF configuration value: {field}"),
            TsdfError::VerticesFull { capacity } => {
                write!(f, "mesh vertex buffer full ({capacity})")
            }
            TsdfError::TrianglesFull { capacity } => {
                write!(f, "mesh triangle buffer full ({capacity})")
            }
            TsdfError::WeldTableFull { capacity } => {
                write!(f, "mesh vertex welding table full ({capacity})")
            }
            TsdfError::ScratchTooSmall { needed, provided } => {
                write!(f, "scratch buffer too small: need {needed}, got {provided}")
            }
        }
    }
}

impl core::error::Error for TsdfError {}
