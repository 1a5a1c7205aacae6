//! A candidate plan of problem (3.4) and its exact (nonlinear) evaluation over the uncertainty
//! scenarios.
//!
//! A plan is `H` open-loop inputs followed, on stages `H .. N-1`, by the feedback policy
//! `mu_s(x) = a_s kappa(x) + b_s ||x||^2 + c_s` (thesis Section 3.5). The max over `D_i` is taken
//! over a finite set of disturbances held over the horizon: the nominal `d = 0` and the four
//! vertices of the box `|w| <= w_bar`, `|v| <= v_bar`. Evaluating a plan rolls the true model
//! out in every scenario; the sequential convex programme only proposes plans, this module
//! decides whether they are better.

use crate::model::Oscillator;

/// Disturbance scenarios: the nominal first (its trajectory is the one broadcast), then the
/// vertices of `D_i`.
pub const SCENARIOS: usize = 5;

pub type State = [f64; 2];

/// Scenario `sigma`'s disturbance `d = [w, v]`.
pub fn scenario_disturbance(sigma: usize, w_bound: f64, v_bound: f64) -> [f64; 2] {
    match sigma {
        0 => [0.0, 0.0],
        1 => [w_bound, v_bound],
        2 => [w_bound, -v_bound],
        3 => [-w_bound, v_bound],
        _ => [-w_bound, -v_bound],
    }
}

/// Policy coefficients `[a, b, c]` of one stage.
pub type Policy = [f64; 3];

/// The terminal controller as a policy: `a = 1, b = 0, c = 0`.
pub const TERMINAL_POLICY: Policy = [1.0, 0.0, 0.0];

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Triggering interval `H`: stages `0 .. H` are open loop.
    pub interval: usize,
    /// `u(s)` for `s < H` (entries at `s >= H` are kept as warm-start data only).
    pub open_loop: Vec<f64>,
    /// `[a_s, b_s, c_s]` for `s >= H` (entries at `s < H` are unused; index 0 always is).
    pub policy: Vec<Policy>,
}

impl Plan {
    /// The terminal controller on every stage, open-loop part from its nominal rollout.
    pub fn terminal(horizon: usize) -> Self {
        Self {
            interval: 1,
            open_loop: vec![0.0; horizon],
            policy: vec![TERMINAL_POLICY; horizon],
        }
    }

    pub fn input(&self, stage: usize, x: State, gain: [f64; 2]) -> f64 {
        if stage < self.interval {
            self.open_loop[stage]
        } else {
            policy_input(self.policy[stage], x, gain)
        }
    }
}

pub fn policy_input(policy: Policy, x: State, gain: [f64; 2]) -> f64 {
    let [a, b, c] = policy;
    a * (gain[0] * x[0] + gain[1] * x[1]) + b * (x[0] * x[0] + x[1] * x[1]) + c
}

/// Everything a plan is judged against at one trigger.
#[derive(Debug, Clone)]
pub struct Stage {
    pub model: Oscillator,
    pub horizon: usize,
    pub gain: [f64; 2],
    pub state_weight: [[f64; 2]; 2],
    pub coupling_weight: [[f64; 2]; 2],
    pub input_weight: f64,
    pub terminal_weight: [[f64; 2]; 2],
    pub terminal_level: f64,
    pub h_bar: f64,
    pub u_max: f64,
    pub position_max: f64,
    pub w_bound: f64,
    pub v_bound: f64,
}

/// What the neighbours and the own previous broadcast say at this trigger.
#[derive(Debug, Clone, Default)]
pub struct Context {
    pub x0: State,
    /// `x_j(s | t_k)`, `s = 0 .. N-1`, one vector per neighbour (the coupling terms).
    pub neighbours: Vec<Vec<State>>,
    /// `x_b(s + t_k - t_{k-1} | t_{k-1})`, `s = 0 ..= N`; `None` at `t_0` (no constraint).
    pub consistency_reference: Option<Vec<State>>,
    pub consistency_bound: f64,
    /// The step's deadline (`kind::StepContext::deadline`): no SCP iteration starts after it,
    /// and each subproblem gets the time left as Clarabel's `time_limit`.
    pub deadline: Option<std::time::Instant>,
}

/// One scenario's exact rollout.
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    pub states: Vec<State>,
    pub inputs: Vec<f64>,
}

/// The exact evaluation of a plan over all scenarios.
#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    pub rollouts: Vec<Rollout>,
    /// `max_sigma J_sigma`: the min-max objective of the plan.
    pub worst_cost: f64,
    /// `J_0`: the cost of the nominal scenario (`d = 0`).
    pub nominal_cost: f64,
    /// The scenario whose cost is `worst_cost` (the first, on a tie).
    pub worst_scenario: usize,
    /// Total constraint violation over all scenarios (0 = feasible).
    pub violation: f64,
    /// Largest `||x(s) - x_b(...)|| / Delta` over scenarios and stages `1..=N`.
    pub consistency_use: f64,
}

/// `x' M x`.
pub fn quad(m: &[[f64; 2]; 2], x: State) -> f64 {
    x[0] * (m[0][0] * x[0] + m[0][1] * x[1]) + x[1] * (m[1][0] * x[0] + m[1][1] * x[1])
}

fn diff(x: State, y: State) -> State {
    [x[0] - y[0], x[1] - y[1]]
}

fn norm(x: State) -> f64 {
    x[0].hypot(x[1])
}

impl Stage {
    /// Weight of stage `s` in (3.4): `1 / h_bar` on the first `H` stages.
    pub fn stage_weight(&self, stage: usize, interval: usize) -> f64 {
        if stage < interval {
            1.0 / self.h_bar
        } else {
            1.0
        }
    }

    /// The stage cost `L_i` without its weight.
    pub fn stage_cost(&self, x: State, u: f64, neighbours: &[Vec<State>], stage: usize) -> f64 {
        let coupling: f64 = neighbours
            .iter()
            .map(|xj| quad(&self.coupling_weight, diff(x, xj[stage])))
            .sum();
        quad(&self.state_weight, x) + self.input_weight * u * u + coupling
    }

    pub fn roll_out(&self, plan: &Plan, x0: State, sigma: usize, out: &mut Rollout) {
        let d = scenario_disturbance(sigma, self.w_bound, self.v_bound);
        out.states.clear();
        out.inputs.clear();
        let mut x = x0;
        out.states.push(x);
        for stage in 0..self.horizon {
            let u = plan.input(stage, x, self.gain);
            out.inputs.push(u);
            x = self.model.step(x, u, d);
            out.states.push(x);
        }
    }

    /// Rolls the plan out in every scenario and scores it.
    pub fn evaluate(&self, plan: &Plan, ctx: &Context, out: &mut Evaluation) {
        out.rollouts.resize_with(SCENARIOS, Rollout::default);
        out.worst_cost = f64::NEG_INFINITY;
        out.worst_scenario = 0;
        out.violation = 0.0;
        out.consistency_use = 0.0;
        for sigma in 0..SCENARIOS {
            let rollout = &mut out.rollouts[sigma];
            self.roll_out(plan, ctx.x0, sigma, rollout);
            let mut cost = quad(&self.terminal_weight, rollout.states[self.horizon]);
            for stage in 0..self.horizon {
                let weight = self.stage_weight(stage, plan.interval);
                let (x, u) = (rollout.states[stage], rollout.inputs[stage]);
                cost += weight * self.stage_cost(x, u, &ctx.neighbours, stage);
                out.violation += (u.abs() - self.u_max).max(0.0);
            }
            for x in &rollout.states[1..] {
                out.violation += (x[0].abs() - self.position_max).max(0.0);
            }
            let terminal = quad(&self.terminal_weight, rollout.states[self.horizon]).sqrt();
            out.violation += (terminal - self.terminal_level).max(0.0);
            if let Some(reference) = &ctx.consistency_reference {
                for (x, target) in rollout.states[1..].iter().zip(&reference[1..]) {
                    let gap = norm(diff(*x, *target));
                    out.violation += (gap - ctx.consistency_bound).max(0.0);
                    out.consistency_use = out.consistency_use.max(gap / ctx.consistency_bound);
                }
            }
            if !cost.is_finite() {
                out.violation = f64::INFINITY;
            }
            if cost > out.worst_cost {
                out.worst_cost = cost;
                out.worst_scenario = sigma;
            }
            if sigma == 0 {
                out.nominal_cost = cost;
            }
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    pub fn thesis_stage() -> Stage {
        Stage {
            model: Oscillator::thesis(),
            horizon: 5,
            gain: [-0.87, -1.04],
            state_weight: [[0.6, 0.0], [0.0, 0.6]],
            coupling_weight: [[0.5, 0.0], [0.0, 0.5]],
            input_weight: 1.0,
            terminal_weight: [[8.05, 2.90], [2.90, 3.48]],
            terminal_level: 6.0f64.sqrt(),
            h_bar: 1.1,
            u_max: 4.0,
            position_max: 1.95,
            w_bound: 0.1,
            v_bound: 0.15,
        }
    }

    #[test]
    fn terminal_plan_is_the_terminal_controller() {
        let stage = thesis_stage();
        let plan = Plan::terminal(5);
        let mut rollout = Rollout::default();
        let mut plan = plan;
        plan.interval = 0;
        stage.roll_out(&plan, [0.5, -0.2], 0, &mut rollout);
        let expected = -0.87 * 0.5 + -1.04 * -0.2;
        assert!((rollout.inputs[0] - expected).abs() < 1e-15);
        assert_eq!(rollout.states.len(), 6);
    }

    #[test]
    fn cost_counts_every_term() {
        let stage = thesis_stage();
        // x = [1, 0], u = 2, one neighbour at [0, 1]: 0.6 + 4 + 0.5 * (1 + 1).
        let neighbours = vec![vec![[0.0, 1.0]; 5]];
        let cost = stage.stage_cost([1.0, 0.0], 2.0, &neighbours, 0);
        assert!((cost - 5.6).abs() < 1e-12);
    }

    #[test]
    fn violations_are_counted_in_every_scenario() {
        let stage = thesis_stage();
        let plan = Plan {
            interval: 5,
            open_loop: vec![5.0; 5],
            policy: vec![TERMINAL_POLICY; 5],
        };
        let mut eval = Evaluation::default();
        stage.evaluate(&plan, &Context::default(), &mut eval);
        // |u| = 5 > 4 at 5 stages in 5 scenarios, at least.
        assert!(eval.violation >= 25.0 - 1e-9, "{}", eval.violation);
    }
}
