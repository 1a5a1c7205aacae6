//! The double integrator: a point mass moving in 1 to 3 axes, state `[p, v]` (positions, then
//! velocities), input the acceleration `a`. Linear, so it is stepped exactly:
//! `p+ = p + T v + T^2/2 a`, `v+ = v + T a`, plus the additive disturbance on the next state.

use kind::{FieldError, ModelKind};
use models::{Quantity, VesselModel};
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// The most axes a vehicle moves in.
pub const MAX_AXES: usize = 3;

static POSITIONS: [Quantity; MAX_AXES] = [
    Quantity::new("x", "m"),
    Quantity::new("y", "m"),
    Quantity::new("z", "m"),
];
static VELOCITIES: [Quantity; MAX_AXES] = [
    Quantity::new("v_x", "m/s"),
    Quantity::new("v_y", "m/s"),
    Quantity::new("v_z", "m/s"),
];
static ACCELERATIONS: [Quantity; MAX_AXES] = [
    Quantity::new("a_x", "m/s^2"),
    Quantity::new("a_y", "m/s^2"),
    Quantity::new("a_z", "m/s^2"),
];

/// `[model] kind = "double_integrator"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoubleIntegratorParams {
    /// Axes of motion, in `1..=3`.
    pub axes: usize,
}

/// The model kind.
#[derive(Debug)]
pub struct DoubleIntegratorKind;

impl ModelKind for DoubleIntegratorKind {
    const NAME: &'static str = "double_integrator";
    type Params = DoubleIntegratorParams;
    type Vessel = kind::NoVesselTable;

    fn build(
        params: &Self::Params,
        _: Option<&Self::Vessel>,
        _sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError> {
        Ok(Box::new(DoubleIntegrator::new(params.axes)?))
    }
}

/// The double integrator in `axes` axes.
#[derive(Debug, Clone, PartialEq)]
pub struct DoubleIntegrator {
    axes: usize,
    states: Vec<Quantity>,
}

impl DoubleIntegrator {
    pub fn new(axes: usize) -> Result<Self, FieldError> {
        kind::section::in_range(axes, 1, MAX_AXES, "model.axes")?;
        let states = POSITIONS[..axes]
            .iter()
            .chain(&VELOCITIES[..axes])
            .cloned()
            .collect();
        Ok(Self { axes, states })
    }

    pub fn axes(&self) -> usize {
        self.axes
    }
}

/// One exact step of one axis: `(p, v)` after `dt` with acceleration `a` held.
pub fn advance(p: f64, v: f64, a: f64, dt: f64) -> (f64, f64) {
    (p + dt * v + 0.5 * dt * dt * a, v + dt * a)
}

impl VesselModel for DoubleIntegrator {
    fn states(&self) -> &[Quantity] {
        &self.states
    }

    fn inputs(&self) -> &[Quantity] {
        &ACCELERATIONS[..self.axes]
    }

    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>, dt: f64) -> DVector<f64> {
        let d = self.axes;
        let mut next = w.clone();
        for axis in 0..d {
            let (p, v) = advance(x[axis], x[d + axis], u[axis], dt);
            next[axis] += p;
            next[d + axis] += v;
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_the_closed_form_of_constant_acceleration() {
        let model = DoubleIntegrator::new(2).expect("two axes");
        let x = DVector::from_vec(vec![1.0, -2.0, 0.5, 0.25]);
        let u = DVector::from_vec(vec![0.2, -0.4]);
        let w = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.01]);
        let next = model.step(&x, &u, &w, 0.5);
        // p + T v + T^2/2 a, v + T a, with T = 0.5.
        let expected = [
            1.0 + 0.25 + 0.025,
            -2.0 + 0.125 - 0.05,
            0.5 + 0.1,
            0.25 - 0.2 + 0.01,
        ];
        for (got, want) in next.iter().zip(expected) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
        let names: Vec<&str> = model.states().iter().map(|q| q.name.as_ref()).collect();
        assert_eq!(names, ["x", "y", "v_x", "v_y"]);
        assert_eq!(model.inputs()[1].unit, "m/s^2");
    }

    #[test]
    fn axes_outside_one_to_three_are_refused_with_the_field() {
        assert_eq!(DoubleIntegrator::new(0).unwrap_err().field, "model.axes");
        assert!(DoubleIntegrator::new(4).is_err());
    }
}
