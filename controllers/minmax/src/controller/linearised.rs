//! The model and the policy linearised around a plan's exact rollout in one scenario: the affine
//! maps the subproblem's rows encode, and the rollout of a proposed plan through them (what the
//! scenario generation checks the scenarios a relaxed subproblem left out against).

use super::cost_square::{neighbour_mean, StageCostSquare};
use super::plan::{policy_input, quad, scenario_disturbance, Plan, Stage, State};
use super::program::{Linearisation, CONSISTENCY_OFF};

/// `x(s+1) = J x(s) + g u(s) + offset`: the model linearised at `(xbar, ubar)`, with
/// `offset = f(xbar, ubar) - J xbar - g ubar`.
#[derive(Debug, Clone, Copy)]
pub struct LinearStep {
    pub jacobian: [[f64; 2]; 2],
    pub input_gain: [f64; 2],
    pub offset: State,
}

impl LinearStep {
    pub fn at(stage: &Stage, xbar: State, ubar: f64, disturbance: [f64; 2]) -> Self {
        let (jacobian, input_gain) = stage.model.jacobians(xbar, disturbance);
        let next = stage.model.step(xbar, ubar, disturbance);
        let offset = [0, 1].map(|i| {
            next[i] - jacobian[i][0] * xbar[0] - jacobian[i][1] * xbar[1] - input_gain[i] * ubar
        });
        Self {
            jacobian,
            input_gain,
            offset,
        }
    }

    pub fn apply(&self, x: State, u: f64) -> State {
        let j = &self.jacobian;
        [0, 1].map(|i| j[i][0] * x[0] + j[i][1] * x[1] + self.input_gain[i] * u + self.offset[i])
    }
}

/// The policy `a kappa(x) + b ||x||^2 + c` linearised in `(a, b, c, x)` around `xbar` and the
/// plan's coefficients `[abar, bbar, _]`:
/// `u = kappa(xbar) a + ||xbar||^2 b + c + slope' x + offset`.
#[derive(Debug, Clone, Copy)]
pub struct LinearPolicy {
    /// `kappa(xbar)`: the coefficient of `a`.
    pub kappa: f64,
    /// `||xbar||^2`: the coefficient of `b`.
    pub square: f64,
    /// `abar K + 2 bbar xbar`.
    pub slope: State,
    /// `-abar kappa(xbar) - 2 bbar ||xbar||^2`.
    pub offset: f64,
}

impl LinearPolicy {
    pub fn at(gain: [f64; 2], xbar: State, around: [f64; 3]) -> Self {
        let [abar, bbar, _] = around;
        let kappa = policy_input([1.0, 0.0, 0.0], xbar, gain);
        let square = policy_input([0.0, 1.0, 0.0], xbar, gain);
        Self {
            kappa,
            square,
            slope: [0, 1].map(|i| abar * gain[i] + 2.0 * bbar * xbar[i]),
            offset: -abar * kappa - 2.0 * bbar * square,
        }
    }

    pub fn apply(&self, coefficients: [f64; 3], x: State) -> f64 {
        let [a, b, c] = coefficients;
        self.kappa * a
            + self.square * b
            + c
            + self.slope[0] * x[0]
            + self.slope[1] * x[1]
            + self.offset
    }
}

/// Excess a left-out scenario's linearised rows may have and still count as met: of the order
/// of the solver's own tolerance (1e-7), so the relaxed optimum is the full one's to it.
pub const SLACK: f64 = 1e-6;

/// How close `proposal`, rolled through scenario `sigma`'s linearisation `lin` (around a plan
/// and its exact rollout), comes to the rows the subproblem has for that scenario: input,
/// position and terminal bounds, the consistency constraint, and its cost epigraph
/// `J_sigma <= gamma` (the cost rows' square, as in the program). The largest of
/// `row - bound` (the cost's relative to `max(gamma, 1)`): above [`SLACK`] a row is missed,
/// near zero one binds, below it every row is slack.
pub fn row_excess(
    stage: &Stage,
    lin: &Linearisation<'_>,
    proposal: &Plan,
    sigma: usize,
    gamma: f64,
) -> RowExcess {
    let (ctx, around, rollout) = (lin.ctx, lin.plan, &lin.evaluation.rollouts[sigma]);
    let consistency_bound = match ctx.consistency_reference {
        Some(_) => ctx.consistency_bound,
        None => CONSISTENCY_OFF,
    };
    let disturbance = scenario_disturbance(sigma, stage.w_bound, stage.v_bound);
    let square = StageCostSquare::of(stage, ctx.neighbours.len());
    let mut x = ctx.x0;
    let mut cost = 0.0;
    let mut bounds_and_consistency = f64::NEG_INFINITY;
    for s in 0..stage.horizon {
        let (xbar, ubar) = (rollout.states[s], rollout.inputs[s]);
        let u = if s < around.interval {
            proposal.open_loop[s]
        } else {
            LinearPolicy::at(stage.gain, xbar, around.policy[s]).apply(proposal.policy[s], x)
        };
        let centre = square.centre(neighbour_mean(&ctx.neighbours, s));
        let weight = stage.stage_weight(s, around.interval);
        let offset = [x[0] - centre[0], x[1] - centre[1]];
        cost += weight * (quad(&square.weight, offset) + stage.input_weight * u * u);
        x = LinearStep::at(stage, xbar, ubar, disturbance).apply(x, u);
        let reference = ctx
            .consistency_reference
            .as_ref()
            .map_or([0.0; 2], |r| r[s + 1]);
        let gap = (x[0] - reference[0]).hypot(x[1] - reference[1]);
        bounds_and_consistency = bounds_and_consistency
            .max(u.abs() - stage.u_max)
            .max(x[0].abs() - stage.position_max)
            .max(gap - consistency_bound);
    }
    let terminal = quad(&stage.terminal_weight, x);
    cost += terminal;
    RowExcess {
        cost_and_terminal: (terminal.sqrt() - stage.terminal_level)
            .max((cost - gamma) / gamma.max(1.0)),
        bounds_and_consistency,
    }
}

/// [`row_excess`] by row group: the rows every program has, and those only
/// [`ScenarioRows::All`](super::program::ScenarioRows::All) programs have.
#[derive(Debug, Clone, Copy)]
pub struct RowExcess {
    pub cost_and_terminal: f64,
    pub bounds_and_consistency: f64,
}

impl RowExcess {
    pub fn worst(self) -> f64 {
        self.cost_and_terminal.max(self.bounds_and_consistency)
    }
}
