//! The agent model of thesis Section 3.5 (after \[83\]): a unit mass on a hardening-then-softening
//! spring `k' e^{-x1} x1` with viscous damping `h'`, discretised with forward Euler at `T`:
//!
//! ```text
//! x1+ = x1 + T x2
//! x2+ = x2 - T/m (k' e^{-x1} x1 + h' x2 - u + v x2 - w)
//! ```
//!
//! `w` is an external force and `v` a parametric uncertainty on the damping; the disturbance
//! vector is ordered `d = [w, v]` as in the thesis (`d_i = [w_i, v_i]`). Model kind
//! `oscillator`: the plant steps it as the truth and the min-max agents predict with it.

use kind::section::{non_negative, positive};
use kind::{FieldError, ModelKind};
use models::{Quantity, VesselModel};
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// State dimension.
pub const STATE_DIM: usize = 2;
/// Input dimension.
pub const INPUT_DIM: usize = 1;
/// Disturbance dimension, `d = [w, v]`.
pub const DISTURBANCE_DIM: usize = 2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    /// `m`, kg.
    pub mass: f64,
    /// `k'`, N/m.
    pub stiffness: f64,
    /// `h'`, N s/m.
    pub damping: f64,
    /// `T`, s.
    pub sampling_period_s: f64,
}

/// `d/dx1 x1 e^{-x1}`.
fn spring_slope(x1: f64) -> f64 {
    (-x1).exp() * (1.0 - x1)
}

impl Oscillator {
    /// The thesis's values: `m = 1 kg`, `k' = 0.33 N/m`, `h' = 1.1 N s/m`, `T = 0.3 s`.
    pub fn thesis() -> Self {
        Self {
            mass: 1.0,
            stiffness: 0.33,
            damping: 1.1,
            sampling_period_s: 0.3,
        }
    }

    /// One step: `x+ = f(x, u, d)` with `d = [w, v]`.
    pub fn step(&self, x: [f64; 2], u: f64, d: [f64; 2]) -> [f64; 2] {
        let [x1, x2] = x;
        let [w, v] = d;
        let t = self.sampling_period_s;
        let force = self.stiffness * (-x1).exp() * x1 + self.damping * x2 - u + v * x2 - w;
        [x1 + t * x2, x2 - t / self.mass * force]
    }

    /// Jacobians of [`Self::step`] at `(x, d)`: `(df/dx, df/du)`. `df/du = [0, T/m]` does not
    /// depend on the point; it is returned for a uniform interface.
    pub fn jacobians(&self, x: [f64; 2], d: [f64; 2]) -> ([[f64; 2]; 2], [f64; 2]) {
        let t = self.sampling_period_s;
        let gain = t / self.mass;
        let v = d[1];
        let dfdx = [
            [1.0, t],
            [
                -gain * self.stiffness * spring_slope(x[0]),
                1.0 - gain * (self.damping + v),
            ],
        ];
        (dfdx, [0.0, gain])
    }
}

static STATES: [Quantity; STATE_DIM] = [Quantity::new("x1", "m"), Quantity::new("x2", "m/s")];
static INPUTS: [Quantity; INPUT_DIM] = [Quantity::new("u", "N")];
static DISTURBANCES: [Quantity; DISTURBANCE_DIM] =
    [Quantity::new("w", "N"), Quantity::new("v", "N s/m")];

/// `[model] kind = "oscillator"`: `mass > 0`, `stiffness >= 0`, `damping >= 0`; `T` is the
/// scenario's sampling period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillatorParams {
    /// `m`, kg.
    pub mass: f64,
    /// `k'`, N/m.
    pub stiffness: f64,
    /// `h'`, N s/m.
    pub damping: f64,
}

impl OscillatorParams {
    /// The discrete model at `sampling_period_s`, its parameters checked.
    pub fn model(&self, sampling_period_s: f64) -> Result<Oscillator, FieldError> {
        Ok(Oscillator {
            mass: positive(self.mass, "model.mass")?,
            stiffness: non_negative(self.stiffness, "model.stiffness")?,
            damping: non_negative(self.damping, "model.damping")?,
            sampling_period_s,
        })
    }
}

/// The model kind.
#[derive(Debug)]
pub struct OscillatorKind;

impl ModelKind for OscillatorKind {
    const NAME: &'static str = "oscillator";
    type Params = OscillatorParams;
    type Vessel = kind::NoVesselTable;

    fn build(
        params: &Self::Params,
        _: Option<&Self::Vessel>,
        sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError> {
        Ok(Box::new(params.model(sampling_period_s)?))
    }
}

impl VesselModel for Oscillator {
    fn states(&self) -> &[Quantity] {
        &STATES
    }

    fn inputs(&self) -> &[Quantity] {
        &INPUTS
    }

    fn disturbances(&self) -> Option<&[Quantity]> {
        Some(&DISTURBANCES)
    }

    /// Discrete: `dt` is the period the model is stepped at (the plant passes `T`).
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>, dt: f64) -> DVector<f64> {
        let model = Self {
            sampling_period_s: dt,
            ..*self
        };
        // The plant checked the shapes; a short vector still reads as zero, not a panic.
        let at = |v: &DVector<f64>, i: usize| v.get(i).copied().unwrap_or(0.0);
        let next = model.step([at(x, 0), at(x, 1)], at(u, 0), [at(w, 0), at(w, 1)]);
        DVector::from_column_slice(&next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origin_is_an_equilibrium() {
        assert_eq!(
            Oscillator::thesis().step([0.0, 0.0], 0.0, [0.0, 0.0]),
            [0.0, 0.0]
        );
    }

    #[test]
    fn step_matches_the_printed_equations() {
        let model = Oscillator::thesis();
        let next = model.step([1.0, 0.5], 2.0, [0.1, -0.1]);
        let force = 0.33 * (-1.0f64).exp() + 1.1 * 0.5 - 2.0 - 0.1 * 0.5 - 0.1;
        assert!((next[0] - 1.15).abs() < 1e-15);
        assert!((next[1] - (0.5 - 0.3 * force)).abs() < 1e-15);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let model = Oscillator::thesis();
        let (x, u, d) = ([0.7, -0.4], 1.3, [0.05, 0.12]);
        let (dfdx, dfdu) = model.jacobians(x, d);
        let h = 1e-6;
        for col in 0..2 {
            let mut plus = x;
            let mut minus = x;
            plus[col] += h;
            minus[col] -= h;
            let (fp, fm) = (model.step(plus, u, d), model.step(minus, u, d));
            for row in 0..2 {
                let numeric = (fp[row] - fm[row]) / (2.0 * h);
                assert!((numeric - dfdx[row][col]).abs() < 1e-8, "({row},{col})");
            }
        }
        let (fp, fm) = (model.step(x, u + h, d), model.step(x, u - h, d));
        for row in 0..2 {
            assert!(((fp[row] - fm[row]) / (2.0 * h) - dfdu[row]).abs() < 1e-8);
        }
    }
}
