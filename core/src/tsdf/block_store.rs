//! The block store: blocks in a caller-provided slice, found through an
//! open-addressing hash table (linear probing) over a second caller slice.

use super::block::{split_global, Block, BlockIndex, GlobalVoxelIndex};
use super::error::TsdfError;
use super::hash::hash_index;
use super::voxel::Voxel;

/// One slot of a [`BlockStore`]'s hash table (caller storage, any
/// contents: [`BlockStore::new`] resets it): a block index and the position
/// of its block. The index is kept in the slot so that a probe reads only
/// the table, not the header of a block several KiB away.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TableSlot {
    index: BlockIndex,
    /// Position in the block slice; `u32::MAX` marks an empty slot.
    pos: u32,
}

impl TableSlot {
    /// An empty slot.
    pub const EMPTY: TableSlot = TableSlot {
        index: [0; 3],
        pos: u32::MAX,
    };

    /// Whether no block is stored in this slot.
    #[inline]
    fn is_empty(&self) -> bool {
        self.pos == u32::MAX
    }
}

/// A hash map from [`BlockIndex`] to blocks, with fixed capacity.
///
/// Blocks live densely in `blocks[..len]` in insertion order; `table` (a
/// power of two longer than `blocks`) maps hashed indices to positions in
/// `blocks` by linear probing. When every block is taken,
/// [`BlockStore::find_or_insert`] returns [`TsdfError::StoreFull`]: nothing is
/// ever overwritten. Blocks are never removed (except by [`BlockStore::clear`]).
pub struct BlockStore<'a, const S: usize> {
    blocks: &'a mut [Block<S>],
    table: &'a mut [TableSlot],
    len: usize,
    stamp: u16,
    epoch: u32,
}

/// What a [`BlockStore`] keeps besides its two slices: enough to
/// [`BlockStore::resume`] it over the same slices later.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct StoreState {
    /// Number of blocks in use.
    pub len: usize,
    /// Frame stamp of the last integration (see [`Voxel::stamp`]).
    pub stamp: u16,
    /// Number of integration frames so far (see [`BlockStore::epoch`]).
    pub epoch: u32,
}

impl<'a, const S: usize> BlockStore<'a, S> {
    /// An empty store over `blocks` (its length is the capacity) and `table`
    /// (length a power of two, greater than `blocks.len()`; twice is good).
    /// Both slices are reset.
    pub fn new(blocks: &'a mut [Block<S>], table: &'a mut [TableSlot]) -> Result<Self, TsdfError> {
        Self::check_slices(blocks, table)?;
        table.fill(TableSlot::EMPTY);
        Ok(Self {
            blocks,
            table,
            len: 0,
            stamp: 0,
            epoch: 0,
        })
    }

    /// The shape both [`BlockStore::new`] and [`BlockStore::resume`] need:
    /// a table whose length is a power of two, greater than the block
    /// slice's and addressable by a slot's `u32` position (and blocks of at
    /// least one voxel, checked at compile time).
    fn check_slices(blocks: &[Block<S>], table: &[TableSlot]) -> Result<(), TsdfError> {
        const { assert!(S > 0, "blocks need at least one voxel a side") };
        if !table.len().is_power_of_two()
            || table.len() <= blocks.len()
            || table.len() > u32::MAX as usize
        {
            return Err(TsdfError::BadHashTable);
        }
        Ok(())
    }

    /// Re-opens a store over the slices of an earlier one that was left in
    /// `state` (from [`BlockStore::state`]), keeping its blocks. The hash
    /// table is checked against the blocks, so that slices which do not
    /// belong together (another store's table, a stale `state`, memory
    /// corrupted across a restart) are refused instead of silently writing
    /// voxels into the wrong block: every entry is empty or names a
    /// position below `state.len` whose block has the entry's index, a look-up
    /// of that index from its hash reaches that very entry (so no index is
    /// stored twice and none is unreachable), and exactly `state.len`
    /// entries are used. [`TsdfError::BadHashTable`] otherwise. Cost: one
    /// probe per block and one read of each block's index.
    pub fn resume(
        blocks: &'a mut [Block<S>],
        table: &'a mut [TableSlot],
        state: StoreState,
    ) -> Result<Self, TsdfError> {
        Self::check_slices(blocks, table)?;
        if state.len > blocks.len() {
            return Err(TsdfError::BadHashTable);
        }
        let store = Self {
            blocks,
            table,
            len: state.len,
            stamp: state.stamp,
            epoch: state.epoch,
        };
        let mut used = 0usize;
        for (slot, e) in store.table.iter().enumerate() {
            if e.is_empty() {
                continue;
            }
            let pos = e.pos as usize;
            if pos >= state.len
                || store.blocks[pos].index != e.index
                || store.probe(e.index) != Ok(slot)
            {
                return Err(TsdfError::BadHashTable);
            }
            used += 1;
        }
        if used != state.len {
            return Err(TsdfError::BadHashTable);
        }
        Ok(store)
    }

    /// The length and frame stamp, for [`BlockStore::resume`].
    pub fn state(&self) -> StoreState {
        StoreState {
            len: self.len,
            stamp: self.stamp,
            epoch: self.epoch,
        }
    }

    /// Number of integration frames started so far ([`BlockStore::next_stamp`]
    /// calls, wrapping): blocks record the epoch of the frame that last
    /// changed them in [`Block::changed`].
    #[inline]
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// Starts a new integration frame: returns the next frame stamp
    /// (wrapping, never 0).
    pub fn next_stamp(&mut self) -> u16 {
        self.epoch = match self.epoch.wrapping_add(1) {
            0 => 1,
            n => n,
        };
        self.stamp = match self.stamp.wrapping_add(1) {
            0 => 1,
            n => n,
        };
        self.stamp
    }

    /// Removes every block.
    pub fn clear(&mut self) {
        self.table.fill(TableSlot::EMPTY);
        self.len = 0;
    }

    /// Number of blocks in use.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when no block is allocated.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Maximum number of blocks.
    #[inline]
    pub fn capacity(&self) -> usize {
        self.blocks.len()
    }

    /// The allocated blocks, in insertion order.
    #[inline]
    pub fn blocks(&self) -> &[Block<S>] {
        &self.blocks[..self.len]
    }

    /// The allocated blocks, mutable, in insertion order.
    #[inline]
    pub fn blocks_mut(&mut self) -> &mut [Block<S>] {
        &mut self.blocks[..self.len]
    }

    /// The table slot holding index `b` (`Ok`), or the empty slot where a
    /// linear probe from its hash stops (`Err`).
    #[inline]
    fn probe(&self, b: BlockIndex) -> Result<usize, usize> {
        let mask = self.table.len() - 1;
        let mut slot = hash_index(b) as usize & mask;
        loop {
            let entry = self.table[slot];
            if entry.is_empty() {
                return Err(slot);
            }
            if entry.index == b {
                return Ok(slot);
            }
            slot = (slot + 1) & mask;
        }
    }

    /// Position in [`BlockStore::blocks`] of the block with index `b`, if allocated.
    #[inline]
    pub fn find(&self, b: BlockIndex) -> Option<usize> {
        self.probe(b).ok().map(|slot| self.table[slot].pos as usize)
    }

    /// Position of the block with index `b`, allocating an empty one when
    /// absent; [`TsdfError::StoreFull`] when it is absent and no block is free.
    #[inline]
    pub fn find_or_insert(&mut self, b: BlockIndex) -> Result<usize, TsdfError> {
        let slot = match self.probe(b) {
            Ok(slot) => return Ok(self.table[slot].pos as usize),
            Err(slot) => slot,
        };
        if self.len == self.blocks.len() {
            return Err(TsdfError::StoreFull {
                capacity: self.blocks.len(),
            });
        }
        let pos = self.len;
        self.blocks[pos].reset(b);
        self.table[slot] = TableSlot {
            index: b,
            pos: pos as u32,
        };
        self.len += 1;
        Ok(pos)
    }

    /// The block at position `pos` of [`BlockStore::blocks`].
    #[inline]
    pub fn block(&self, pos: usize) -> Option<&Block<S>> {
        self.blocks[..self.len].get(pos)
    }

    /// The block at position `pos`, mutable.
    #[inline]
    pub fn block_mut(&mut self, pos: usize) -> Option<&mut Block<S>> {
        self.blocks[..self.len].get_mut(pos)
    }

    /// The block with index `b`, if allocated.
    #[inline]
    pub fn get(&self, b: BlockIndex) -> Option<&Block<S>> {
        self.find(b).map(|p| &self.blocks[p])
    }

    /// The value of the voxel with global index `g` (its block's held
    /// carve applied, see [`Block::value`]), if its block is allocated.
    #[inline]
    pub fn voxel(&self, g: GlobalVoxelIndex) -> Option<Voxel> {
        let (b, l) = split_global::<S>(g);
        self.get(b)?.value(l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn insert_find_and_full_is_an_error() {
        let mut blocks = [Block::<8>::EMPTY; 5];
        let mut table = [TableSlot::EMPTY; 8];
        let mut store = BlockStore::new(&mut blocks, &mut table).unwrap();
        let idx = [[0, 0, 0], [-1, 2, 3], [7, -7, 0], [100, 0, -100], [1, 1, 1]];
        for (k, &b) in idx.iter().enumerate() {
            assert_eq!(store.find_or_insert(b), Ok(k));
        }
        for (k, &b) in idx.iter().enumerate() {
            assert_eq!(store.find(b), Some(k));
            assert_eq!(store.find_or_insert(b), Ok(k));
        }
        assert_eq!(
            store.find_or_insert([9, 9, 9]),
            Err(TsdfError::StoreFull { capacity: 5 })
        );
        assert_eq!(store.find([9, 9, 9]), None);
        assert_eq!(store.len(), 5);
        // Existing blocks were not touched by the failed insert.
        assert_eq!(store.blocks()[3].index, [100, 0, -100]);
    }

    #[test]
    fn resume_keeps_blocks_and_checks_the_table() {
        let mut blocks = [Block::<8>::EMPTY; 4];
        let mut table = [TableSlot::EMPTY; 8];
        let state = {
            let mut store = BlockStore::new(&mut blocks, &mut table).unwrap();
            store.find_or_insert([1, 2, 3]).unwrap();
            store.find_or_insert([-1, 2, 3]).unwrap();
            store.next_stamp();
            store.state()
        };
        assert_eq!(
            state,
            StoreState {
                len: 2,
                stamp: 1,
                epoch: 1
            }
        );
        {
            let store = BlockStore::resume(&mut blocks, &mut table, state).unwrap();
            assert_eq!(store.find([-1, 2, 3]), Some(1));
        }
        let bad = StoreState { len: 1, ..state };
        assert!(BlockStore::resume(&mut blocks, &mut table, bad).is_err());
    }

    /// Tables that do not belong to the blocks are refused on resume, each
    /// way a table can be wrong with the right number of used entries.
    #[test]
    fn resume_refuses_a_table_that_does_not_match_the_blocks() {
        let mut blocks = [Block::<8>::EMPTY; 4];
        let mut table = [TableSlot::EMPTY; 8];
        let idx = [[1, 2, 3], [-1, 2, 3], [0, 0, 7]];
        let state = {
            let mut store = BlockStore::new(&mut blocks, &mut table).unwrap();
            for b in idx {
                store.find_or_insert(b).unwrap();
            }
            store.state()
        };
        let good = table;
        let used: [usize; 3] = {
            let mut u = [0; 3];
            let mut k = 0;
            for (i, e) in good.iter().enumerate() {
                if !e.is_empty() {
                    u[k] = i;
                    k += 1;
                }
            }
            u
        };
        let resumes = |blocks: &mut [Block<8>], table: &mut [TableSlot]| {
            BlockStore::resume(blocks, table, state).is_ok()
        };
        assert!(resumes(&mut blocks, &mut table.clone()));
        // An entry naming another block's position: two indices, one block.
        let mut t = good;
        t[used[0]].pos = t[used[1]].pos;
        assert!(!resumes(&mut blocks, &mut t));
        // An entry whose index is not its block's.
        let mut t = good;
        t[used[2]].index = [5, 5, 5];
        assert!(!resumes(&mut blocks, &mut t));
        // The same index stored twice (the second copy never found).
        let mut t = good;
        let free = (0..8).find(|i| t[*i].is_empty()).unwrap();
        t[free] = t[used[0]];
        t[used[0]] = TableSlot::EMPTY;
        t[used[1]] = t[free];
        assert!(!resumes(&mut blocks, &mut t));
        // An entry moved behind an empty slot of its probe sequence
        // (unreachable, so a later insert would allocate the index again).
        let mut t = good;
        let e = t[used[1]];
        t[used[1]] = TableSlot::EMPTY;
        let mut stop = hash_index(e.index) as usize & 7;
        while !t[stop].is_empty() {
            stop = (stop + 1) & 7;
        }
        let away = (0..8).find(|&i| t[i].is_empty() && i != stop).unwrap();
        t[away] = e;
        assert!(!resumes(&mut blocks, &mut t));
        // The blocks of another store under this table.
        let mut other = blocks;
        other[0].index = [9, 9, 9];
        assert!(!resumes(&mut other, &mut table.clone()));
    }

    #[test]
    fn table_must_be_power_of_two_and_larger() {
        let mut blocks = [Block::<8>::EMPTY; 4];
        let mut t4 = [TableSlot::EMPTY; 4];
        assert!(BlockStore::new(&mut blocks, &mut t4).is_err());
        let mut t6 = [TableSlot::EMPTY; 6];
        assert!(BlockStore::new(&mut blocks, &mut t6).is_err());
    }
}
