//! The decoupled surge model of thesis (6.2), integrated with RK4, and the ancillary law
//! (6.12)-(6.13) evaluated at every RK4 stage: `u(t) = u_bar - K (q(t) - q_bar(t))`, with
//! `q_bar` interpolated linearly between the plan's points. Nothing is clamped: the plant
//! records the largest input it applied, so a bound violation is visible, not hidden.

use msgs::tube_platoon::{AncillaryPlan, SubstepSummary, SurgeParams};

/// `q = [x, mu]`.
pub type SurgeState = [f64; 2];

/// One interval's forcing: the nominal input and, optionally, the ancillary plan.
#[derive(Debug, Clone, Copy)]
pub struct Forcing<'a> {
    pub u_bar: f64,
    pub plan: Option<&'a AncillaryPlan>,
}

/// The plan's nominal state at `fraction` in [0, 1] of the interval.
fn nominal_at(plan: &AncillaryPlan, fraction: f64) -> SurgeState {
    let last = plan.nominal_states.len() - 1;
    let position = fraction.clamp(0.0, 1.0) * last as f64;
    let k = (position.floor() as usize).min(last.saturating_sub(1));
    let s = position - k as f64;
    let (a, b) = (&plan.nominal_states[k], &plan.nominal_states[k + 1]);
    [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
}

/// Integrates `[t0, t0 + dt]` in `substeps` RK4 steps. `disturbance(t)` is `[w_x, w_force]`.
/// Returns the end state and, with a plan, what was applied.
pub fn advance(
    params: &SurgeParams,
    substeps: u32,
    state: SurgeState,
    (t0, dt): (f64, f64),
    forcing: Forcing<'_>,
    disturbance: &dyn Fn(f64) -> [f64; 2],
) -> (SurgeState, Option<SubstepSummary>) {
    let (mut max_abs_input, mut max_abs_feedback) = (0.0f64, 0.0f64);
    let mut weighted_input = 0.0;
    let mut input = |t: f64, q: &SurgeState| -> f64 {
        let Some(plan) = forcing.plan else {
            return forcing.u_bar;
        };
        let nominal = nominal_at(plan, (t - t0) / dt);
        let gain = &plan.gain[0];
        let feedback = -(gain[0] * (q[0] - nominal[0]) + gain[1] * (q[1] - nominal[1]));
        let u = forcing.u_bar + feedback;
        max_abs_input = max_abs_input.max(u.abs());
        max_abs_feedback = max_abs_feedback.max(feedback.abs());
        u
    };
    let mut deviations = [0.0f64; 2];
    let h = dt / f64::from(substeps.max(1));
    let mut q = state;
    for step in 0..substeps.max(1) {
        let t = t0 + h * f64::from(step);
        track_deviation(forcing.plan, &q, (t - t0) / dt, &mut deviations);
        let mut f = |t: f64, q: &SurgeState, weight: f64| {
            let w = disturbance(t);
            let u = input(t, q);
            weighted_input += weight * h / 6.0 * u;
            [q[1] + w[0], params.acceleration(q[1], u + w[1])]
        };
        let k1 = f(t, &q, 1.0);
        let k2 = f(t + h / 2.0, &axpy(&q, h / 2.0, &k1), 2.0);
        let k3 = f(t + h / 2.0, &axpy(&q, h / 2.0, &k2), 2.0);
        let k4 = f(t + h, &axpy(&q, h, &k3), 1.0);
        for i in 0..2 {
            q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    track_deviation(forcing.plan, &q, 1.0, &mut deviations);
    let summary = forcing.plan.map(|plan| SubstepSummary {
        nominal_start: plan.nominal_states[0].clone(),
        nominal_end: plan.nominal_states[plan.nominal_states.len() - 1].clone(),
        max_abs_input,
        max_abs_feedback,
        mean_input: weighted_input / dt,
        max_abs_deviation: deviations.to_vec(),
    });
    (q, summary)
}

fn track_deviation(
    plan: Option<&AncillaryPlan>,
    q: &SurgeState,
    fraction: f64,
    out: &mut [f64; 2],
) {
    if let Some(plan) = plan {
        let nominal = nominal_at(plan, fraction);
        for i in 0..2 {
            out[i] = out[i].max((q[i] - nominal[i]).abs());
        }
    }
}

fn axpy(q: &SurgeState, h: f64, k: &SurgeState) -> SurgeState {
    [q[0] + h * k[0], q[1] + h * k[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASV0: SurgeParams = SurgeParams {
        mass_x: 17.0,
        linear_drag: -0.72,
        quadratic_drag: -2.05,
    };

    fn calm(_: f64) -> [f64; 2] {
        [0.0, 0.0]
    }

    #[test]
    fn holding_force_keeps_the_speed() {
        let u = ASV0.holding_force(1.0, 0.0);
        assert!((u - 2.77).abs() < 1e-12);
        let (q, summary) = advance(
            &ASV0,
            10,
            [0.0, 1.0],
            (0.0, 0.1),
            Forcing {
                u_bar: u,
                plan: None,
            },
            &calm,
        );
        assert!((q[1] - 1.0).abs() < 1e-12 && (q[0] - 0.1).abs() < 1e-12);
        assert!(summary.is_none());
    }

    #[test]
    fn feedback_pulls_towards_the_nominal_and_is_recorded() {
        let u = ASV0.holding_force(1.0, 0.0);
        // Nominal: at x = 0.1 m ahead, cruising at 1 m/s over the interval.
        let plan = AncillaryPlan {
            nominal_states: vec![vec![0.1, 1.0], vec![0.2, 1.0]],
            gain: vec![vec![13.0, 23.0]],
        };
        let forcing = Forcing {
            u_bar: u,
            plan: Some(&plan),
        };
        let (q, summary) = advance(&ASV0, 10, [0.0, 1.0], (0.0, 0.1), forcing, &calm);
        let summary = summary.expect("a plan gives a summary");
        assert!(q[1] > 1.0, "the vessel speeds up to catch the nominal");
        // At the start: feedback = -13 * (0 - 0.1) = 1.3 N.
        assert!((summary.max_abs_feedback - 1.3).abs() < 1e-9, "{summary:?}");
        assert!((summary.max_abs_input - (u + 1.3)).abs() < 1e-9);
        assert!((summary.max_abs_deviation[0] - 0.1).abs() < 1e-9);
    }

    #[test]
    fn a_zero_gain_applies_u_bar_and_measures_the_drift() {
        let u = ASV0.holding_force(1.0, 0.0);
        let plan = AncillaryPlan {
            nominal_states: vec![vec![0.0, 1.0], vec![0.05, 1.0], vec![0.1, 1.0]],
            gain: vec![vec![0.0, 0.0]],
        };
        let push = |_: f64| [0.0, 5.0];
        let forcing = Forcing {
            u_bar: u,
            plan: Some(&plan),
        };
        let (q, summary) = advance(&ASV0, 10, [0.0, 1.0], (0.0, 0.1), forcing, &push);
        let summary = summary.expect("summary");
        assert_eq!(summary.max_abs_feedback, 0.0);
        assert!((summary.mean_input - u).abs() < 1e-12);
        assert!((summary.max_abs_input - u).abs() < 1e-12);
        // 5 N on 17 kg for 0.1 s: about 0.029 m/s faster than nominal.
        assert!((summary.max_abs_deviation[1] - (q[1] - 1.0)).abs() < 1e-12);
        assert!((q[1] - 1.0 - 5.0 / 17.0 * 0.1).abs() < 2e-3, "{}", q[1]);
    }
}
