//! Matrices of a section, written as arrays of rows: shape and definiteness checks that name
//! the field.

use nalgebra::DMatrix;

use crate::section::FieldError;

/// A matrix as a scenario file writes it: an array of rows.
pub type Rows = Vec<Vec<f64>>;

/// Relative tolerance of the symmetry check: values printed with rounding by another tool pass.
pub const SYMMETRY_RELATIVE_TOLERANCE: f64 = 1e-9;

/// Converts an array of rows to a matrix, rejecting empty and ragged input
/// (nalgebra would panic or silently mis-shape on those).
pub fn matrix(rows: &[Vec<f64>], field: &str) -> Result<DMatrix<f64>, FieldError> {
    let Some(first) = rows.first() else {
        return Err(FieldError::new(field, "must have at least one row"));
    };
    let cols = first.len();
    if cols == 0 {
        return Err(FieldError::new(
            field,
            "row 0 is empty, rows need at least one entry",
        ));
    }
    if let Some((i, row)) = rows.iter().enumerate().find(|(_, row)| row.len() != cols) {
        let reason = format!(
            "row {i} has {} entries, expected {cols} (like row 0)",
            row.len()
        );
        return Err(FieldError::new(field, reason));
    }
    Ok(DMatrix::from_fn(rows.len(), cols, |i, j| rows[i][j]))
}

/// Requires `m` to be `rows x cols`; `what` explains where the expected
/// shape comes from (e.g. "m x n").
pub fn expect_shape(
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
    field: &str,
    what: &str,
) -> Result<(), FieldError> {
    if m.shape() == (rows, cols) {
        return Ok(());
    }
    let reason = format!(
        "is {}x{}, expected {what} = {rows}x{cols}",
        m.nrows(),
        m.ncols()
    );
    Err(FieldError::new(field, reason))
}

/// Converts a matrix field and checks its shape in one step.
pub fn shaped(
    rows: &[Vec<f64>],
    shape: (usize, usize),
    field: &str,
    what: &str,
) -> Result<DMatrix<f64>, FieldError> {
    let m = matrix(rows, field)?;
    expect_shape(&m, shape.0, shape.1, field, what)?;
    Ok(m)
}

/// Requires a symmetric positive definite matrix, as cost weights must be
/// for the MPC problem to be a strictly convex QP.
///
/// Symmetry is checked with a tolerance relative to the largest entry, so
/// values printed from another tool with rounding still pass; definiteness is
/// decided by attempting a Cholesky factorisation.
pub fn symmetric_positive_definite(m: &DMatrix<f64>, field: &str) -> Result<(), FieldError> {
    if !m.is_square() {
        return Err(FieldError::new(
            field,
            format!("must be square, but is {}x{}", m.nrows(), m.ncols()),
        ));
    }
    let scale = m.amax();
    let tolerance = SYMMETRY_RELATIVE_TOLERANCE * scale;
    for i in 0..m.nrows() {
        for j in (i + 1)..m.ncols() {
            if (m[(i, j)] - m[(j, i)]).abs() > tolerance {
                let reason = format!(
                    "must be symmetric, but entry ({i},{j}) = {} and ({j},{i}) = {}",
                    m[(i, j)],
                    m[(j, i)]
                );
                return Err(FieldError::new(field, reason));
            }
        }
    }
    if nalgebra::Cholesky::new(m.clone()).is_none() {
        return Err(FieldError::new(
            field,
            "must be positive definite (Cholesky factorisation failed)",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ragged_rows_are_rejected_with_row_number() {
        let err = matrix(&[vec![1.0, 2.0], vec![3.0]], "model.b").unwrap_err();
        assert_eq!(err.field, "model.b");
        assert_eq!(err.reason, "row 1 has 1 entries, expected 2 (like row 0)");
    }

    #[test]
    fn empty_matrix_and_empty_rows_are_rejected() {
        assert!(matrix(&[], "a")
            .unwrap_err()
            .reason
            .contains("at least one row"));
        assert!(matrix(&[vec![]], "a").unwrap_err().reason.contains("empty"));
    }

    #[test]
    fn matrix_is_row_major() {
        let m = matrix(&[vec![1.0, 2.0], vec![3.0, 4.0]], "a").expect("valid");
        assert_eq!(m[(0, 1)], 2.0);
        assert_eq!(m[(1, 0)], 3.0);
    }

    #[test]
    fn shape_mismatch_explains_expectation() {
        let err = shaped(&[vec![1.0]], (1, 2), "controller.gain_k", "m x n").unwrap_err();
        assert_eq!(err.reason, "is 1x1, expected m x n = 1x2");
    }

    #[test]
    fn symmetry_uses_relative_tolerance() {
        let nearly = DMatrix::from_row_slice(2, 2, &[1e6, 1.0, 1.0 + 1e-6, 1e6]);
        assert!(symmetric_positive_definite(&nearly, "s").is_ok());
        let not = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.4, 1.0]);
        assert!(symmetric_positive_definite(&not, "s")
            .unwrap_err()
            .reason
            .contains("symmetric"));
    }

    #[test]
    fn semidefinite_and_indefinite_are_rejected() {
        let semi = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        assert!(symmetric_positive_definite(&semi, "s")
            .unwrap_err()
            .reason
            .contains("positive definite"));
        let indef = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        assert!(symmetric_positive_definite(&indef, "s").is_err());
        let zero = DMatrix::zeros(1, 1);
        assert!(symmetric_positive_definite(&zero, "s").is_err());
    }

    #[test]
    fn non_square_is_rejected_not_panicking() {
        let m = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        assert!(symmetric_positive_definite(&m, "s")
            .unwrap_err()
            .reason
            .contains("square"));
    }
}
