//! Dense matrices on the wire: row-major, with their shape, checked when decoded.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, ValidationError};

/// A state or input vector on the wire.
pub type StateVec = Vec<f64>;

/// A dense row-major matrix. The shape travels with the data so a receiver can reject a
/// matrix whose length does not match it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Matrix {
    pub rows: u32,
    pub cols: u32,
    pub data: Vec<f64>,
}

impl Matrix {
    pub fn from_nalgebra(matrix: &nalgebra::DMatrix<f64>) -> Self {
        let (rows, cols) = matrix.shape();
        let data = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| matrix[(r, c)]))
            .collect();
        // Shapes come from validated scenarios, far below u32::MAX.
        Self {
            rows: rows as u32,
            cols: cols as u32,
            data,
        }
    }

    pub fn to_nalgebra(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_row_slice(self.rows as usize, self.cols as usize, &self.data)
    }

    pub fn shape(&self) -> (usize, usize) {
        (self.rows as usize, self.cols as usize)
    }

    /// Checks length against shape, finiteness, and (when given) the expected shape.
    pub fn check(
        &self,
        field: &'static str,
        expected: Option<(usize, usize)>,
    ) -> Result<(), ValidationError> {
        if self.rows as usize * self.cols as usize != self.data.len() {
            return Err(ValidationError::new(
                field,
                format!(
                    "{}x{} matrix with {} elements",
                    self.rows,
                    self.cols,
                    self.data.len()
                ),
            ));
        }
        if let Some(shape) = expected {
            if shape != self.shape() {
                return Err(ValidationError::new(
                    field,
                    format!(
                        "shape {}x{}, expected {}x{}",
                        self.rows, self.cols, shape.0, shape.1
                    ),
                ));
            }
        }
        check_finite(field, &self.data)
    }
}

/// Checks a vector's length and finiteness.
pub(crate) fn check_vector(
    field: &'static str,
    values: &[f64],
    len: usize,
) -> Result<(), ValidationError> {
    if values.len() != len {
        return Err(ValidationError::new(
            field,
            format!("length {}, expected {len}", values.len()),
        ));
    }
    check_finite(field, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_nalgebra() {
        let m = nalgebra::DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let wire = Matrix::from_nalgebra(&m);
        assert_eq!(wire.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(wire.to_nalgebra(), m);
    }

    #[test]
    fn rejects_wrong_length_and_nan() {
        let short = Matrix {
            rows: 2,
            cols: 2,
            data: vec![1.0; 3],
        };
        assert!(short.check("m", None).is_err());
        let nan = Matrix {
            rows: 1,
            cols: 2,
            data: vec![1.0, f64::NAN],
        };
        assert!(nan.check("m", None).is_err());
        let ok = Matrix {
            rows: 1,
            cols: 2,
            data: vec![1.0, 2.0],
        };
        assert!(ok.check("m", Some((2, 1))).is_err());
        assert!(ok.check("m", Some((1, 2))).is_ok());
    }
}
