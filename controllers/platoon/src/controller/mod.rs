//! Tube-based DMPC platooning of heterogeneous surface vessels, thesis Chapter 6.
//!
//! Each step at `t_k` (Algorithm 4): take the nominal error state `z_bar_i(t_k)` (propagated
//! from the last plan, or the measurement for the `Measured` baseline), build the own assumed
//! trajectory (6.9) and the predecessor's from its delivered broadcast, solve problem (6.11) by
//! sequential convex programming (the quadratic damping is nonlinear) with one Clarabel
//! subproblem built once, and hand the plant the ancillary plan for `[t_k, t_k + T)`: `u_bar`,
//! the nominal trajectory on a fine grid, and the gain of (6.13).
//!
//! "Zero input" of the error dynamics: (6.5) only has `f(0) = 0` (Assumption 6.1) when the
//! input is measured from the force that holds the reference, `u_ff(t)`; so the cost's `R`
//! term, the assumed input beyond a horizon and the terminal law are relative to `u_ff`.
//! The bounds (6.11c)/(6.11i) are on the total nominal force.

mod nominal;
mod qp;
mod scp;
#[cfg(test)]
mod tests;

use std::time::Instant;

use msgs::agent_to_plant::AncillaryPlan;

use crate::params::NominalStart;
use crate::setup::TubePlatoonSetup;
use nalgebra::DVector;

use kind::{Controller, ControllerError, NeighbourInfo, StepContext, StepOutcome};
use nominal::{add, sub, Member, Pair, Reference};
use scp::{Plan, Scp, Situation};

/// Parameters of the platoon controller: the wire's setup and the sampling period.
#[derive(Debug, Clone, PartialEq)]
pub struct TubePlatoonParams {
    pub setup: TubePlatoonSetup,
    pub sampling_period_s: f64,
}

/// Values per broadcast row: `[x^e, mu^e, u_bar]`.
const BROADCAST_DIM: usize = 3;

pub struct TubePlatoon {
    setup: TubePlatoonSetup,
    reference: Reference,
    own: Member,
    predecessor: Option<Member>,
    scp: Scp,
    /// Tick and plan (`z(0..=N)`, `u(0..N)`) last applied.
    last: Option<(u64, Plan)>,
}

impl std::fmt::Debug for TubePlatoon {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TubePlatoon")
            .field("own", &self.own)
            .field("predecessor", &self.predecessor)
            .finish_non_exhaustive()
    }
}

fn member(m: &crate::setup::PlatoonMember) -> Member {
    Member {
        index: m.index,
        surge: m.surge,
        input_bound: m.nominal_input_bound,
        tube_position_bound: m.tube_position_bound,
    }
}

impl TubePlatoon {
    pub fn new(params: &TubePlatoonParams) -> Result<Self, ControllerError> {
        let setup = params.setup.clone();
        if !(params.sampling_period_s.is_finite() && params.sampling_period_s > 0.0) {
            return Err(ControllerError::InvalidParameter {
                name: "sampling_period_s",
                reason: "must be > 0".into(),
            });
        }
        if setup.horizon < 2 || setup.plan_points < 2 {
            return Err(ControllerError::InvalidParameter {
                name: "horizon/plan_points",
                reason: "need a horizon of at least 2 and at least 2 plan points".into(),
            });
        }
        let reference = Reference {
            speed: setup.reference_speed.clone(),
            spacing_m: setup.spacing_m,
            period_s: params.sampling_period_s,
            substeps: setup.plan_points - 1,
        };
        let own = member(&setup.own);
        let predecessor = setup.predecessor.as_ref().map(member);
        let scp = Scp::new(&setup, params.sampling_period_s)?;
        Ok(Self {
            setup,
            reference,
            own,
            predecessor,
            scp,
            last: None,
        })
    }

    /// A controller in the same state (the plan last applied) with a solver of its own: a
    /// step taken mid-run from the same context twice (benchmarks).
    pub fn duplicate(&self) -> Result<Self, ControllerError> {
        let mut copy = Self::new(&TubePlatoonParams {
            setup: self.setup.clone(),
            sampling_period_s: self.reference.period_s,
        })?;
        copy.last.clone_from(&self.last);
        Ok(copy)
    }

    fn horizon(&self) -> usize {
        self.setup.horizon as usize
    }

    /// The subproblem's row generation on (the default) or off.
    #[cfg(test)]
    fn set_row_generation(&mut self, on: bool) {
        self.scp.problem.set_generation(on);
    }

    /// Solves the relaxation decided, and solves that needed every row.
    #[cfg(test)]
    fn row_generation_counts(&self) -> [u64; 2] {
        self.scp.problem.decided
    }

    /// `d_hat_safe = d_safe + e^x_max,i + e^x_max,i-1 + delta_check` of (6.11k), as a bound on
    /// `E (z_i - z_{i-1})`.
    fn safety_level(&self) -> f64 {
        let pred_tube = self
            .predecessor
            .as_ref()
            .map_or(0.0, |p| p.tube_position_bound);
        let d_hat = self.setup.safe_distance_m
            + self.own.tube_position_bound
            + pred_tube
            + self.setup.assumed_bound;
        self.setup.spacing_m - d_hat
    }

    /// The nominal error state at `t_k`.
    fn nominal_start(&self, tick: u64, t: f64, measured: Pair) -> Pair {
        let measured_error = sub(measured, self.reference.desired(self.own.index, t));
        match (self.setup.nominal_start, &self.last) {
            (NominalStart::Propagated, Some((at, plan))) => {
                let age = tick.saturating_sub(*at) as usize;
                plan.errors.get(age).copied().unwrap_or([0.0, 0.0])
            }
            _ => measured_error,
        }
    }

    /// The own assumed trajectory (6.9): the last plan shifted by its age, zero beyond.
    fn own_assumed(&self, tick: u64) -> Vec<Pair> {
        let n = self.horizon();
        match &self.last {
            Some((at, plan)) => {
                let age = tick.saturating_sub(*at) as usize;
                (0..=n)
                    .map(|j| plan.errors.get(j + age).copied().unwrap_or([0.0, 0.0]))
                    .collect()
            }
            None => vec![[0.0, 0.0]; n + 1],
        }
    }

    /// `z^a_{i-1}(j)` and `u^a_{i-1}(j)`, `j = 0..=N`, from the predecessor's broadcast
    /// shifted by its age; beyond what was sent: zero error and the feed-forward.
    fn predecessor_assumed(
        &self,
        tick: u64,
        t: f64,
        neighbours: &[NeighbourInfo<'_>],
    ) -> Result<(Vec<Pair>, Vec<f64>), ControllerError> {
        let n = self.horizon();
        let Some(pred) = &self.predecessor else {
            return Ok((vec![[0.0, 0.0]; n + 1], vec![0.0; n + 1]));
        };
        let info = neighbours
            .first()
            .ok_or(ControllerError::InvalidParameter {
                name: "neighbours",
                reason: "a follower needs its predecessor's broadcast".into(),
            })?;
        if info.sent_tick > tick {
            return Err(ControllerError::BroadcastFromFuture {
                id: info.id,
                sent_tick: info.sent_tick,
                now_tick: tick,
            });
        }
        let age = (tick - info.sent_tick) as usize;
        let mut z = Vec::with_capacity(n + 1);
        let mut u = Vec::with_capacity(n + 1);
        for j in 0..=n {
            let time = t + j as f64 * self.reference.period_s;
            match info.states.get(j + age) {
                Some(row) if row.len() == BROADCAST_DIM => {
                    z.push([row[0], row[1]]);
                    u.push(row[2]);
                }
                Some(_) => {
                    return Err(ControllerError::DimensionMismatch {
                        what: "predecessor broadcast",
                        expected: (BROADCAST_DIM, 1),
                        found: (info.states[0].len(), 1),
                    })
                }
                None => {
                    z.push([0.0, 0.0]);
                    u.push(self.reference.feedforward(pred, time));
                }
            }
        }
        Ok((z, u))
    }

    /// The ancillary plan for `[t_k, t_k + T)`: the nominal trajectory in absolute coordinates
    /// on the plan grid under `u_bar`, and `K_i = [k_p + k_d + d_i, M_x + k_d]` (6.13) with the
    /// damping `d_i = -X_u - X_|u|u |mu_i|` at the measured speed (zero gain for the baseline).
    fn ancillary_plan(&self, t: f64, z0: Pair, u_bar: f64, measured_speed: f64) -> AncillaryPlan {
        let q0 = add(z0, self.reference.desired(self.own.index, t));
        let mut nominal_states = Vec::with_capacity(self.setup.plan_points as usize);
        self.reference
            .integrate(&self.own, q0, u_bar, self.reference.substeps, |_, q| {
                nominal_states.push(q.to_vec());
            });
        let gain = match &self.setup.ancillary {
            Some(g) => {
                let s = &self.own.surge;
                let damping = -s.linear_drag - s.quadratic_drag * measured_speed.abs();
                vec![g.k_p + g.k_d + damping, s.mass_x + g.k_d]
            }
            None => vec![0.0, 0.0],
        };
        AncillaryPlan {
            nominal_states,
            gain: vec![gain],
        }
    }
}

impl Controller for TubePlatoon {
    /// Algorithm 4's initialisation: zero error along the reference, the feed-forward input.
    fn initial_broadcast(&self, _initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        let member = self.predecessor.as_ref().unwrap_or(&self.own);
        (0..=self.horizon())
            .map(|j| {
                let t = j as f64 * self.reference.period_s;
                DVector::from_vec(vec![0.0, 0.0, self.reference.feedforward(member, t)])
            })
            .collect()
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        kind::checks::check_vector("measured state", ctx.state, 2)?;
        let t = ctx.tick as f64 * self.reference.period_s;
        let measured = [ctx.state[0], ctx.state[1]];
        let z0 = self.nominal_start(ctx.tick, t, measured);
        let (pred_z, pred_u) = self.predecessor_assumed(ctx.tick, t, ctx.neighbours)?;
        let situation = Situation {
            tick: ctx.tick,
            t,
            z0,
            own_assumed: self.own_assumed(ctx.tick),
            predecessor_assumed: pred_z,
            predecessor_assumed_inputs: pred_u,
            safety_level: self.safety_level(),
            deadline: ctx.deadline,
        };
        let previous = self.last.as_ref().map(|(at, plan)| (*at, plan));
        let result = self.scp.solve(
            &self.reference,
            (&self.own, self.predecessor.as_ref()),
            &situation,
            previous,
        )?;
        let plan = result.plan;
        let broadcast = (0..=self.horizon())
            .map(|j| {
                let u = plan.inputs.get(j).copied().unwrap_or_else(|| {
                    let tj = t + j as f64 * self.reference.period_s;
                    self.reference.terminal_law(
                        &self.own,
                        self.setup.terminal_gain,
                        plan.errors[j],
                        tj,
                    )
                });
                DVector::from_vec(vec![plan.errors[j][0], plan.errors[j][1], u])
            })
            .collect();
        let ancillary = self.ancillary_plan(t, z0, plan.inputs[0], measured[1]);
        let inputs = plan
            .inputs
            .iter()
            .map(|&u| DVector::from_element(1, u))
            .collect();
        self.last = Some((ctx.tick, plan));
        Ok(StepOutcome {
            inputs,
            broadcast,
            status: result.status,
            cost: result.cost,
            fallback: result.fallback,
            solve_time_us: u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX),
            ancillary: Some(ancillary),
            hold_ticks: 1,
            consistency_active: false,
            budget_missed: result.timed_out,
        })
    }

    fn name(&self) -> &'static str {
        if self.setup.ancillary.is_some() {
            "tube_platoon"
        } else {
            "nominal_platoon"
        }
    }

    /// (6.11f)-(6.11k) need the predecessor's plan: an old one, extended by the feed-forward,
    /// is better than none.
    fn drops_aged_neighbours(&self) -> bool {
        false
    }

    fn broadcast_dim(&self, _state_dim: usize) -> usize {
        BROADCAST_DIM
    }

    fn ancillary_points(&self) -> Option<usize> {
        Some(self.setup.plan_points as usize)
    }
}
