//! The linear vessel models as model kinds: `linear_discrete` (`x+ = A x + B u + w`, stepped
//! exactly) and `linear_continuous` (`dx/dt = A x + B u + w`, RK4 at `substeps` sub-steps per
//! period, input and disturbance held). A controller kind that predicts with `A` and `B` reads
//! them from the model's section with [`matrices`].

use kind::matrix::{matrix, Rows};
use kind::section::in_range;
use kind::{FieldError, ModelKind};
use models::{Quantity, VesselModel};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Bounds and default of `substeps` (`linear_continuous`).
pub const MIN_SUBSTEPS: u32 = 1;
pub const MAX_SUBSTEPS: u32 = 10_000;
pub const DEFAULT_SUBSTEPS: u32 = 10;

/// `[model] kind = "linear_discrete"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearDiscreteParams {
    /// `A`, n x n.
    pub a: Rows,
    /// `B`, n x m.
    pub b: Rows,
}

/// `[model] kind = "linear_continuous"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearContinuousParams {
    pub a: Rows,
    pub b: Rows,
    /// RK4 sub-steps per sampling period, in `1..=10000` (default 10).
    pub substeps: Option<u32>,
}

/// `A` must be square (n x n), `B` must have n rows; `m` = columns of `B` >= 1 by the
/// non-empty-row rule of [`matrix`].
fn checked(a: &Rows, b: &Rows) -> Result<(DMatrix<f64>, DMatrix<f64>), FieldError> {
    let a = matrix(a, "model.a")?;
    let n = a.nrows();
    if a.ncols() != n {
        let reason = format!("must be square, but is {}x{}", n, a.ncols());
        return Err(FieldError::new("model.a", reason));
    }
    let b = matrix(b, "model.b")?;
    if b.nrows() != n {
        let reason = format!(
            "has {} rows, expected n = {n} (the size of model.a)",
            b.nrows()
        );
        return Err(FieldError::new("model.b", reason));
    }
    Ok((a, b))
}

/// The discrete model kind.
#[derive(Debug)]
pub struct LinearDiscreteKind;

impl ModelKind for LinearDiscreteKind {
    const NAME: &'static str = "linear_discrete";
    type Params = LinearDiscreteParams;
    type Vessel = kind::NoVesselTable;

    fn build(
        params: &Self::Params,
        _: Option<&Self::Vessel>,
        _: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError> {
        let (a, b) = checked(&params.a, &params.b)?;
        Ok(Box::new(Linear::new(a, b, None)))
    }
}

/// The continuous model kind.
#[derive(Debug)]
pub struct LinearContinuousKind;

impl ModelKind for LinearContinuousKind {
    const NAME: &'static str = "linear_continuous";
    type Params = LinearContinuousParams;
    type Vessel = kind::NoVesselTable;

    fn build(
        params: &Self::Params,
        _: Option<&Self::Vessel>,
        _: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError> {
        let (a, b) = checked(&params.a, &params.b)?;
        let substeps = params.substeps.unwrap_or(DEFAULT_SUBSTEPS);
        let substeps = in_range(substeps, MIN_SUBSTEPS, MAX_SUBSTEPS, "model.substeps")?;
        Ok(Box::new(Linear::new(a, b, Some(substeps))))
    }
}

/// `(A, B)` of a linear model's section, given the model kind's name and its bytes (from
/// `kind::Fleet::model_params` or an agent's setup); `None` for any other model.
pub fn matrices(model: &str, params: &[u8]) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let (a, b) = match model {
        LinearDiscreteKind::NAME => {
            let p: LinearDiscreteParams = kind::decode_params(params).ok()?;
            (p.a, p.b)
        }
        LinearContinuousKind::NAME => {
            let p: LinearContinuousParams = kind::decode_params(params).ok()?;
            (p.a, p.b)
        }
        _ => return None,
    };
    checked(&a, &b).ok()
}

/// `x+ = A x + B u + w` (`substeps: None`) or `dx/dt = A x + B u + w` by RK4.
#[derive(Debug, Clone, PartialEq)]
pub struct Linear {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    substeps: Option<u32>,
    states: Vec<Quantity>,
    inputs: Vec<Quantity>,
}

impl Linear {
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>, substeps: Option<u32>) -> Self {
        let states = Quantity::numbered("x", a.nrows(), "1");
        let inputs = Quantity::numbered("u", b.ncols(), "1");
        Self {
            a,
            b,
            substeps,
            states,
            inputs,
        }
    }
}

impl VesselModel for Linear {
    fn states(&self) -> &[Quantity] {
        &self.states
    }

    fn inputs(&self) -> &[Quantity] {
        &self.inputs
    }

    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>, dt: f64) -> DVector<f64> {
        let (a, b) = (&self.a, &self.b);
        match self.substeps {
            None => a * x + b * u + w,
            Some(substeps) => {
                let forcing = b * u + w;
                models::integrate::rk4(
                    |_, s: &DVector<f64>| a * s + &forcing,
                    x,
                    (0.0, dt),
                    substeps,
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_discrete_model_is_stepped_exactly() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.15, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.5, 0.5]);
        let model = Linear::new(a, b, None);
        let next = model.step(
            &DVector::from_vec(vec![1.0, 2.0]),
            &DVector::from_vec(vec![0.2]),
            &DVector::zeros(2),
            1.0,
        );
        // x+ = A x + B u: [2 + 0.1, -1.15 + 0.1]
        assert!((next - DVector::from_vec(vec![2.1, -1.05])).amax() < 1e-15);
        assert_eq!(model.states()[1].name, "x2");
    }

    #[test]
    fn rk4_matches_the_exponential() {
        // dx/dt = -x: x(1) = e^-1; RK4 with 10 sub-steps is accurate to ~1e-7.
        let model = Linear::new(
            DMatrix::from_element(1, 1, -1.0),
            DMatrix::from_element(1, 1, 0.0),
            Some(10),
        );
        let next = model.step(
            &DVector::from_element(1, 1.0),
            &DVector::zeros(1),
            &DVector::zeros(1),
            1.0,
        );
        assert!((next[0] - (-1.0f64).exp()).abs() < 1e-6, "{}", next[0]);
    }

    #[test]
    fn substeps_default_to_ten() {
        let params = |substeps| LinearContinuousParams {
            a: vec![vec![0.0, 1.0], vec![-1.0, -0.2]],
            b: vec![vec![0.0], vec![1.0]],
            substeps,
        };
        let (x, u, w) = (
            DVector::from_vec(vec![1.0, 0.0]),
            DVector::from_vec(vec![0.3]),
            DVector::zeros(2),
        );
        let step = |substeps| {
            let model = LinearContinuousKind::build(&params(substeps), None, 1.0).expect("valid");
            model.step(&x, &u, &w, 1.0)
        };
        assert_eq!(step(None), step(Some(DEFAULT_SUBSTEPS)));
        assert_ne!(step(None), step(Some(1)));
        let error = LinearContinuousKind::build(&params(Some(0)), None, 1.0).unwrap_err();
        assert_eq!(error.field, "model.substeps");
    }

    #[test]
    fn misshaped_matrices_name_the_field() {
        let params = LinearDiscreteParams {
            a: vec![vec![1.0, 0.0, 0.0], vec![0.0, 1.0, 0.0]],
            b: vec![vec![1.0], vec![1.0]],
        };
        let error = LinearDiscreteKind::build(&params, None, 1.0).unwrap_err();
        assert_eq!(error.field, "model.a");
        assert_eq!(error.reason, "must be square, but is 2x3");
        let bytes = msgs_roundtrip(&params);
        assert!(matrices("linear_discrete", &bytes).is_none());
        assert!(matrices("oscillator", &bytes).is_none());
    }

    fn msgs_roundtrip(params: &LinearDiscreteParams) -> Vec<u8> {
        kind::encode_params(params)
    }
}
