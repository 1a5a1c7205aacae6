//! The one sparse-matrix builder of the kinds' Clarabel programs: entries collected as
//! triplets, a CSC matrix out, and where an entry landed in `nzval`, so that a step rewrites
//! the values it changes in place instead of building the program again.

use clarabel::algebra::CscMatrix;
use nalgebra::DMatrix;

/// Entries `(row, col, value)` in the order they were pushed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    values: Vec<f64>,
}

impl Triplets {
    pub fn push(&mut self, row: usize, col: usize, value: f64) {
        self.rows.push(row);
        self.cols.push(col);
        self.values.push(value);
    }

    /// `scale * block` with its top-left entry at `(row, col)`, every entry stored (a zero too,
    /// so the pattern does not depend on the values).
    pub fn push_block(&mut self, row: usize, col: usize, block: &DMatrix<f64>, scale: f64) {
        for j in 0..block.ncols() {
            for i in 0..block.nrows() {
                self.push(row + i, col + j, scale * block[(i, j)]);
            }
        }
    }

    /// `scale * I` of `size` with its top-left entry at `(row, col)`.
    pub fn push_identity(&mut self, row: usize, col: usize, size: usize, scale: f64) {
        for i in 0..size {
            self.push(row + i, col + i, scale);
        }
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The `rows x cols` CSC matrix of the entries, duplicates summed.
    pub fn into_csc(self, rows: usize, cols: usize) -> CscMatrix<f64> {
        CscMatrix::new_from_triplets(rows, cols, self.rows, self.cols, self.values)
    }

    /// The `rows x cols` CSC matrix of the entries (no two at one place) and, per entry in push
    /// order, its index in `nzval`.
    pub fn into_csc_with_slots(self, rows: usize, cols: usize) -> (CscMatrix<f64>, Vec<usize>) {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by_key(|&k| (self.cols[k], self.rows[k]));
        let mut slots = vec![0; self.len()];
        let mut colptr = vec![0; cols + 1];
        let mut rowval = Vec::with_capacity(self.len());
        let mut nzval = Vec::with_capacity(self.len());
        for (slot, &k) in order.iter().enumerate() {
            slots[k] = slot;
            colptr[self.cols[k] + 1] += 1;
            rowval.push(self.rows[k]);
            nzval.push(self.values[k]);
        }
        for c in 0..cols {
            colptr[c + 1] += colptr[c];
        }
        (CscMatrix::new(rows, cols, colptr, rowval, nzval), slots)
    }
}

/// The index of entry `(row, col)` in `a.nzval`, if `a` stores it.
pub fn position(a: &CscMatrix<f64>, row: usize, col: usize) -> Option<usize> {
    (a.colptr[col]..a.colptr[col + 1]).find(|&k| a.rowval[k] == row)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(a: &CscMatrix<f64>) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(a.m, a.n);
        for col in 0..a.n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                out[(a.rowval[k], col)] += a.nzval[k];
            }
        }
        out
    }

    #[test]
    fn both_forms_give_the_matrix_pushed() {
        let block = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 0.0]);
        let mut t = Triplets::default();
        t.push_block(1, 0, &block, 2.0);
        t.push_identity(0, 2, 2, -1.0);
        let expected = DMatrix::from_row_slice(
            3,
            4,
            &[0.0, 0.0, -1.0, 0.0, 2.0, 4.0, 0.0, -1.0, 6.0, 0.0, 0.0, 0.0],
        );
        assert_eq!(dense(&t.clone().into_csc(3, 4)), expected);
        let (a, slots) = t.into_csc_with_slots(3, 4);
        assert_eq!(dense(&a), expected);
        // The zero of the block is stored: the pattern does not depend on the values.
        assert_eq!(a.nzval.len(), 6);
        // Entry 3 (block (1, 1) at (2, 1)) is where `position` finds it.
        assert_eq!(Some(slots[3]), position(&a, 2, 1));
        assert_eq!(position(&a, 0, 0), None);
    }

    #[test]
    fn duplicates_are_summed_by_the_plain_form() {
        let mut t = Triplets::default();
        t.push(0, 0, 1.0);
        t.push(0, 0, 2.5);
        assert_eq!(dense(&t.into_csc(1, 1))[(0, 0)], 3.5);
    }
}
