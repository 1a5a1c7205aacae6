//! `G` of [`super::ConeQp`] stored by rows, each row as the dense span between its first and
//! its last nonzero, for its products and for forming the reduced system: the Chapter 4 program's `G` is 70 % zeros
//! (its bound rows are unit vectors, and the state at step `k` depends on the first `k` inputs
//! only), and a span keeps each row's share on a contiguous slice.

use nalgebra::{DMatrix, DVector};

use crate::kernels;

/// `G` as one dense span per row.
#[derive(Debug, Clone)]
pub(super) struct ConstraintRows {
    /// Per row: its first column and where its span starts in `values`; the span ends where
    /// the next row's starts.
    first_column: Vec<usize>,
    starts: Vec<usize>,
    values: Vec<f64>,
}

impl ConstraintRows {
    pub fn new(g: &DMatrix<f64>) -> Self {
        let (mut first_column, mut starts, mut values) = (Vec::new(), vec![0], Vec::new());
        for r in 0..g.nrows() {
            let row = g.row(r);
            let first = row.iter().position(|v| *v != 0.0).unwrap_or(0);
            let end = row.iter().rposition(|v| *v != 0.0).map_or(first, |c| c + 1);
            first_column.push(first);
            values.extend((first..end).map(|c| g[(r, c)]));
            starts.push(values.len());
        }
        Self {
            first_column,
            starts,
            values,
        }
    }

    /// Row `r`'s first column and its span's values.
    pub fn span(&self, r: usize) -> (usize, &[f64]) {
        (
            self.first_column[r],
            &self.values[self.starts[r]..self.starts[r + 1]],
        )
    }

    /// One past the last column any of `rows` spans.
    pub fn leading_columns(&self, rows: std::ops::Range<usize>) -> usize {
        rows.map(|r| {
            let (first, values) = self.span(r);
            if values.is_empty() {
                0
            } else {
                first + values.len()
            }
        })
        .max()
        .unwrap_or(0)
    }

    /// `out = alpha G x + beta out`.
    pub fn mul_into(&self, alpha: f64, x: &DVector<f64>, beta: f64, out: &mut DVector<f64>) {
        let x = x.as_slice();
        for (r, o) in out.iter_mut().enumerate() {
            let dot = match self.span(r) {
                // A bound's row: one entry.
                (first, &[value]) => value * x[first],
                (first, values) => kernels::dot(values, &x[first..first + values.len()]),
            };
            *o = alpha * dot + beta * *o;
        }
    }

    /// `out += alpha G' z`.
    pub fn add_transpose_mul(&self, alpha: f64, z: &DVector<f64>, out: &mut DVector<f64>) {
        let out = out.as_mut_slice();
        for (r, z_r) in z.iter().enumerate() {
            match self.span(r) {
                (first, &[value]) => out[first] += alpha * z_r * value,
                (first, values) => {
                    kernels::axpy(alpha * z_r, values, &mut out[first..first + values.len()]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_hold_each_rows_nonzeros() {
        let g = DMatrix::from_row_slice(
            3,
            4,
            &[1.0, 0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 3.0, 0.0, -1.0],
        );
        let rows = ConstraintRows::new(&g);
        assert_eq!(rows.span(0), (0, &[1.0, 0.0, -2.0][..]));
        assert_eq!(rows.span(1), (0, &[][..]));
        assert_eq!(rows.span(2), (0, &[0.5, 3.0, 0.0, -1.0][..]));
        assert_eq!(rows.leading_columns(0..2), 3);
        assert_eq!(rows.leading_columns(1..2), 0);
    }
}
