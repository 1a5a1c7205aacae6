//! Robust MPC's ancillary law over one sampling period, `u(t) = u_bar - K (x(t) - x_bar(t))`,
//! evaluated wherever a continuous model's integrator evaluates its input, and what the plant
//! records of it. `x_bar` is interpolated linearly between the plan's nominal states, evenly
//! spaced over the period (first at its start, last at its end). Nothing is clamped: the
//! record holds the largest input applied, so a bound violation is visible, not hidden.

use msgs::agent_to_plant::AncillaryPlan;
use msgs::plant_to_coordinator::SubstepSummary;
use nalgebra::DVector;

use crate::integrate::{rk4_step, Stage};

/// The input over one period, as the plant hands it to [`crate::VesselModel::advance`].
#[derive(Debug, Clone, Copy)]
pub enum PeriodInput<'a> {
    /// Held over the period (zero-order hold).
    Held(&'a DVector<f64>),
    /// The nominal input `u_bar` with the plan's feedback around its nominal trajectory.
    Ancillary {
        u_bar: &'a DVector<f64>,
        plan: &'a AncillaryPlan,
    },
}

impl PeriodInput<'_> {
    /// The held input, or the nominal one of an ancillary law.
    pub fn nominal(&self) -> &DVector<f64> {
        match self {
            Self::Held(u) | Self::Ancillary { u_bar: u, .. } => u,
        }
    }
}

/// `x_bar` at `fraction` in [0, 1] of the period.
fn nominal_at(plan: &AncillaryPlan, fraction: f64, out: &mut [f64]) {
    let last = plan.nominal_states.len() - 1;
    let position = fraction.clamp(0.0, 1.0) * last as f64;
    let k = (position.floor() as usize).min(last.saturating_sub(1));
    let s = position - k as f64;
    let (a, b) = (&plan.nominal_states[k], &plan.nominal_states[k + 1]);
    for (i, value) in out.iter_mut().enumerate() {
        *value = a[i] + s * (b[i] - a[i]);
    }
}

/// What an integration saw of the law: the extremes, the RK4-weighted mean input, the
/// deviations at the sub-step grid points.
struct Record {
    max_abs_input: f64,
    max_abs_feedback: f64,
    weighted_input: Vec<f64>,
    deviation: Vec<f64>,
    nominal: Vec<f64>,
}

impl Record {
    fn new(n: usize, m: usize) -> Self {
        Self {
            max_abs_input: 0.0,
            max_abs_feedback: 0.0,
            weighted_input: vec![0.0; m],
            deviation: vec![0.0; n],
            nominal: vec![0.0; n],
        }
    }

    fn track_deviation(&mut self, plan: &AncillaryPlan, x: &[f64], fraction: f64) {
        nominal_at(plan, fraction, &mut self.nominal);
        for (i, d) in self.deviation.iter_mut().enumerate() {
            *d = d.max((x[i] - self.nominal[i]).abs());
        }
    }
}

/// The input at time `t` (fraction `fraction` of the period) in state `x`, into `u`.
fn input_at(input: PeriodInput<'_>, record: &mut Record, fraction: f64, x: &[f64], u: &mut [f64]) {
    let PeriodInput::Ancillary { u_bar, plan } = input else {
        u.copy_from_slice(input.nominal().as_slice());
        return;
    };
    nominal_at(plan, fraction, &mut record.nominal);
    for (j, (value, gain)) in u.iter_mut().zip(&plan.gain).enumerate() {
        let mut correction = gain[0] * (x[0] - record.nominal[0]);
        for k in 1..x.len() {
            correction += gain[k] * (x[k] - record.nominal[k]);
        }
        let feedback = -correction;
        *value = u_bar[j] + feedback;
        record.max_abs_input = record.max_abs_input.max(value.abs());
        record.max_abs_feedback = record.max_abs_feedback.max(feedback.abs());
    }
}

/// The state derivative `f(t, x, u)` of a continuous model.
pub type Derivative<'a> = &'a dyn Fn(f64, &[f64], &[f64]) -> Vec<f64>;

/// `substeps` classic RK4 steps of `dx/dt = f(t, x, u)` over `[t0, t0 + dt]`, the input from
/// `input` at every stage (the law's feedback on the stage's state). Returns the end state
/// and, for an ancillary law, what it applied.
pub fn rk4_with_input(
    f: Derivative<'_>,
    input: PeriodInput<'_>,
    x0: &[f64],
    (t0, dt): (f64, f64),
    substeps: u32,
) -> (Vec<f64>, Option<SubstepSummary>) {
    let n = x0.len();
    let m = input.nominal().len();
    let mut record = Record::new(n, m);
    let plan = match input {
        PeriodInput::Ancillary { plan, .. } => Some(plan),
        PeriodInput::Held(_) => None,
    };
    let substeps = substeps.max(1);
    let h = dt / f64::from(substeps);
    let mut x = x0.to_vec();
    let mut u = vec![0.0; m];
    for step in 0..substeps {
        let t = t0 + h * f64::from(step);
        if let Some(plan) = plan {
            record.track_deviation(plan, &x, (t - t0) / dt);
        }
        let mut stage = |stage: Stage, x: &Vec<f64>| {
            input_at(input, &mut record, (stage.t - t0) / dt, x, &mut u);
            for (sum, value) in record.weighted_input.iter_mut().zip(&u) {
                *sum += stage.weight * h / 6.0 * value;
            }
            f(stage.t, x, &u)
        };
        x = rk4_step(&mut stage, t, &x, h);
    }
    let summary = plan.map(|plan| {
        record.track_deviation(plan, &x, 1.0);
        SubstepSummary {
            nominal_start: plan.nominal_states[0].clone(),
            nominal_end: plan.nominal_states[plan.nominal_states.len() - 1].clone(),
            max_abs_input: record.max_abs_input,
            max_abs_feedback: record.max_abs_feedback,
            mean_input: record.weighted_input.iter().map(|w| w / dt).collect(),
            max_abs_deviation: record.deviation,
        }
    });
    (x, summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit mass pushed by the input: `x' = v`, `v' = u`.
    fn cart(_: f64, x: &[f64], u: &[f64]) -> Vec<f64> {
        vec![x[1], u[0]]
    }

    #[test]
    fn a_held_input_integrates_exactly_and_records_nothing() {
        let u = DVector::from_element(1, 2.0);
        let (x, summary) = rk4_with_input(&cart, PeriodInput::Held(&u), &[0.0, 1.0], (0.0, 1.0), 4);
        // x(1) = 1 + 1, v(1) = 1 + 2: RK4 is exact for a quadratic.
        assert!(
            (x[0] - 2.0).abs() < 1e-12 && (x[1] - 3.0).abs() < 1e-12,
            "{x:?}"
        );
        assert!(summary.is_none());
    }

    #[test]
    fn the_law_pulls_towards_the_nominal_and_is_recorded() {
        let u_bar = DVector::from_element(1, 0.0);
        let plan = AncillaryPlan {
            nominal_states: vec![vec![0.1, 1.0], vec![0.2, 1.0]],
            gain: vec![vec![13.0, 23.0]],
        };
        let input = PeriodInput::Ancillary {
            u_bar: &u_bar,
            plan: &plan,
        };
        let (x, summary) = rk4_with_input(&cart, input, &[0.0, 1.0], (0.0, 0.1), 10);
        let summary = summary.expect("a law gives a summary");
        assert!(x[1] > 1.0, "the vessel speeds up to catch the nominal");
        // At the start: feedback = -13 * (0 - 0.1) = 1.3.
        assert!((summary.max_abs_feedback - 1.3).abs() < 1e-9, "{summary:?}");
        assert!((summary.max_abs_input - 1.3).abs() < 1e-9);
        assert!((summary.max_abs_deviation[0] - 0.1).abs() < 1e-9);
        assert!(summary.mean_input[0] > 0.0 && summary.mean_input[0] < 1.3);
    }
}
