//! Vessel dynamics. Continuous models are integrated with classic RK4 at a sub-step of the
//! sampling period, the input and disturbance held over the period (zero-order hold).

use msgs::auv::AuvParams;
use msgs::coordinator_to_all::ModelSetup;
use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone)]
pub enum Dynamics {
    LinearDiscrete {
        a: DMatrix<f64>,
        b: DMatrix<f64>,
    },
    LinearContinuous {
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        substeps: u32,
    },
    /// The Chapter 5 AUV, see [`crate::models::auv`].
    Auv3Dof {
        params: AuvParams,
        substeps: u32,
    },
}

impl Dynamics {
    pub fn from_setup(model: &ModelSetup) -> Self {
        match model {
            ModelSetup::LinearDiscrete { a, b } => Self::LinearDiscrete {
                a: a.to_nalgebra(),
                b: b.to_nalgebra(),
            },
            ModelSetup::LinearContinuous { a, b, substeps } => Self::LinearContinuous {
                a: a.to_nalgebra(),
                b: b.to_nalgebra(),
                substeps: (*substeps).max(1),
            },
            ModelSetup::Auv3Dof { params, substeps } => Self::Auv3Dof {
                params: *params,
                substeps: (*substeps).max(1),
            },
        }
    }

    /// The state one sampling period `dt` later, with input `u` and disturbance `w` held.
    pub fn step(
        &self,
        x: &DVector<f64>,
        u: &DVector<f64>,
        w: &DVector<f64>,
        dt: f64,
    ) -> DVector<f64> {
        match self {
            Self::LinearDiscrete { a, b } => a * x + b * u + w,
            Self::LinearContinuous { a, b, substeps } => {
                let forcing = b * u + w;
                let h = dt / f64::from(*substeps);
                let mut state = x.clone();
                for _ in 0..*substeps {
                    state = rk4_step(|s| a * s + &forcing, &state, h);
                }
                state
            }
            Self::Auv3Dof { params, substeps } => {
                // An additive disturbance is not meaningful for the AUV; the ocean current is
                // handled by `Vessel::advance`. A zero `w` here is the nominal model.
                crate::models::auv::step(params, *substeps, x, u, 0.0, dt, false).0
            }
        }
    }

    /// Whether a state has left the region where a run still means anything.
    pub fn diverged(&self, state: &DVector<f64>) -> bool {
        match self {
            Self::Auv3Dof { .. } => crate::models::auv::diverged(state),
            _ => state
                .iter()
                .any(|x| !x.is_finite() || x.abs() > DIVERGENCE_BOUND),
        }
    }
}

/// A linear model's state beyond this magnitude (or non-finite) ends the run as diverged.
const DIVERGENCE_BOUND: f64 = 1e9;

/// One classic Runge-Kutta step of `dx/dt = f(x)` over `h`.
pub fn rk4_step(
    f: impl Fn(&DVector<f64>) -> DVector<f64>,
    x: &DVector<f64>,
    h: f64,
) -> DVector<f64> {
    let k1 = f(x);
    let k2 = f(&(x + &k1 * (h / 2.0)));
    let k3 = f(&(x + &k2 * (h / 2.0)));
    let k4 = f(&(x + &k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_model_is_stepped_exactly() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.15, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.5, 0.5]);
        let model = Dynamics::LinearDiscrete { a, b };
        let next = model.step(
            &DVector::from_vec(vec![1.0, 2.0]),
            &DVector::from_vec(vec![0.2]),
            &DVector::zeros(2),
            1.0,
        );
        // x+ = A x + B u: [2 + 0.1, -1.15 + 0.1]
        assert!((next - DVector::from_vec(vec![2.1, -1.05])).amax() < 1e-15);
    }

    #[test]
    fn rk4_matches_the_exponential() {
        // dx/dt = -x: x(1) = e^-1; RK4 with 10 sub-steps is accurate to ~1e-7.
        let model = Dynamics::LinearContinuous {
            a: DMatrix::from_element(1, 1, -1.0),
            b: DMatrix::from_element(1, 1, 0.0),
            substeps: 10,
        };
        let next = model.step(
            &DVector::from_element(1, 1.0),
            &DVector::zeros(1),
            &DVector::zeros(1),
            1.0,
        );
        assert!((next[0] - (-1.0f64).exp()).abs() < 1e-6, "{}", next[0]);
    }
}
