//! Checks and small dense helpers that controllers share: parameter shapes, finite values,
//! neighbour broadcasts, saturation.

use nalgebra::{DMatrix, DVector};

use crate::controller::{ControllerError, NeighbourInfo};

/// State and input dimensions of the agent model `x+ = A x + B u`, `u = K (...)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub n: usize,
    pub m: usize,
}

/// Checks that `A` is n x n, `B` is n x m and `K` is m x n, all finite.
pub fn validate_system(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    gain_k: &DMatrix<f64>,
) -> Result<Dims, ControllerError> {
    let dims = Dims {
        n: a.nrows(),
        m: b.ncols(),
    };
    if dims.n == 0 || dims.m == 0 {
        return Err(ControllerError::InvalidParameter {
            name: "a/b",
            reason: "empty state or input dimension".into(),
        });
    }
    check_shape("a", a, dims.n, dims.n)?;
    check_shape("b", b, dims.n, dims.m)?;
    check_shape("gain_k", gain_k, dims.m, dims.n)?;
    for (what, matrix) in [("a", a), ("b", b), ("gain_k", gain_k)] {
        check_finite(what, matrix.as_slice())?;
    }
    Ok(dims)
}

pub fn check_shape(
    what: &'static str,
    matrix: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), ControllerError> {
    if matrix.shape() == (rows, cols) {
        Ok(())
    } else {
        Err(ControllerError::DimensionMismatch {
            what,
            expected: (rows, cols),
            found: matrix.shape(),
        })
    }
}

pub fn check_vector(
    what: &'static str,
    vector: &DVector<f64>,
    len: usize,
) -> Result<(), ControllerError> {
    if vector.len() != len {
        return Err(ControllerError::DimensionMismatch {
            what,
            expected: (len, 1),
            found: (vector.len(), 1),
        });
    }
    check_finite(what, vector.as_slice())
}

pub fn check_finite(what: &'static str, values: &[f64]) -> Result<(), ControllerError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ControllerError::NonFinite { what })
    }
}

pub fn check_positive(name: &'static str, value: f64) -> Result<(), ControllerError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControllerError::InvalidParameter {
            name,
            reason: format!("must be finite and positive, got {value}"),
        })
    }
}

/// Checks every neighbour's weight and broadcast (dimension, finiteness) and returns
/// `w = sum_j a_ij`, which must be positive for a protocol that averages its neighbours.
pub fn validate_neighbours(
    neighbours: &[NeighbourInfo<'_>],
    n: usize,
) -> Result<f64, ControllerError> {
    let mut weight_sum = 0.0;
    for info in neighbours {
        if !info.weight.is_finite() {
            return Err(ControllerError::NonFinite {
                what: "neighbour weight",
            });
        }
        if info.states.is_empty() {
            return Err(ControllerError::EmptyBroadcast { id: info.id });
        }
        for state in info.states {
            check_vector("neighbour broadcast state", state, n)?;
        }
        weight_sum += info.weight;
    }
    if weight_sum > 0.0 {
        Ok(weight_sum)
    } else {
        Err(ControllerError::NonPositiveWeightSum(weight_sum))
    }
}

/// `L^T` with `S = L L^T`, or an error naming `name` if `S` is not symmetric positive definite.
pub fn cholesky_upper(
    name: &'static str,
    s: &DMatrix<f64>,
) -> Result<DMatrix<f64>, ControllerError> {
    let n = s.nrows();
    check_shape(name, s, n, n)?;
    check_finite(name, s.as_slice())?;
    let asymmetry = (s - s.transpose()).amax();
    if asymmetry > 1e-9 * s.amax().max(1.0) {
        return Err(ControllerError::InvalidParameter {
            name,
            reason: format!("not symmetric (max |S - S'| = {asymmetry:e})"),
        });
    }
    let cholesky = s
        .clone()
        .cholesky()
        .ok_or_else(|| ControllerError::InvalidParameter {
            name,
            reason: "not positive definite".into(),
        })?;
    Ok(cholesky.l().transpose())
}

/// Clamps every component to `[-bound, bound]`.
pub fn saturate(vector: &mut DVector<f64>, bound: f64) {
    vector.apply(|v| *v = v.clamp(-bound, bound));
}

/// `v' P v` without allocating.
pub fn quadratic_form(p: &DMatrix<f64>, v: &DVector<f64>) -> f64 {
    let mut total = 0.0;
    for (j, vj) in v.iter().enumerate() {
        total += vj * p.column(j).dot(v);
    }
    total
}

/// [`check_finite`] over a sequence of vectors.
pub fn check_finite_all(
    what: &'static str,
    vectors: &[DVector<f64>],
) -> Result<(), ControllerError> {
    vectors
        .iter()
        .try_for_each(|v| check_finite(what, v.as_slice()))
}
