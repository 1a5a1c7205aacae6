//! One formation agent: the targets from the neighbours' broadcasts, the QP, the plan it
//! broadcasts. Built once per agent; a step allocates only the outcome's vectors.

use std::time::Instant;

use kind::controller::{Fallback, SolveStatus};
use kind::{Controller, ControllerError, NeighbourInfo, StepContext, StepOutcome};
use msgs::coordinator_to_all::AgentSetup;
use nalgebra::DVector;

use crate::model::advance;
use crate::params::FormationParams;
use crate::program::{Program, Weights};

/// A neighbour as the agent's problem sees it.
#[derive(Debug, Clone)]
struct Neighbour {
    id: u16,
    weight: f64,
    /// `c_i - c_j`: where the agent sits relative to it.
    relative_offset: Vec<f64>,
}

/// The formation controller of one agent.
#[derive(Debug)]
pub struct FormationMpc {
    axes: usize,
    horizon: usize,
    dt: f64,
    u_max: f64,
    neighbours: Vec<Neighbour>,
    params: FormationParams,
    weights: Weights,
    /// States a broadcast carries: `x(0..=N)` and the extension for the receivers' delays.
    broadcast_len: usize,
    program: Program,
    /// The last plan, row `l` for `u(l)` (`N * axes`), for the shifted fallback.
    plan: Vec<f64>,
    has_plan: bool,
    /// `p(k) - p*(k)`, `v(k) - v*(k)` of the free response, `N * axes` each.
    position_error: Vec<f64>,
    velocity_error: Vec<f64>,
}

impl FormationMpc {
    pub fn new(params: &FormationParams, agent: &AgentSetup) -> Result<Self, ControllerError> {
        let axes = agent.input_dim as usize;
        if agent.state_dim as usize != 2 * axes || params.reference_velocity.len() != axes {
            return Err(ControllerError::DimensionMismatch {
                what: "double integrator",
                expected: (2 * axes, axes),
                found: (agent.state_dim as usize, params.reference_velocity.len()),
            });
        }
        let own = offset(params, agent.id.get(), axes)?;
        let neighbours = agent
            .neighbours
            .iter()
            .map(|n| {
                let theirs = offset(params, n.id.get(), axes)?;
                Ok(Neighbour {
                    id: n.id.get(),
                    weight: n.weight,
                    relative_offset: own.iter().zip(&theirs).map(|(a, b)| a - b).collect(),
                })
            })
            .collect::<Result<Vec<_>, ControllerError>>()?;
        let weight_sum: f64 = neighbours.iter().map(|n| n.weight).sum();
        let weights = Weights {
            position: params.formation_weight * weight_sum,
            velocity: params.velocity_weight * weight_sum + params.reference_weight,
            input: params.input_weight,
        };
        let horizon = params.horizon;
        let dt = agent.sampling_period_s;
        let program = Program::new((axes, horizon, dt), weights, agent.input_bound_inf)?;
        Ok(Self {
            axes,
            horizon,
            dt,
            u_max: agent.input_bound_inf,
            neighbours,
            params: params.clone(),
            weights,
            broadcast_len: horizon + 1 + agent.broadcast_extension as usize,
            program,
            plan: vec![0.0; horizon * axes],
            has_plan: false,
            position_error: vec![0.0; horizon * axes],
            velocity_error: vec![0.0; horizon * axes],
        })
    }

    /// A neighbour's state at `t + k` from its broadcast: the broadcast shifted by its age, and
    /// beyond its end its last state moved on at constant velocity.
    fn neighbour_at(&self, info: &NeighbourInfo<'_>, ahead: u64, axis: usize) -> (f64, f64) {
        let d = self.axes;
        let last = info.states.len().saturating_sub(1);
        let index = usize::try_from(ahead).unwrap_or(usize::MAX);
        let state = &info.states[index.min(last)];
        let beyond = index.saturating_sub(last) as f64;
        let (p, v) = (state[axis], state[d + axis]);
        (p + beyond * self.dt * v, v)
    }

    /// Fills the free response's errors against the targets of every `k = 1..=N`.
    fn fill_errors(&mut self, ctx: &StepContext<'_>) {
        let d = self.axes;
        let heard: Vec<(&Neighbour, &NeighbourInfo<'_>)> = ctx
            .neighbours
            .iter()
            .filter(|info| !info.states.is_empty())
            .filter_map(|info| {
                let spec = self.neighbours.iter().find(|n| n.id == info.id)?;
                Some((spec, info))
            })
            .collect();
        let heard_weight: f64 = heard.iter().map(|(n, _)| n.weight).sum();
        let s = self.params.velocity_weight;
        let g = self.params.reference_weight;
        for k in 1..=self.horizon {
            for axis in 0..d {
                let (p0, v0) = (ctx.state[axis], ctx.state[d + axis]);
                let (p_free, v_free) = (p0 + k as f64 * self.dt * v0, v0);
                let (mut p_sum, mut v_sum) = (0.0, 0.0);
                for (spec, info) in &heard {
                    let ahead = ctx.tick.saturating_sub(info.sent_tick) + k as u64;
                    let (p, v) = self.neighbour_at(info, ahead, axis);
                    p_sum += spec.weight * (p + spec.relative_offset[axis]);
                    v_sum += spec.weight * v;
                }
                // Without a neighbour heard, the free response is its own target.
                let p_target = if heard_weight > 0.0 {
                    p_sum / heard_weight
                } else {
                    p_free
                };
                let v_weight = s * heard_weight + g;
                let v_target = if v_weight > 0.0 {
                    (s * v_sum + g * self.params.reference_velocity[axis]) / v_weight
                } else {
                    v_free
                };
                let row = (k - 1) * d + axis;
                self.position_error[row] = p_free - p_target;
                self.velocity_error[row] = v_free - v_target;
            }
        }
    }

    /// The plan after a failed solve: the last one shifted by a step and ended with zero
    /// acceleration, or zero throughout before any plan.
    fn fallback_plan(&mut self) -> Fallback {
        if !self.has_plan {
            self.plan.fill(0.0);
            return Fallback::PredesignedSaturated;
        }
        self.plan.rotate_left(self.axes);
        let end = self.plan.len() - self.axes;
        self.plan[end..].fill(0.0);
        Fallback::ShiftedCandidate
    }

    /// `x(0..broadcast_len)` under the plan (zero acceleration beyond it), and the plan's cost
    /// against the targets.
    fn predict(&self, state: &DVector<f64>) -> (Vec<DVector<f64>>, f64) {
        let d = self.axes;
        let mut states = Vec::with_capacity(self.broadcast_len);
        let mut x = state.clone();
        states.push(x.clone());
        let mut cost = 0.0;
        for k in 1..self.broadcast_len {
            for axis in 0..d {
                let a = if k <= self.horizon {
                    self.plan[(k - 1) * d + axis]
                } else {
                    0.0
                };
                let (p, v) = advance(x[axis], x[d + axis], a, self.dt);
                x[axis] = p;
                x[d + axis] = v;
                if k <= self.horizon {
                    let row = (k - 1) * d + axis;
                    // The target moved by the plan: the error is the free one plus the plan's part.
                    let free_p = state[axis] + k as f64 * self.dt * state[d + axis];
                    let e_p = self.position_error[row] + (p - free_p);
                    let e_v = self.velocity_error[row] + (v - state[d + axis]);
                    cost += self.weights.position * e_p * e_p
                        + self.weights.velocity * e_v * e_v
                        + self.weights.input * a * a;
                }
            }
            states.push(x.clone());
        }
        (states, cost)
    }
}

fn offset(params: &FormationParams, id: u16, axes: usize) -> Result<Vec<f64>, ControllerError> {
    match params.offset_of(id) {
        Some(position) if position.len() == axes => Ok(position.to_vec()),
        _ => Err(ControllerError::InvalidParameter {
            name: "controller.offset",
            reason: format!("no offset of {axes} numbers for vessel {id}"),
        }),
    }
}

impl Controller for FormationMpc {
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        let d = self.axes;
        let mut x = initial_state.clone();
        let mut states = vec![x.clone()];
        for _ in 1..self.broadcast_len {
            for axis in 0..d.min(x.len() / 2) {
                let (p, v) = advance(x[axis], x[d + axis], 0.0, self.dt);
                x[axis] = p;
                x[d + axis] = v;
            }
            states.push(x.clone());
        }
        states
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        if ctx.state.len() != 2 * self.axes {
            return Err(ControllerError::DimensionMismatch {
                what: "state",
                expected: (2 * self.axes, 1),
                found: (ctx.state.len(), 1),
            });
        }
        if ctx.state.iter().any(|v| !v.is_finite()) {
            return Err(ControllerError::NonFinite { what: "state" });
        }
        self.fill_errors(ctx);
        // A step out of time returns the fallback without solving; one that runs out during the
        // solve gets Clarabel's `MaxTime` and the same fallback.
        let status = if ctx.expired() {
            SolveStatus::MaxTime
        } else {
            self.program.limit_time(ctx.remaining())?;
            self.program
                .solve((&self.position_error, &self.velocity_error), &mut self.plan)?
        };
        let budget_missed = status == SolveStatus::MaxTime;
        let fallback = (!status.is_usable()).then(|| self.fallback_plan());
        self.has_plan = true;
        // Interior-point answers sit on the bound up to the solver's tolerance: the plan is
        // projected onto the box, so the bound holds exactly.
        for a in &mut self.plan {
            *a = a.clamp(-self.u_max, self.u_max);
        }
        let (broadcast, cost) = self.predict(ctx.state);
        let inputs = self
            .plan
            .chunks(self.axes)
            .map(DVector::from_column_slice)
            .collect();
        Ok(StepOutcome {
            inputs,
            broadcast,
            status,
            cost,
            fallback,
            solve_time_us: u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX),
            ancillary: None,
            hold_ticks: 1,
            consistency_active: false,
            budget_missed,
        })
    }

    fn name(&self) -> &'static str {
        "formation"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Offset;
    use msgs::clock::{AgentClockSetup, ClockSetup};
    use msgs::coordinator_to_all::{DelaySetup, KindSetup, ModelSetup, NeighbourSetup};
    use msgs::{KindName, RunId, VesselId};

    fn params() -> FormationParams {
        FormationParams {
            horizon: 8,
            formation_weight: 1.0,
            velocity_weight: 1.0,
            reference_weight: 1.0,
            input_weight: 0.1,
            reference_velocity: vec![0.5, 0.0],
            offset: [(1, [0.0, 0.0]), (2, [3.0, 0.0])]
                .into_iter()
                .map(|(vessel, position)| Offset {
                    vessel,
                    position: position.to_vec(),
                })
                .collect(),
        }
    }

    fn agent(id: u64, neighbour: u64) -> AgentSetup {
        AgentSetup {
            run: RunId::new("formation").expect("run id"),
            id: VesselId::new(id).expect("id"),
            fleet_index: 0,
            seed: 1,
            sampling_period_s: 0.5,
            duration_ticks: 100,
            tick_deadline_ms: 1000,
            startup_timeout_ms: 1000,
            fleet_size: 2,
            state_dim: 4,
            input_dim: 2,
            initial_state: vec![0.0; 4],
            model: ModelSetup {
                model: KindSetup {
                    kind: KindName::new("double_integrator").expect("name"),
                    params: vec![],
                },
                vessel: Vec::new(),
                state_dim: 4,
                input_dim: 2,
                disturbance_dim: 4,
            },
            neighbours: vec![NeighbourSetup {
                id: VesselId::new(neighbour).expect("id"),
                weight: 1.0,
                initial_state: vec![0.0; 4],
                delay: DelaySetup::Fixed { ticks: 2 },
                model_vessel: Vec::new(),
            }],
            input_bound_inf: 1.0,
            broadcast_extension: 2,
            controller: KindSetup {
                kind: KindName::new("formation").expect("name"),
                params: vec![],
            },
            clock: AgentClockSetup {
                clock: ClockSetup::LOCKSTEP,
                offset_ms: 0.0,
                drift_ppm: 0.0,
                jitter_ms: 0.0,
            },
            step_budget_us: None,
        }
    }

    #[test]
    fn a_broadcast_covers_the_horizon_and_the_receivers_delay() {
        let controller = FormationMpc::new(&params(), &agent(1, 2)).expect("builds");
        let x0 = DVector::from_vec(vec![1.0, 2.0, 0.5, -0.5]);
        let plan = controller.initial_broadcast(&x0);
        assert_eq!(plan.len(), 8 + 1 + 2);
        // The free response: constant velocity.
        assert!((plan[4][0] - (1.0 + 4.0 * 0.5 * 0.5)).abs() < 1e-12);
        assert!((plan[4][1] - (2.0 - 4.0 * 0.5 * 0.5)).abs() < 1e-12);
    }

    /// Two vehicles, the second 3 m east of the first in the formation: stepping both against
    /// each other's broadcasts (one tick old) for 50 s brings them there, at the reference
    /// velocity.
    #[test]
    fn two_agents_close_in_on_their_offsets_within_the_bound() {
        let mut agents = [
            FormationMpc::new(&params(), &agent(1, 2)).expect("builds"),
            FormationMpc::new(&params(), &agent(2, 1)).expect("builds"),
        ];
        let mut states = [
            DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0]),
            DVector::from_vec(vec![8.0, -2.0, 0.0, 0.0]),
        ];
        let mut broadcasts: Vec<Vec<DVector<f64>>> = states
            .iter()
            .zip(&agents)
            .map(|(x, a)| a.initial_broadcast(x))
            .collect();
        let mut sent = [0u64; 2];
        for tick in 0..100 {
            let mut next = broadcasts.clone();
            for i in 0..2 {
                let j = 1 - i;
                let info = [NeighbourInfo {
                    id: j as u16 + 1,
                    weight: 1.0,
                    sent_tick: sent[j],
                    states: &broadcasts[j],
                }];
                let outcome = agents[i]
                    .step(&StepContext {
                        tick,
                        state: &states[i],
                        neighbours: &info,
                        deadline: None,
                    })
                    .expect("steps");
                assert!(
                    outcome.fallback.is_none(),
                    "tick {tick}: {:?}",
                    outcome.status
                );
                assert!(outcome.inputs[0].amax() <= 1.0, "{}", outcome.inputs[0]);
                let model = crate::model::DoubleIntegrator::new(2).expect("model");
                states[i] = models::VesselModel::step(
                    &model,
                    &states[i],
                    &outcome.inputs[0],
                    &DVector::zeros(4),
                    0.5,
                );
                next[i] = outcome.broadcast;
            }
            broadcasts = next;
            sent = [tick, tick];
        }
        let gap = &states[1] - &states[0];
        assert!((gap[0] - 3.0).abs() < 1e-3 && gap[1].abs() < 1e-3, "{gap}");
        assert!(
            (states[0][2] - 0.5).abs() < 1e-3 && states[0][3].abs() < 1e-3,
            "{}",
            states[0]
        );
    }

    /// With a budget already spent the step does not solve: the first returns the predesigned
    /// law (zero acceleration), the next the shifted plan, both at once and counted as misses.
    #[test]
    fn a_step_out_of_budget_returns_the_fallback_in_time() {
        let mut controller = FormationMpc::new(&params(), &agent(1, 2)).expect("builds");
        let state = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0]);
        let budget = std::time::Duration::from_micros(1);
        let mut step = |deadline: Option<Instant>| {
            let started = Instant::now();
            let outcome = controller
                .step(&StepContext {
                    tick: 0,
                    state: &state,
                    neighbours: &[],
                    deadline,
                })
                .expect("steps");
            (outcome, started.elapsed())
        };
        let (first, took) = step(Some(Instant::now() + budget));
        assert_eq!(first.status, SolveStatus::MaxTime);
        assert_eq!(first.fallback, Some(Fallback::PredesignedSaturated));
        assert!(first.budget_missed);
        assert!(first.inputs.iter().all(|u| u.amax() == 0.0));
        // A margin for a loaded machine; the solve itself is not even started.
        assert!(
            took < budget + std::time::Duration::from_millis(20),
            "{took:?}"
        );
        let (solved, _) = step(None);
        assert_eq!(
            (solved.status, solved.budget_missed),
            (SolveStatus::Solved, false)
        );
        let (shifted, took) = step(Some(Instant::now() + budget));
        assert_eq!(shifted.fallback, Some(Fallback::ShiftedCandidate));
        assert!(shifted.budget_missed && took < budget + std::time::Duration::from_millis(20));
        // The shifted plan is the solved one, one step on.
        assert_eq!(shifted.inputs[0], solved.inputs[1]);
    }
}
