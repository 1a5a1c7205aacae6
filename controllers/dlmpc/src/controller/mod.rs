//! Thesis Chapter 5: distributed Lyapunov-based MPC (DLMPC) for AUV formation tracking.
//!
//! Per step at `t_k = k delta`: the ESO (5.14) takes the measurement (`eso.rs`); the auxiliary
//! backstepping law (5.18) is computed from the virtual leader (5.30)
//! ([`crate::setup::reference_at`], `backstepping.rs`); then either that law is applied
//! (saturated to `tau_max`), or problem (5.25) is solved by sequential convex programming
//! (`scp.rs`) against the neighbours'
//! assumed trajectories (their broadcasts, shifted by their age, Section 5.3.2.2). The
//! broadcast is the predicted state trajectory, the last input held beyond the horizon.
//!
//! Fallback: a failed subproblem returns the candidate of Theorem 5.1, whose first input is the
//! saturated auxiliary law (reported as [`Fallback::AuxiliaryLaw`]). A step with a compute
//! budget (`kind::StepContext::deadline`) stops its SCP at the first iteration that would start
//! after the deadline, and each subproblem gets the time left as Clarabel's `time_limit`; it
//! then returns the best iterate (every accepted one meets the input box and the stability
//! constraint (5.25e)), or, if none was accepted, the same candidate as a failed subproblem
//! ([`Fallback::AuxiliaryLaw`]), with status `MaxTime`. A measurement or a
//! computation that is no longer finite yields a zero input and `diverged` in the diagnostics:
//! no NaN or infinity leaves the agent.

mod backstepping;
mod eso;
mod scp;
mod stage;

#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::time::Instant;

use crate::auv::{AuvState, Vec3};
use crate::diagnostics::DlmpcDiagnostics;
use crate::setup::{AssumedTrajectory, DlmpcMode, DlmpcSetup};
use nalgebra::DVector;

use crate::setup::reference_at;
use backstepping::{auxiliary_law, Gains};
use eso::Observer;
use kind::controller::{
    Controller, ControllerError, Fallback, SolveStatus, StepContext, StepOutcome,
};
use scp::{NeighbourPath, Scp, ScpConfig, StepData};

/// Parameters of one agent's DLMPC.
#[derive(Debug, Clone, PartialEq)]
pub struct DlmpcParams {
    pub setup: DlmpcSetup,
    pub agent: u16,
    pub sampling_period_s: f64,
}

pub struct Dlmpc {
    params: DlmpcParams,
    offsets: BTreeMap<u16, [f64; 2]>,
    own_offset: [f64; 2],
    gains: Gains,
    observer: Observer,
    scp: Scp,
    previous_plan: Option<Vec<Vec3>>,
    diagnostics: Option<DlmpcDiagnostics>,
}

impl Dlmpc {
    pub fn new(params: &DlmpcParams) -> Result<Self, ControllerError> {
        let s = &params.setup;
        let offsets: BTreeMap<u16, [f64; 2]> = s
            .formation
            .iter()
            .map(|f| (f.vessel.get(), f.offset))
            .collect();
        let own_offset = *offsets
            .get(&params.agent)
            .ok_or(ControllerError::InvalidParameter {
                name: "formation",
                reason: format!("no formation offset for vessel {}", params.agent),
            })?;
        if params.sampling_period_s.is_nan() || params.sampling_period_s <= 0.0 || s.horizon == 0 {
            return Err(ControllerError::InvalidParameter {
                name: "horizon",
                reason: "sampling period and horizon must be positive".into(),
            });
        }
        let config = ScpConfig {
            model: s.model,
            substeps: s.model_substeps.max(1),
            integrator: s.model_integrator,
            dt: params.sampling_period_s,
            horizon: s.horizon as usize,
            tau_max: s.tau_max,
            weight_formation: s.weight_formation,
            weight_tracking: s.weight_tracking,
            weight_input: s.weight_input,
            weight_formation_terminal: s.weight_formation_terminal,
            weight_tracking_terminal: s.weight_tracking_terminal,
            collision: s.collision_avoidance.then_some((
                s.collision_gamma,
                s.collision_smoothness,
                s.safety_radius,
            )),
            collision_at_terminal: s.collision_at_terminal,
            max_iterations: s.scp_max_iterations.max(1),
        };
        Ok(Self {
            gains: Gains {
                kp: s.gain_kp,
                kd: s.gain_kd,
                lambda: s.gain_lambda,
            },
            observer: Observer::new(s.observer_gains, s.observer_substeps),
            scp: Scp::new(config).map_err(ControllerError::SolverSetup)?,
            offsets,
            own_offset,
            params: params.clone(),
            previous_plan: None,
            diagnostics: None,
        })
    }

    fn horizon(&self) -> usize {
        self.params.setup.horizon as usize
    }

    fn saturate(&self, tau: &Vec3) -> Vec3 {
        let max = self.params.setup.tau_max;
        tau.map(|v| v.clamp(-max, max))
    }

    /// `x_ir` at `t + k delta`, k = 0..=N.
    fn desired_states(&self, t: f64) -> Vec<AuvState> {
        let dt = self.params.sampling_period_s;
        (0..=self.horizon())
            .map(|k| {
                let p = reference_at(
                    &self.params.setup.reference,
                    t + k as f64 * dt,
                    self.own_offset,
                );
                [p.eta[0], p.eta[1], p.eta[2], p.nu[0], p.nu[1], p.nu[2]]
            })
            .collect()
    }

    /// Neighbours' assumed trajectories at this tick: each broadcast shifted by its age (or
    /// as sent, `assumed_trajectory = "as_sent"`), the last state held if it runs out.
    fn neighbour_paths(
        &self,
        ctx: &StepContext<'_>,
    ) -> Result<Vec<NeighbourPath>, ControllerError> {
        ctx.neighbours
            .iter()
            .map(|n| {
                let offset_j =
                    self.offsets
                        .get(&n.id)
                        .ok_or(ControllerError::InvalidParameter {
                            name: "formation",
                            reason: format!("no formation offset for neighbour {}", n.id),
                        })?;
                if n.states.is_empty() {
                    return Err(ControllerError::EmptyBroadcast { id: n.id });
                }
                let age = ctx.tick.checked_sub(n.sent_tick).ok_or(
                    ControllerError::BroadcastFromFuture {
                        id: n.id,
                        sent_tick: n.sent_tick,
                        now_tick: ctx.tick,
                    },
                )? as usize;
                let age = match self.params.setup.assumed_trajectory {
                    AssumedTrajectory::Shifted => age,
                    AssumedTrajectory::AsSent => 0,
                };
                let states = (0..=self.horizon())
                    .map(|k| {
                        let x = &n.states[(age + k).min(n.states.len() - 1)];
                        std::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0))
                    })
                    .collect();
                Ok(NeighbourPath {
                    states,
                    offset: [
                        self.own_offset[0] - offset_j[0],
                        self.own_offset[1] - offset_j[1],
                    ],
                })
            })
            .collect()
    }

    /// Theorem 5.1's candidate: the saturated auxiliary input, then the previous plan shifted,
    /// its last input held.
    fn candidate(&self, auxiliary: Vec3) -> Vec<Vec3> {
        let n = self.horizon();
        let mut plan = vec![auxiliary; n];
        if let Some(previous) = &self.previous_plan {
            for (k, slot) in plan.iter_mut().enumerate().skip(1) {
                *slot = previous[(k + 1).min(previous.len() - 1)];
            }
        }
        plan
    }

    fn diverged_outcome(&mut self, started: Instant) -> StepOutcome {
        let zero = DVector::zeros(3);
        self.diagnostics = Some(DlmpcDiagnostics {
            lyapunov: 0.0,
            disturbance_estimate: vec![0.0; 3],
            position_estimate: Vec::new(),
            lyapunov_rate_applied: 0.0,
            lyapunov_rate_auxiliary: 0.0,
            iterations: 0,
            diverged: true,
        });
        StepOutcome {
            inputs: vec![zero],
            broadcast: vec![DVector::zeros(6); self.horizon() + 1 + self.extension()],
            status: SolveStatus::NumericalError,
            cost: 0.0,
            fallback: None,
            solve_time_us: started.elapsed().as_micros() as u64,
            hold_ticks: 1,
            consistency_active: false,
            ancillary: None,
            budget_missed: false,
        }
    }

    fn extension(&self) -> usize {
        self.params.setup.broadcast_extension as usize
    }
}

impl std::fmt::Debug for Dlmpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dlmpc")
            .field("params", &self.params)
            .field("observer", &self.observer)
            .finish_non_exhaustive()
    }
}

fn finite(values: impl IntoIterator<Item = f64>) -> bool {
    values.into_iter().all(f64::is_finite)
}

impl Dlmpc {
    /// What the last step reported beyond its outcome.
    pub fn last_diagnostics(&self) -> Option<&DlmpcDiagnostics> {
        self.diagnostics.as_ref()
    }
}

impl Controller for Dlmpc {
    /// Before its first broadcast a neighbour is assumed to drift with zero input.
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        let x0: AuvState = std::array::from_fn(|i| initial_state.get(i).copied().unwrap_or(0.0));
        let plan = vec![[0.0; 3]; self.horizon()];
        self.scp
            .rollout(&x0, &plan, self.extension())
            .iter()
            .map(|x| DVector::from_column_slice(x))
            .collect()
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        if ctx.state.len() != 6 {
            return Err(ControllerError::DimensionMismatch {
                what: "state",
                expected: (6, 1),
                found: (ctx.state.len(), 1),
            });
        }
        let x: AuvState = std::array::from_fn(|i| ctx.state[i]);
        if !finite(x) {
            return Ok(self.diverged_outcome(started));
        }
        let setup = self.params.setup.clone();
        let t = ctx.tick as f64 * self.params.sampling_period_s;
        self.observer
            .update(&setup.model, &x, self.params.sampling_period_s);
        let estimate = self.observer.current();
        let used_current = if setup.use_observer {
            estimate
        } else {
            [0.0; 3]
        };
        let desired = reference_at(&setup.reference, t, self.own_offset);
        let law = auxiliary_law(&setup.model, &self.gains, &x, &desired, &used_current);
        let auxiliary = self.saturate(&law.tau);
        let mut budget_missed = false;
        let (plan, cost, status, fallback, iterations) = match setup.mode {
            DlmpcMode::Auxiliary => (
                vec![auxiliary; self.horizon()],
                0.0,
                SolveStatus::NotSolved,
                None,
                0,
            ),
            DlmpcMode::Mpc => {
                let reference = self.desired_states(t);
                let neighbours = self.neighbour_paths(ctx)?;
                let data = StepData {
                    x0: x,
                    reference: &reference,
                    neighbours: &neighbours,
                    stability_gradient: law.gradient,
                    auxiliary,
                    deadline: ctx.deadline,
                };
                let candidate = self.candidate(auxiliary);
                let result = self.scp.solve(&data, candidate);
                let fallback = result.fell_back.then_some(Fallback::AuxiliaryLaw);
                budget_missed = result.timed_out;
                (
                    result.plan,
                    result.cost,
                    result.status,
                    fallback,
                    result.iterations,
                )
            }
        };
        let plan_finite = finite(plan.iter().flatten().copied())
            && finite([law.lyapunov, law.rate(&plan[0]), law.rate(&auxiliary), cost])
            && finite(estimate)
            && finite(self.observer.position());
        if !plan_finite {
            return Ok(self.diverged_outcome(started));
        }
        self.observer.applied(&x, &plan[0]);
        let broadcast = self.scp.rollout(&x, &plan, self.extension());
        if !finite(broadcast.iter().flatten().copied()) {
            return Ok(self.diverged_outcome(started));
        }
        self.diagnostics = Some(DlmpcDiagnostics {
            lyapunov: law.lyapunov,
            disturbance_estimate: estimate.to_vec(),
            position_estimate: self.observer.position().to_vec(),
            lyapunov_rate_applied: law.rate(&plan[0]),
            lyapunov_rate_auxiliary: law.rate(&auxiliary),
            iterations,
            diverged: false,
        });
        self.previous_plan = Some(plan.clone());
        Ok(StepOutcome {
            inputs: plan.iter().map(|u| DVector::from_column_slice(u)).collect(),
            broadcast: broadcast
                .iter()
                .map(|s| DVector::from_column_slice(s))
                .collect(),
            status,
            cost,
            fallback,
            solve_time_us: started.elapsed().as_micros() as u64,
            hold_ticks: 1,
            consistency_active: false,
            ancillary: None,
            budget_missed,
        })
    }

    fn name(&self) -> &'static str {
        match self.params.setup.mode {
            DlmpcMode::Mpc => "dlmpc",
            DlmpcMode::Auxiliary => "auxiliary_law",
        }
    }

    fn diagnostics(&self) -> Option<Vec<u8>> {
        self.diagnostics.as_ref().map(kind::encode_params)
    }
}
