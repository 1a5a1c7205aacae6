//! Shape and definiteness checks for matrices and vectors from the file.

use nalgebra::DVector;

use crate::error::FieldError;

/// Converts a vector field, requiring length `n` (the state dimension).
pub(crate) fn vector(values: &[f64], n: usize, field: &str) -> Result<DVector<f64>, FieldError> {
    vector_of(values, n, &format!("n = {n} (the state dimension)"), field)
}

/// Converts a vector field, requiring length `len`; `what` names that length in the error.
pub(crate) fn vector_of(
    values: &[f64],
    len: usize,
    what: &str,
    field: &str,
) -> Result<DVector<f64>, FieldError> {
    if values.len() != len {
        let reason = format!("has {} entries, expected {what}", values.len());
        return Err(FieldError::new(field, reason));
    }
    Ok(DVector::from_column_slice(values))
}

/// Like [`vector`], additionally requiring every entry >= 0 (bounds and amplitudes).
#[cfg(test)]
pub(crate) fn non_negative_vector(
    values: &[f64],
    n: usize,
    field: &str,
) -> Result<DVector<f64>, FieldError> {
    non_negative_vector_of(values, n, &format!("n = {n} (the state dimension)"), field)
}

/// Like [`vector_of`], additionally requiring every entry >= 0 (bounds and amplitudes).
pub(crate) fn non_negative_vector_of(
    values: &[f64],
    len: usize,
    what: &str,
    field: &str,
) -> Result<DVector<f64>, FieldError> {
    let v = vector_of(values, len, what, field)?;
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| **x < 0.0) {
        return Err(FieldError::new(
            field,
            format!("entry {i} is {x}, must be >= 0"),
        ));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_check_length_and_sign() {
        assert!(vector(&[1.0], 2, "v")
            .unwrap_err()
            .reason
            .contains("expected n = 2"));
        assert!(non_negative_vector(&[1.0, -0.1], 2, "v")
            .unwrap_err()
            .reason
            .contains("entry 1"));
        assert_eq!(
            non_negative_vector(&[0.0, 1.0], 2, "v").expect("ok").len(),
            2
        );
    }
}
