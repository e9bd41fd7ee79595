//! Envelope (profile, "skyline") Cholesky factorisation of the block
//! normal equations of a pose graph, in the caller's slices.
//!
//! The matrix is symmetric, `6N × 6N`, in blocks of 6 (one block row per
//! node). Only its lower triangle is stored, row by row, and of each row
//! only the envelope: from its first structurally non-zero column to the
//! diagonal. The rows of node `k` all start at the column of the block of
//! node `f_k`, its lowest neighbour. Cholesky's fill-in stays inside the
//! envelope (a row's entries left of its first non-zero stay zero in `L`),
//! so the factor overwrites the matrix in place and needs no symbolic
//! analysis beyond `f_k`.
//!
//! Why this solver: keyframes are numbered along the trajectory, so the
//! odometry edges join neighbours and the envelope of a chain is a band of
//! one block; a loop edge between `i < j` widens only the six rows of node
//! `j`, to `36·(j − i)` more entries. A chain of `N` nodes with a few loops
//! thus needs `O(N + Σ loop spans)` reals instead of the `18·N²` of a
//! dense factorisation (500 nodes: 0.3–0.5 M reals against 4.5 M), with
//! no orderings, pointer lists or elimination trees to build. A route
//! that revisits every place of a long first lap makes the envelope dense
//! in the revisit's rows; a reordering (reverse Cuthill–McKee) would then
//! help and is not done.

/// Side of the block of one node.
pub(crate) const BLOCK: usize = 6;

/// The envelope-stored lower triangle of a `6N × 6N` symmetric matrix.
pub(crate) struct Envelope<'s> {
    /// `first[k]`: the node whose block column the rows of node `k` start at
    /// (`first[k] ≤ k`).
    first: &'s [usize],
    /// `offset[k]`: where the rows of node `k` start in `data`.
    offset: &'s [usize],
    /// The rows, consecutive.
    data: &'s mut [f64],
}

/// Reason a factorisation failed: the pivot of this row was not positive
/// (the matrix is not positive definite, or numerically singular).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct NotPositiveDefinite {
    /// Scalar row of the failed pivot.
    pub row: usize,
}

/// Fills `offset` from `first` and returns the total envelope length.
pub(crate) fn layout(first: &[usize], offset: &mut [usize]) -> usize {
    let mut total = 0usize;
    for (k, (&f, o)) in first.iter().zip(offset.iter_mut()).enumerate() {
        *o = total;
        total = total.saturating_add(super::problem::node_envelope(k, f));
    }
    total
}

impl<'s> Envelope<'s> {
    /// Wraps the layout (`first`, `offset` from [`layout`]) and a `data`
    /// slice at least as long as the envelope.
    pub fn new(first: &'s [usize], offset: &'s [usize], data: &'s mut [f64]) -> Self {
        Self {
            first,
            offset,
            data,
        }
    }

    /// Dimension `6N`.
    pub fn dim(&self) -> usize {
        BLOCK * self.first.len()
    }

    /// First stored column of scalar row `r` and the position of that entry
    /// in `data`.
    fn row(&self, r: usize) -> (usize, usize) {
        let k = r / BLOCK;
        let i = r % BLOCK;
        let span = BLOCK * (k - self.first[k]);
        (
            BLOCK * self.first[k],
            self.offset[k] + i * span + i * (i + 1) / 2,
        )
    }

    /// Sets every entry to zero.
    pub fn clear(&mut self) {
        let n = self.first.len();
        if n > 0 {
            let end = self.offset[n - 1] + super::problem::node_envelope(n - 1, self.first[n - 1]);
            self.data[..end].fill(0.0);
        }
    }

    /// Adds the 6 × 6 block `m` at block row `i`, block column `j`
    /// (`j ≤ i`, and `j ≥ first[i]`; for `i = j` only its lower triangle
    /// is read).
    pub fn add_block(&mut self, i: usize, j: usize, m: &nalgebra::Matrix6<f64>) {
        for a in 0..BLOCK {
            let r = BLOCK * i + a;
            let (fc, start) = self.row(r);
            let cols = if i == j { a + 1 } else { BLOCK };
            for b in 0..cols {
                let c = BLOCK * j + b;
                self.data[start + c - fc] += m[(a, b)];
            }
        }
    }

    /// The diagonal entry of scalar row `r`.
    pub fn diagonal(&self, r: usize) -> f64 {
        let (fc, start) = self.row(r);
        self.data[start + r - fc]
    }

    /// Adds `v` to the diagonal entry of scalar row `r`.
    pub fn add_diagonal(&mut self, r: usize, v: f64) {
        let (fc, start) = self.row(r);
        self.data[start + r - fc] += v;
    }

    /// Overwrites the matrix with its Cholesky factor `L` (`A = L·Lᵀ`).
    /// A pivot that is not positive beyond `1e-13` times its row's diagonal
    /// entry fails (the factor is then partial garbage).
    pub fn factor(&mut self) -> Result<(), NotPositiveDefinite> {
        for r in 0..self.dim() {
            let (fr, sr) = self.row(r);
            for c in fr..r {
                let (fc, sc) = self.row(c);
                let k0 = fr.max(fc);
                let row_r = &self.data[sr + k0 - fr..sr + c - fr];
                let row_c = &self.data[sc + k0 - fc..sc + c - fc];
                let dot: f64 = row_r.iter().zip(row_c).map(|(x, y)| x * y).sum();
                let l_cc = self.data[sc + c - fc];
                let e = &mut self.data[sr + c - fr];
                *e = (*e - dot) / l_cc;
            }
            let diag = sr + r - fr;
            let a_rr = self.data[diag];
            let sum: f64 = self.data[sr..diag].iter().map(|x| x * x).sum();
            let d = a_rr - sum;
            if !(d > 1e-13 * a_rr.abs()) || !d.is_finite() {
                return Err(NotPositiveDefinite { row: r });
            }
            self.data[diag] = libm::sqrt(d);
        }
        Ok(())
    }

    /// Solves `L·Lᵀ·x = b` in place (`x` holds `b` on entry), with the
    /// factor from [`Envelope::factor`].
    pub fn solve(&self, x: &mut [f64]) {
        let n = self.dim();
        // L y = b, by rows.
        for r in 0..n {
            let (fr, sr) = self.row(r);
            let row = &self.data[sr..sr + r - fr];
            let dot: f64 = row.iter().zip(&x[fr..r]).map(|(l, y)| l * y).sum();
            x[r] = (x[r] - dot) / self.data[sr + r - fr];
        }
        // Lᵀ x = y, by columns of Lᵀ (the rows of L), last first.
        for r in (0..n).rev() {
            let (fr, sr) = self.row(r);
            x[r] /= self.data[sr + r - fr];
            let xr = x[r];
            for (xk, l) in x[fr..r].iter_mut().zip(&self.data[sr..sr + r - fr]) {
                *xk -= l * xr;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use crate::math::Rng;
    use nalgebra::Matrix6;
    use std::vec;

    #[test]
    fn solves_a_chain_with_loops_to_the_dense_matrix_residual() {
        // 7 nodes: a chain and two loop blocks (5–1, 6–3), random SPD blocks.
        let n = 7;
        let mut first = [0usize; 7];
        for (k, f) in first.iter_mut().enumerate() {
            *f = k.saturating_sub(1);
        }
        first[5] = 1;
        first[6] = 3;
        let mut offset = [0usize; 7];
        let len = layout(&first, &mut offset);
        let mut data = [0.0; 2000];
        assert!(len <= data.len());
        let mut rng = Rng::new(9);
        let dim = 6 * n;
        let mut dense = vec![0.0; dim * dim];
        let at = |r: usize, c: usize| r * dim + c;
        let mut env = Envelope::new(&first, &offset, &mut data);
        env.clear();
        let pairs = [
            (1, 0),
            (2, 1),
            (3, 2),
            (4, 3),
            (5, 4),
            (6, 5),
            (5, 1),
            (6, 3),
        ];
        let random_block = |rng: &mut Rng| {
            let mut m = Matrix6::zeros();
            for v in m.iter_mut() {
                *v = rng.uniform(-1.0, 1.0);
            }
            m
        };
        for &(i, j) in &pairs {
            // A Jᵀ J pattern: [[AᵀA, AᵀB], [BᵀA, BᵀB]] is PSD.
            let a = random_block(&mut rng);
            let b = random_block(&mut rng);
            env.add_block(i, i, &(a.transpose() * a));
            env.add_block(j, j, &(b.transpose() * b));
            env.add_block(i, j, &(a.transpose() * b));
            for r in 0..6 {
                for c in 0..6 {
                    dense[at(6 * i + r, 6 * i + c)] += (a.transpose() * a)[(r, c)];
                    dense[at(6 * j + r, 6 * j + c)] += (b.transpose() * b)[(r, c)];
                    dense[at(6 * i + r, 6 * j + c)] += (a.transpose() * b)[(r, c)];
                    dense[at(6 * j + c, 6 * i + r)] += (a.transpose() * b)[(r, c)];
                }
            }
        }
        for r in 0..dim {
            env.add_diagonal(r, 0.1);
            dense[at(r, r)] += 0.1;
        }
        let b: std::vec::Vec<f64> = (0..dim).map(|i| libm::sin(i as f64 * 0.37)).collect();
        env.factor().unwrap();
        let mut x = b.clone();
        env.solve(&mut x);
        // The dense matrix times the solution gives back the right-hand side.
        for r in 0..dim {
            let ax: f64 = (0..dim).map(|c| dense[at(r, c)] * x[c]).sum();
            assert!((ax - b[r]).abs() < 1e-9, "row {r}: {ax} vs {}", b[r]);
        }
        assert!(x.iter().any(|v| v.abs() > 0.1));
    }

    #[test]
    fn a_singular_matrix_fails_the_factorisation() {
        let first = [0usize, 0];
        let mut offset = [0usize; 2];
        let len = layout(&first, &mut offset);
        let mut data = [0.0; 200];
        let mut env = Envelope::new(&first, &offset, &mut data[..len]);
        env.clear();
        // Both nodes see the same single block: rank 6 of 12.
        let m = Matrix6::identity();
        env.add_block(0, 0, &m);
        env.add_block(1, 1, &m);
        env.add_block(1, 0, &m);
        assert_eq!(env.factor(), Err(NotPositiveDefinite { row: 6 }));
    }
}
