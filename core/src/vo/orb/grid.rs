//! Grid bucketing: how a camera's feature budget is spread over the levels
//! of the scale pyramid and over the cells of each level, so that every
//! part of every image gets features (ORB-SLAM's rule) rather than the
//! most textured corner getting them all.
//!
//! * Levels: ORB-SLAM's geometric split, level `k` asking for
//!   `N·(1 − f)/(1 − f^L)·f^k` features, `f = 1/scale`, rounded, the last
//!   level taking the remainder.
//! * Cells: each level's detection region is cut into at most as many cells
//!   as the level's budget over [`CELL_FEATURES`], as square as the region allows; each cell keeps
//!   its [`SLOTS`] best FAST corners ([`CellStore`]), and the level takes
//!   them round-robin: every cell's best first, then every cell's second, …
//!   ranked by Harris response inside a round.

/// Most pyramid levels an extractor handles.
pub const MAX_LEVELS: usize = 16;

/// Features a cell is meant to give: a level of budget `n` has about
/// `n / CELL_FEATURES` cells (10 on level 0 for 600 features and 8 levels;
/// the levels' grids differ, so together they still cover the image
/// finely). Larger cells select more stably when the image turns: the
/// share of features matched under a 30° rotation is 64 % with 1 feature a
/// cell, 67 % with 4, 72 % with 8, 76.5 % with 12, 79 % with 16
/// (`docs/vo-orb.md`); 12 keeps both.
pub const CELL_FEATURES: usize = 12;

/// Candidates a cell keeps, by FAST score, for the Harris ranking: twice
/// what it is meant to give (OpenCV's ORB likewise ranks the best 2N FAST
/// corners by Harris), and the most a cell gives when others are empty
/// (textureless walls, masked regions).
pub const SLOTS: usize = 2 * CELL_FEATURES;

/// Bytes of one stored candidate.
const RECORD: usize = 8;

/// Smallest cell side (pixels).
const MIN_CELL: usize = 8;

/// ORB-SLAM's split of `total` features over `levels` levels of factor
/// `scale`: entries `0 … levels − 1` sum to `total`; the others are 0.
pub fn level_budgets(total: usize, levels: usize, scale: f32) -> [usize; MAX_LEVELS] {
    let mut out = [0usize; MAX_LEVELS];
    let levels = levels.min(MAX_LEVELS);
    if levels == 0 {
        return out;
    }
    let f = 1.0 / scale;
    let mut desired = total as f32 * (1.0 - f) / (1.0 - libm::powf(f, levels as f32));
    let mut sum = 0usize;
    for b in out.iter_mut().take(levels - 1) {
        let n = (libm::roundf(desired).max(0.0) as usize).min(total - sum);
        *b = n;
        sum += n;
        desired *= f;
    }
    out[levels - 1] = total - sum;
    out
}

/// The cells of one level's detection region `[x0, x0 + width) × [y0, y0 +
/// height)` (level pixels).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellGrid {
    /// First column of the region.
    pub x0: usize,
    /// First row of the region.
    pub y0: usize,
    /// Region width (pixels).
    pub width: usize,
    /// Region height (pixels).
    pub height: usize,
    /// Cells across.
    pub cols: usize,
    /// Cells down.
    pub rows: usize,
}

impl CellGrid {
    /// The grid of a region for a budget of `budget` features: `cols · rows
    /// ≤ max(budget, 1)` cells, near-square, at least 8 pixels a side.
    pub fn new(x0: usize, y0: usize, width: usize, height: usize, budget: usize) -> Self {
        let b = budget.max(1);
        let (w, h) = (width.max(1), height.max(1));
        let ideal = libm::sqrtf(b as f32 * w as f32 / h as f32) as usize;
        let cols = ideal.clamp(1, b).min((w / MIN_CELL).max(1));
        let rows = (b / cols).clamp(1, (h / MIN_CELL).max(1));
        Self {
            x0,
            y0,
            width,
            height,
            cols,
            rows,
        }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.cols * self.rows
    }

    /// Pixels `(columns, rows)` of cell `cell` (half-open, the pixels
    /// [`Self::cell_of`] puts in it), or `None` past the last cell.
    pub fn cell_rect(
        &self,
        cell: usize,
    ) -> Option<(core::ops::Range<usize>, core::ops::Range<usize>)> {
        if cell >= self.cells() {
            return None;
        }
        let (i, j) = (cell % self.cols, cell / self.cols);
        // First offset d with d·n / len ≥ i: ceil(i·len / n).
        let first = |i: usize, len: usize, n: usize| (i * len).div_ceil(n);
        Some((
            self.x0 + first(i, self.width, self.cols)
                ..self.x0 + first(i + 1, self.width, self.cols),
            self.y0 + first(j, self.height, self.rows)
                ..self.y0 + first(j + 1, self.height, self.rows),
        ))
    }

    /// Index (row-major) of the cell holding pixel `(x, y)`, or `None`
    /// outside the region.
    #[inline]
    pub fn cell_of(&self, x: usize, y: usize) -> Option<usize> {
        let dx = x.checked_sub(self.x0)?;
        let dy = y.checked_sub(self.y0)?;
        if dx >= self.width || dy >= self.height {
            return None;
        }
        Some((dy * self.rows / self.height) * self.cols + dx * self.cols / self.width)
    }
}

/// Bytes a [`CellStore`] of `cells` cells needs.
pub const fn cell_store_len(cells: usize) -> usize {
    cells * SLOTS * RECORD
}

/// Per-cell best candidates in a caller's byte buffer (8 bytes each:
/// column, row as `u16`, and a `u32` key: the FAST score while detecting,
/// the Harris response's bits once [`CellStore::rank_by`] ran).
pub struct CellStore<'a> {
    bytes: &'a mut [u8],
    cells: usize,
}

/// A candidate of a [`CellStore`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Column (level pixels).
    pub x: u16,
    /// Row (level pixels).
    pub y: u16,
    /// FAST score before ranking; Harris response's `f32` bits after.
    pub key: u32,
}

const EMPTY: u16 = u16::MAX;

impl<'a> CellStore<'a> {
    /// An empty store of `cells` cells over `bytes` (at least
    /// [`cell_store_len`]`(cells)`), or `None` when it is too short.
    pub fn new(bytes: &'a mut [u8], cells: usize) -> Option<Self> {
        let bytes = bytes.get_mut(..cell_store_len(cells))?;
        for rec in bytes.chunks_exact_mut(RECORD) {
            rec[..2].copy_from_slice(&EMPTY.to_le_bytes());
        }
        Some(Self { bytes, cells })
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.cells
    }

    fn read(&self, cell: usize, slot: usize) -> Option<Candidate> {
        let i = (cell * SLOTS + slot) * RECORD;
        let r = self.bytes.get(i..i + RECORD)?;
        let x = u16::from_le_bytes([r[0], r[1]]);
        if x == EMPTY {
            return None;
        }
        Some(Candidate {
            x,
            y: u16::from_le_bytes([r[2], r[3]]),
            key: u32::from_le_bytes([r[4], r[5], r[6], r[7]]),
        })
    }

    fn write(&mut self, cell: usize, slot: usize, c: Option<Candidate>) {
        let i = (cell * SLOTS + slot) * RECORD;
        if let Some(r) = self.bytes.get_mut(i..i + RECORD) {
            match c {
                Some(c) => {
                    r[..2].copy_from_slice(&c.x.to_le_bytes());
                    r[2..4].copy_from_slice(&c.y.to_le_bytes());
                    r[4..].copy_from_slice(&c.key.to_le_bytes());
                }
                None => r[..2].copy_from_slice(&EMPTY.to_le_bytes()),
            }
        }
    }

    fn load(&self, cell: usize) -> [Option<Candidate>; SLOTS] {
        core::array::from_fn(|s| self.read(cell, s))
    }

    fn store(&mut self, cell: usize, slots: &[Option<Candidate>; SLOTS]) {
        for (s, c) in slots.iter().enumerate() {
            self.write(cell, s, *c);
        }
    }

    /// Whether `cell` holds no candidate.
    pub fn is_empty(&self, cell: usize) -> bool {
        self.read(cell, 0).is_none()
    }

    /// Offers a corner with FAST score `fast` to `cell`: kept when the cell
    /// has a free slot or a weaker corner (slots stay sorted, best first).
    #[inline]
    pub fn offer(&mut self, cell: usize, x: u16, y: u16, fast: u8) {
        if cell >= self.cells {
            return;
        }
        let key = u32::from(fast);
        // Quick reject against the last slot.
        if let Some(last) = self.read(cell, SLOTS - 1) {
            if last.key >= key {
                return;
            }
        }
        let mut slots = self.load(cell);
        let new = Candidate { x, y, key };
        let pos = slots
            .iter()
            .position(|s| s.is_none_or(|s| s.key < key))
            .unwrap_or(SLOTS);
        if pos == SLOTS {
            return;
        }
        for j in (pos + 1..SLOTS).rev() {
            slots[j] = slots[j - 1];
        }
        slots[pos] = Some(new);
        self.store(cell, &slots);
    }

    /// Ends detection in every cell: a cell whose best corner beats `strong`
    /// drops its corners at or below `strong` (they were found only by the
    /// lower retry threshold), the rest get `response(x, y)` (dropped when
    /// `None`) and are sorted by it, best first.
    pub fn rank_by(&mut self, strong: u8, mut response: impl FnMut(u16, u16) -> Option<f32>) {
        for cell in 0..self.cells {
            let mut slots = self.load(cell);
            let has_strong = slots[0].is_some_and(|c| c.key > u32::from(strong));
            let mut ranked: [Option<(Candidate, f32)>; SLOTS] = [None; SLOTS];
            let mut n = 0;
            for c in slots.iter().flatten() {
                if has_strong && c.key <= u32::from(strong) {
                    continue;
                }
                if let Some(r) = response(c.x, c.y) {
                    ranked[n] = Some((*c, r));
                    n += 1;
                }
            }
            // Insertion sort of at most SLOTS entries, best response first.
            for i in 1..n {
                let mut j = i;
                while j > 0 {
                    let (Some(a), Some(b)) = (ranked[j - 1], ranked[j]) else {
                        break;
                    };
                    if a.1 >= b.1 {
                        break;
                    }
                    ranked.swap(j - 1, j);
                    j -= 1;
                }
            }
            for (s, r) in slots.iter_mut().zip(ranked.iter()) {
                *s = r.map(|(c, v)| Candidate {
                    key: v.to_bits(),
                    ..c
                });
            }
            self.store(cell, &slots);
        }
    }

    /// Candidate of rank `rank` in `cell` after [`Self::rank_by`], with its
    /// response.
    pub fn ranked(&self, cell: usize, rank: usize) -> Option<(u16, u16, f32)> {
        if rank >= SLOTS {
            return None;
        }
        self.read(cell, rank)
            .map(|c| (c.x, c.y, f32::from_bits(c.key)))
    }

    /// Removes the candidate of rank `rank` in `cell` (taken).
    pub fn remove(&mut self, cell: usize, rank: usize) {
        if rank < SLOTS {
            self.write(cell, rank, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_follow_orb_slam() {
        let b = level_budgets(600, 8, 1.2);
        assert_eq!(b.iter().sum::<usize>(), 600);
        assert_eq!(&b[..8], &[130, 109, 90, 75, 63, 52, 44, 37]);
        assert!(b[8..].iter().all(|&v| v == 0));
        assert_eq!(level_budgets(1, 8, 1.2).iter().sum::<usize>(), 1);
        assert_eq!(level_budgets(0, 8, 1.2), [0; MAX_LEVELS]);
        assert_eq!(level_budgets(5, 1, 1.2)[0], 5);
    }

    #[test]
    fn grid_has_at_most_budget_cells_and_covers_the_region() {
        for &(w, h, b) in &[
            (768usize, 736usize, 130usize),
            (191, 182, 37),
            (30, 500, 9),
            (10, 10, 50),
        ] {
            let g = CellGrid::new(16, 16, w, h, b);
            assert!(g.cells() <= b.max(1), "{g:?}");
            assert!(
                g.cells() * 2 > b.min((w / 8).max(1) * (h / 8).max(1)),
                "{g:?}"
            );
            assert_eq!(g.cell_of(16, 16), Some(0));
            assert_eq!(g.cell_of(15 + w, 15 + h), Some(g.cells() - 1));
            assert_eq!(g.cell_of(16 + w, 16), None);
            assert_eq!(g.cell_of(15, 16), None);
            // The rectangles tile the region as cell_of splits it.
            let mut count = 0;
            for cell in 0..g.cells() {
                let (xs, ys) = g.cell_rect(cell).unwrap();
                for y in ys.clone() {
                    for x in xs.clone() {
                        assert_eq!(g.cell_of(x, y), Some(cell));
                        count += 1;
                    }
                }
            }
            assert_eq!(count, w * h);
            assert!(g.cell_rect(g.cells()).is_none());
        }
    }

    #[test]
    fn store_keeps_the_best_and_drops_weak_beside_strong() {
        let mut bytes = [0u8; cell_store_len(2)];
        let mut s = CellStore::new(&mut bytes, 2).unwrap();
        for (i, f) in [9u8, 30, 12, 25, 8, 40].iter().enumerate() {
            s.offer(0, i as u16, 0, *f);
        }
        s.offer(1, 7, 7, 10);
        s.offer(1, 8, 8, 12);
        // Cell 0 keeps FAST 40, 30, 25, 12; strong (> 20) exists so 12 goes.
        // Cell 1 has only weak corners: both stay. Response = −x.
        s.rank_by(20, |x, _| Some(-f32::from(x)));
        assert_eq!(s.ranked(0, 0), Some((1, 0, -1.0)));
        assert_eq!(s.ranked(0, 1), Some((3, 0, -3.0)));
        assert_eq!(s.ranked(0, 2), Some((5, 0, -5.0)));
        assert_eq!(s.ranked(0, 3), None);
        assert_eq!(s.ranked(1, 0), Some((7, 7, -7.0)));
        assert_eq!(s.ranked(1, 1), Some((8, 8, -8.0)));
        s.remove(1, 0);
        assert_eq!(s.ranked(1, 0), None);
        assert!(CellStore::new(&mut [0u8; 10], 1).is_none());
    }
}
