//! Self-triggered min-max DMPC under delays (thesis Chapter 3, problem (3.4), scheduler (3.6),
//! Algorithm 1).
//!
//! At each of its triggering instants an agent:
//! 1. builds its neighbours' trajectories (3.3) from their latest delivered broadcasts, shifted
//!    to the current tick and extended with zeros (the broadcast's own tail rule (3.2)), and the
//!    reference of the consistency constraint (3.4d) from its own previous broadcast;
//! 2. solves (3.4) with `H = 1` for `V^1`, then `H = H_bar, H_bar - 1, ...` until
//!    `V^H <= V^1` (Algorithm 1 steps 5-11), each by sequential convex programming warm-started
//!    from the shifted previous plan (the candidate (3.13));
//! 3. hands the plant the `H*` open-loop inputs and broadcasts the nominal predicted states
//!    `x*(0..=N)` followed by zeros (3.2), then sleeps `H*` ticks.
//!
//! When no candidate `H` gives a feasible plan, the candidate (3.13) itself is applied (the
//! shifted previous policy, then the terminal controller; saturated to the input bound) and the
//! agent tries again at the next tick.
//!
//! With a compute budget (`kind::StepContext::deadline`) no SCP iteration starts after the
//! deadline and each subproblem gets the time left as Clarabel's `time_limit`. Out of time
//! during `H = 1`, the best plan found is applied if it is feasible, else the candidate (3.13)
//! as above, with status `MaxTime`; out of time during the search over larger `H`, the `H = 1`
//! plan is applied (the next trigger comes soonest). Either counts as a budget miss.

mod cost_square;
mod linearised;
mod params;
mod plan;
mod program;
mod scenarios;
mod scp;

#[cfg(test)]
mod tests;

use std::time::Instant;

use nalgebra::{DMatrix, DVector};

pub use params::{MinMaxParams, TriggerCost};
use plan::{Context, Plan, Stage, State};
use program::{Linearisation, TrustRegion};
use scenarios::ScenarioPrograms;
use scp::{optimise, ScpWork};

use kind::controller::{
    Controller, ControllerError, Fallback, NeighbourInfo, SolveStatus, StepContext, StepOutcome,
};

/// Use of the consistency bound above which the constraint counts as active.
const ACTIVE_FRACTION: f64 = 1.0 - 1e-3;

/// The self-triggered (or, with `H_bar = 1`, periodic) min-max DMPC controller.
#[derive(Debug)]
pub struct MinMax {
    params: MinMaxParams,
    stage: Stage,
    program: ScenarioPrograms,
    work: ScpWork,
    ctx: Context,
    first_trust: TrustRegion,
    /// The plan applied at the last trigger, and its tick.
    last_plan: Option<(u64, Plan)>,
    /// The nominal predicted states `x(0..=N)` of the last trigger, and its tick.
    last_prediction: Option<(u64, Vec<State>)>,
    /// Whether this step's deadline cut an SCP or Algorithm 1's search short.
    timed_out: bool,
}

/// The chosen plan of one trigger.
struct Choice {
    plan: Plan,
    /// `V^H`: the plan's worst-case cost over the scenarios.
    cost: f64,
    /// What the scheduler compares (`cost`, or the nominal cost; see [`TriggerCost`]).
    trigger_value: f64,
    status: SolveStatus,
    consistency_use: f64,
}

impl MinMax {
    pub fn new(params: &MinMaxParams) -> Result<Self, ControllerError> {
        let stage = validate(params)?;
        let ctx = Context {
            consistency_bound: params.consistency_bound,
            ..Context::default()
        };
        let plan = Plan::terminal(params.horizon);
        let mut work = ScpWork::default();
        stage.evaluate(&plan, &ctx, &mut work.evaluation);
        let first_trust = TrustRegion {
            input: 2.0 * params.u_max,
            policy: [2.0, 2.0, params.u_max],
        };
        let lin = Linearisation {
            plan: &plan,
            evaluation: &work.evaluation,
            ctx: &ctx,
            trust: first_trust,
        };
        let program = ScenarioPrograms::new(&stage, &lin)?;
        Ok(Self {
            params: params.clone(),
            stage,
            program,
            work,
            ctx,
            first_trust,
            last_plan: None,
            last_prediction: None,
            timed_out: false,
        })
    }

    /// Neighbour trajectories (3.3) and the consistency reference for this trigger.
    fn build_context(&mut self, tick: u64, x0: State, neighbours: &[NeighbourInfo<'_>]) {
        let horizon = self.params.horizon;
        self.ctx.x0 = x0;
        self.ctx.neighbours.clear();
        if self.params.coupled {
            for info in neighbours {
                let shift = (tick - info.sent_tick) as usize;
                let states = (0..horizon)
                    .map(|s| shifted(info.states.get(s + shift).map(|x| [x[0], x[1]])))
                    .collect();
                self.ctx.neighbours.push(states);
            }
        }
        self.ctx.consistency_reference = self.last_prediction.as_ref().map(|(sent, states)| {
            let shift = (tick - sent) as usize;
            (0..=horizon)
                .map(|s| shifted(states.get(s + shift).copied()))
                .collect()
        });
    }

    /// The candidate (3.13): the previous plan's policies shifted to this tick, then the
    /// terminal controller; open-loop inputs from its nominal rollout, clamped.
    fn candidate(&self, tick: u64, interval: usize) -> Plan {
        let horizon = self.params.horizon;
        let mut plan = Plan::terminal(horizon);
        if let Some((planned_at, previous)) = &self.last_plan {
            let shift = (tick - planned_at) as usize;
            for s in 0..horizon {
                let old = s + shift;
                if old < horizon && old >= previous.interval {
                    plan.policy[s] = previous.policy[old];
                }
            }
        }
        plan.interval = 0;
        let (_, inputs) = self.nominal(&plan);
        plan.open_loop.copy_from_slice(&inputs);
        plan.interval = interval;
        plan
    }

    /// Runs the SCP for one interval from `plan`; `Some` if the result is feasible.
    fn solve_interval(&mut self, mut plan: Plan) -> Result<Option<Choice>, ControllerError> {
        let result = optimise(
            &mut self.program,
            &self.stage,
            &self.ctx,
            &mut plan,
            self.first_trust,
            self.params.max_scp_iterations,
            &mut self.work,
        )?;
        self.timed_out |= result.timed_out;
        let trigger_value = match self.params.trigger_cost {
            TriggerCost::WorstCase => self.work.evaluation.worst_cost,
            TriggerCost::Nominal => self.work.evaluation.nominal_cost,
        };
        Ok(result.feasible.then_some(Choice {
            trigger_value,
            cost: self.work.evaluation.worst_cost,
            // A plan the deadline cut short says so, though its last subproblem was solved.
            status: if result.timed_out {
                SolveStatus::MaxTime
            } else {
                result.status
            },
            consistency_use: self.work.evaluation.consistency_use,
            plan,
        }))
    }

    /// Algorithm 1 steps 5-11. `Err(status)` when even `H = 1` has no feasible plan.
    fn trigger(&mut self, tick: u64) -> Result<Result<Choice, SolveStatus>, ControllerError> {
        let warm = self.candidate(tick, 1);
        let Some(first) = self.solve_interval(warm)? else {
            let status = if self.timed_out {
                SolveStatus::MaxTime
            } else {
                SolveStatus::PrimalInfeasible
            };
            return Ok(Err(status));
        };
        let nominal_inputs = self.work.evaluation.rollouts[0].inputs.clone();
        for interval in (2..=self.params.max_interval).rev() {
            // Out of time: `H = 1`'s plan, the one every trigger has (the next instant comes
            // soonest).
            if self.timed_out || kind::controller::expired(self.ctx.deadline) {
                self.timed_out = true;
                return Ok(Ok(first));
            }
            let mut plan = first.plan.clone();
            plan.interval = interval;
            plan.open_loop[..interval].copy_from_slice(&nominal_inputs[..interval]);
            if let Some(choice) = self.solve_interval(plan)? {
                if choice.trigger_value <= first.trigger_value {
                    return Ok(Ok(choice));
                }
            }
        }
        Ok(Ok(first))
    }

    /// Nominal rollout of `plan` from the measured state, inputs clamped to the bound.
    fn nominal(&self, plan: &Plan) -> (Vec<State>, Vec<f64>) {
        let mut states = vec![self.ctx.x0];
        let mut inputs = Vec::with_capacity(self.params.horizon);
        let mut x = self.ctx.x0;
        for s in 0..self.params.horizon {
            let u = plan
                .input(s, x, self.stage.gain)
                .clamp(-self.params.u_max, self.params.u_max);
            inputs.push(u);
            x = self.stage.model.step(x, u, [0.0; 2]);
            states.push(x);
        }
        (states, inputs)
    }

    fn broadcast(&self, states: &[State]) -> Vec<DVector<f64>> {
        if !self.params.coupled {
            return Vec::new();
        }
        let mut out: Vec<DVector<f64>> =
            states.iter().map(|x| DVector::from_row_slice(x)).collect();
        out.resize(self.params.broadcast_len(), DVector::zeros(2));
        out
    }
}

fn shifted(state: Option<State>) -> State {
    state.unwrap_or([0.0; 2])
}

impl Controller for MinMax {
    /// Algorithm 1's initialisation: neighbours are assumed at zero over `[t_0, t_0 + N]`.
    fn initial_broadcast(&self, _initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        vec![DVector::zeros(2); self.params.broadcast_len()]
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        let x0 = measured_state(ctx.state)?;
        check_neighbours(ctx)?;
        self.build_context(ctx.tick, x0, ctx.neighbours);
        self.ctx.deadline = ctx.deadline;
        self.timed_out = false;
        let (plan, status, cost, fallback, consistency_use) = match self.trigger(ctx.tick)? {
            Ok(choice) => (
                choice.plan,
                choice.status,
                choice.cost,
                None,
                choice.consistency_use,
            ),
            Err(status) => {
                let kind = if self.last_plan.is_some() {
                    Fallback::ShiftedCandidate
                } else {
                    Fallback::PredesignedSaturated
                };
                let mut plan = self.candidate(ctx.tick, 1);
                plan.interval = self.params.horizon;
                (plan, status, f64::NAN, Some(kind), 0.0)
            }
        };
        let (states, inputs) = self.nominal(&plan);
        let hold = if fallback.is_some() { 1 } else { plan.interval };
        let applied = if fallback.is_some() {
            self.params.horizon
        } else {
            hold
        };
        let outcome = StepOutcome {
            inputs: inputs[..applied]
                .iter()
                .map(|&u| DVector::from_element(1, u))
                .collect(),
            broadcast: self.broadcast(&states),
            status,
            cost: if cost.is_finite() { cost } else { 0.0 },
            fallback,
            solve_time_us: u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX),
            hold_ticks: hold as u64,
            consistency_active: consistency_use >= ACTIVE_FRACTION,
            ancillary: None,
            budget_missed: self.timed_out,
        };
        self.last_plan = Some((ctx.tick, plan));
        self.last_prediction = Some((ctx.tick, states));
        Ok(outcome)
    }

    fn name(&self) -> &'static str {
        if self.params.coupled {
            "min_max_dmpc"
        } else {
            "min_max_decentralised"
        }
    }
}

fn measured_state(state: &DVector<f64>) -> Result<State, ControllerError> {
    if state.len() != 2 {
        return Err(ControllerError::DimensionMismatch {
            what: "measured state",
            expected: (2, 1),
            found: (state.len(), 1),
        });
    }
    if state.iter().any(|x| !x.is_finite()) {
        return Err(ControllerError::NonFinite {
            what: "measured state",
        });
    }
    Ok([state[0], state[1]])
}

fn check_neighbours(ctx: &StepContext<'_>) -> Result<(), ControllerError> {
    for info in ctx.neighbours {
        if info.sent_tick > ctx.tick {
            return Err(ControllerError::BroadcastFromFuture {
                id: info.id,
                sent_tick: info.sent_tick,
                now_tick: ctx.tick,
            });
        }
        if info.states.iter().any(|x| x.len() != 2) {
            return Err(ControllerError::DimensionMismatch {
                what: "neighbour broadcast state",
                expected: (2, 1),
                found: (info.states.first().map_or(0, |x| x.len()), 1),
            });
        }
    }
    Ok(())
}

fn matrix2(name: &'static str, m: &DMatrix<f64>) -> Result<[[f64; 2]; 2], ControllerError> {
    if m.shape() != (2, 2) {
        return Err(ControllerError::DimensionMismatch {
            what: name,
            expected: (2, 2),
            found: m.shape(),
        });
    }
    let out = [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]];
    let symmetric = (out[0][1] - out[1][0]).abs() <= 1e-12 * out[0][1].abs().max(1.0);
    let definite = out[0][0] > 0.0 && out[0][0] * out[1][1] - out[0][1] * out[1][0] > 0.0;
    if !(symmetric && definite) || out.iter().flatten().any(|v| !v.is_finite()) {
        return Err(ControllerError::InvalidParameter {
            name,
            reason: "must be symmetric positive definite".into(),
        });
    }
    Ok(out)
}

fn positive(name: &'static str, value: f64) -> Result<f64, ControllerError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ControllerError::InvalidParameter {
            name,
            reason: format!("must be positive and finite, got {value}"),
        })
    }
}

fn validate(p: &MinMaxParams) -> Result<Stage, ControllerError> {
    let invalid = |name, reason: &str| ControllerError::InvalidParameter {
        name,
        reason: reason.into(),
    };
    if p.horizon < 2 {
        return Err(invalid("horizon", "needs at least two stages"));
    }
    if p.max_interval < 1 || p.max_interval > p.horizon {
        return Err(invalid("max_interval", "must be in 1..=horizon"));
    }
    if p.max_scp_iterations < 1 {
        return Err(invalid("max_scp_iterations", "must be at least 1"));
    }
    if !(p.h_bar.is_finite() && p.h_bar > 1.0) {
        return Err(invalid("h_bar", "must be finite and greater than 1"));
    }
    if p.input_weight_r.shape() != (1, 1) || p.terminal_gain.shape() != (1, 2) {
        return Err(invalid(
            "input_weight_r/terminal_gain",
            "must be 1 x 1 and 1 x 2",
        ));
    }
    if p.terminal_gain.iter().any(|v| !v.is_finite()) {
        return Err(ControllerError::NonFinite {
            what: "terminal_gain",
        });
    }
    for (name, value) in [
        ("mass", p.model.mass),
        ("sampling_period_s", p.model.sampling_period_s),
    ] {
        positive(name, value)?;
    }
    Ok(Stage {
        model: p.model,
        horizon: p.horizon,
        gain: [p.terminal_gain[(0, 0)], p.terminal_gain[(0, 1)]],
        state_weight: matrix2("state_weight_q", &p.state_weight_q)?,
        coupling_weight: matrix2("coupling_weight_q", &p.coupling_weight_q)?,
        input_weight: positive("input_weight_r", p.input_weight_r[(0, 0)])?,
        terminal_weight: matrix2("terminal_weight_p", &p.terminal_weight_p)?,
        terminal_level: positive("terminal_level", p.terminal_level)?,
        h_bar: p.h_bar,
        u_max: positive("u_max", p.u_max)?,
        position_max: positive("position_max", p.position_max)?,
        w_bound: positive("w_bound", p.w_bound)?,
        v_bound: positive("v_bound", p.v_bound)?,
    })
    .and_then(|stage| positive("consistency_bound", p.consistency_bound).map(|_| stage))
}
