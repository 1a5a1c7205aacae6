//! Sequential convex programming for problem (6.11): linearise the nominal surge map around
//! the current guess, solve the conic subproblem, roll its inputs out through the nonlinear
//! map, repeat until the inputs stop moving (bounded iterations). Warm start: the candidate
//! (6.16). The rolled-out plan must satisfy (6.11d), (6.11e), (6.11j) and (6.11k) for the
//! nonlinear model; otherwise, or when a subproblem fails, the candidate is applied.
//!
//! With a compute budget (`Situation::deadline`) no iteration starts after the deadline and
//! each subproblem gets the time left as Clarabel's `time_limit`; out of time, the last
//! iterate is applied if it meets those constraints, else the candidate (the shifted previous
//! plan, or the terminal law before any), with status `MaxTime`.

use crate::params::PlatoonWeights;
use crate::setup::TubePlatoonSetup;

use super::nominal::{add, norm, sub, Linearisation, Member, Pair, Reference};
use super::qp::{Layout, MemberData, ProblemData, Subproblem};
use kind::controller::{Fallback, SolveStatus};
use kind::ControllerError;

/// Slack allowed when checking the rolled-out plan against the constraints: the subproblem
/// meets them for the linearised map; the rollout differs by the (tiny, once converged)
/// linearisation error plus the solver's tolerance.
const FEASIBILITY_TOLERANCE: f64 = 1e-4;

/// A nominal plan: `errors[j] = z_bar(j)`, `j = 0..=N`; `inputs[j] = u_bar(j)`, `j = 0..N`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    pub errors: Vec<Pair>,
    pub inputs: Vec<f64>,
}

/// What one step knows before solving.
#[derive(Debug, Clone)]
pub(crate) struct Situation {
    pub tick: u64,
    pub t: f64,
    pub z0: Pair,
    pub own_assumed: Vec<Pair>,
    pub predecessor_assumed: Vec<Pair>,
    pub predecessor_assumed_inputs: Vec<f64>,
    pub safety_level: f64,
    /// The step's deadline (`kind::StepContext::deadline`).
    pub deadline: Option<std::time::Instant>,
}

#[derive(Debug, Clone)]
pub(crate) struct ScpResult {
    pub plan: Plan,
    pub status: SolveStatus,
    pub fallback: Option<Fallback>,
    pub cost: f64,
    /// Whether the deadline stopped the iterations (the status is then `MaxTime`).
    pub timed_out: bool,
}

pub(crate) struct Scp {
    pub problem: Subproblem,
    horizon: usize,
    max_iterations: u32,
    tolerance: f64,
    weights: PlatoonWeights,
    terminal_gain: Pair,
    terminal_level: f64,
    assumed_bound: f64,
    period_s: f64,
}

fn member_data<'a>(track: &'a Track, member: &Member) -> MemberData<'a> {
    MemberData {
        z0: track.z0,
        lin: &track.lin,
        q_lin: &track.q_lin,
        u_lin: &track.inputs,
        desired: &track.desired,
        feedforward: &track.feedforward,
        input_bound: member.input_bound,
    }
}

/// One member's trajectory data along the horizon.
struct Track {
    desired: Vec<Pair>,
    feedforward: Vec<f64>,
    z0: Pair,
    inputs: Vec<f64>,
    errors: Vec<Pair>,
    /// Linearisation points (absolute coordinates) and linearisations, rewritten in place.
    q_lin: Vec<Pair>,
    lin: Vec<Linearisation>,
    /// The subproblem's inputs of the last iteration.
    fresh: Vec<f64>,
}

impl Track {
    fn new(reference: &Reference, member: &Member, t: f64, z0: Pair, inputs: Vec<f64>) -> Self {
        let n = inputs.len();
        let time = |j: usize| t + j as f64 * reference.period_s;
        let mut track = Self {
            desired: (0..=n)
                .map(|j| reference.desired(member.index, time(j)))
                .collect(),
            feedforward: (0..n)
                .map(|j| reference.feedforward(member, time(j)))
                .collect(),
            z0,
            inputs,
            errors: vec![[0.0, 0.0]; n + 1],
            q_lin: vec![[0.0, 0.0]; n],
            lin: vec![Linearisation::default(); n],
            fresh: vec![0.0; n],
        };
        track.roll_out(reference, member, t);
        track
    }

    fn roll_out(&mut self, reference: &Reference, member: &Member, t: f64) {
        reference.roll_out(member, t, self.z0, &self.inputs, &mut self.errors);
    }

    /// Linearises the map along the current guess, in place.
    fn linearise(&mut self, reference: &Reference, member: &Member) {
        for j in 0..self.inputs.len() {
            self.q_lin[j] = add(self.errors[j], self.desired[j]);
            self.lin[j] = reference.linearise(member, self.q_lin[j], self.inputs[j]);
        }
    }

    /// Takes the subproblem's inputs (in `fresh`), rolls them out; returns the largest change.
    fn accept(&mut self, reference: &Reference, member: &Member, t: f64) -> f64 {
        let mut change = 0.0f64;
        for (old, new) in self.inputs.iter_mut().zip(&self.fresh) {
            // Only the solver's tolerance can put an input past its bound.
            let new = new.clamp(-member.input_bound, member.input_bound);
            change = change.max((new - *old).abs());
            *old = new;
        }
        self.roll_out(reference, member, t);
        change
    }
}

impl Scp {
    pub fn new(setup: &TubePlatoonSetup, period_s: f64) -> Result<Self, ControllerError> {
        let layout = Layout::new(
            setup.horizon as usize,
            1 + usize::from(setup.predecessor.is_some()),
        );
        Ok(Self {
            problem: Subproblem::new(layout, setup.weights, period_s)?,
            horizon: layout.horizon,
            max_iterations: setup.scp_max_iterations.max(1),
            tolerance: setup.scp_tolerance,
            weights: setup.weights,
            terminal_gain: setup.terminal_gain,
            terminal_level: setup.terminal_level,
            assumed_bound: setup.assumed_bound,
            period_s,
        })
    }

    /// Candidate (6.16): the previous plan's inputs shifted by its age, the terminal law for
    /// the rest, rolled out from `z0`. Without a previous plan: the terminal law throughout.
    fn candidate(
        &self,
        reference: &Reference,
        own: &Member,
        situation: &Situation,
        previous: Option<(u64, &Plan)>,
    ) -> Vec<f64> {
        let age = previous.map_or(0, |(at, _)| situation.tick.saturating_sub(at) as usize);
        let mut inputs = Vec::with_capacity(self.horizon);
        let mut q = add(situation.z0, reference.desired(own.index, situation.t));
        for j in 0..self.horizon {
            let tj = situation.t + j as f64 * self.period_s;
            let kept = previous.and_then(|(_, plan)| plan.inputs.get(j + age).copied());
            let u = kept.unwrap_or_else(|| {
                let z = sub(q, reference.desired(own.index, tj));
                reference.terminal_law(own, self.terminal_gain, z, tj)
            });
            inputs.push(u);
            q = reference.step(own, q, u);
        }
        inputs
    }

    pub fn solve(
        &mut self,
        reference: &Reference,
        (own, predecessor): (&Member, Option<&Member>),
        situation: &Situation,
        previous: Option<(u64, &Plan)>,
    ) -> Result<ScpResult, ControllerError> {
        let n = self.horizon;
        let candidate = self.candidate(reference, own, situation, previous);
        let mut own_track =
            Track::new(reference, own, situation.t, situation.z0, candidate.clone());
        let mut pred_track = predecessor.map(|p| {
            let inputs = situation.predecessor_assumed_inputs[..n].to_vec();
            Track::new(
                reference,
                p,
                situation.t,
                situation.predecessor_assumed[0],
                inputs,
            )
        });
        let mut converged = false;
        let mut failure = None;
        let (mut timed_out, mut accepted) = (false, 0u32);
        for _ in 0..self.max_iterations {
            if kind::controller::expired(situation.deadline) {
                timed_out = true;
                break;
            }
            match self.iterate(
                reference,
                (own, predecessor),
                (&mut own_track, pred_track.as_mut()),
                situation,
            )? {
                // Only a deadline gives Clarabel a finite time limit.
                Err(SolveStatus::MaxTime) => {
                    timed_out = true;
                    break;
                }
                Err(status) => {
                    failure = Some(status);
                    break;
                }
                Ok(change) if change < self.tolerance => {
                    converged = true;
                    break;
                }
                Ok(_) => accepted += 1,
            }
        }
        // Out of time, the last iterate is kept if it meets the nonlinear constraints (as a
        // converged one must); else the candidate, as after a failed subproblem.
        let keep_iterate =
            timed_out && accepted > 0 && self.feasible(&own_track, pred_track.as_ref(), situation);
        let status = match failure {
            _ if timed_out => SolveStatus::MaxTime,
            Some(status) => status,
            None if !self.feasible(&own_track, pred_track.as_ref(), situation) => {
                SolveStatus::InsufficientProgress
            }
            None if converged => SolveStatus::Solved,
            None => SolveStatus::AlmostSolved,
        };
        let fallback = (!status.is_usable() && !keep_iterate).then(|| {
            own_track.inputs = candidate;
            own_track.roll_out(reference, own, situation.t);
            if previous.is_some() {
                Fallback::ShiftedCandidate
            } else {
                Fallback::PredesignedSaturated
            }
        });
        let cost = self.cost(&own_track, pred_track.as_ref(), situation);
        Ok(ScpResult {
            plan: Plan {
                errors: own_track.errors,
                inputs: own_track.inputs,
            },
            status,
            fallback,
            cost,
            timed_out,
        })
    }

    /// One SCP iteration: linearise along the guess, solve the subproblem, roll its inputs out.
    /// `Ok(change)`: the largest input change; `Err(status)`: the subproblem failed.
    fn iterate(
        &mut self,
        reference: &Reference,
        (own, predecessor): (&Member, Option<&Member>),
        (own_track, mut pred_track): (&mut Track, Option<&mut Track>),
        situation: &Situation,
    ) -> Result<Result<f64, SolveStatus>, ControllerError> {
        own_track.linearise(reference, own);
        if let (Some(track), Some(p)) = (pred_track.as_deref_mut(), predecessor) {
            track.linearise(reference, p);
        }
        let data = ProblemData {
            own: member_data(own_track, own),
            predecessor: pred_track
                .as_deref()
                .zip(predecessor)
                .map(|(track, p)| member_data(track, p)),
            own_assumed: &situation.own_assumed,
            predecessor_assumed: &situation.predecessor_assumed,
            predecessor_assumed_input: situation.predecessor_assumed_inputs[0],
            safety_level: situation.safety_level,
            assumed_bound: self.assumed_bound,
            terminal_level: self.terminal_level,
            deadline: situation.deadline,
        };
        let status = numerics::status::from_clarabel(self.problem.solve(&data)?);
        if !status.is_usable() {
            return Ok(Err(status));
        }
        if !self.problem.solution_finite() {
            return Ok(Err(SolveStatus::NumericalError));
        }
        self.problem.inputs_of(0, &mut own_track.fresh);
        let mut change = own_track.accept(reference, own, situation.t);
        if let (Some(track), Some(p)) = (pred_track, predecessor) {
            self.problem.inputs_of(1, &mut track.fresh);
            change = change.max(track.accept(reference, p, situation.t));
        }
        Ok(Ok(change))
    }

    /// (6.11d), (6.11e), (6.11j), (6.11k) on the rolled-out plan.
    fn feasible(&self, own: &Track, pred: Option<&Track>, situation: &Situation) -> bool {
        let n = self.horizon;
        let tol = FEASIBILITY_TOLERANCE;
        let assumed_ok = (1..n).all(|j| {
            norm(sub(own.errors[j], situation.own_assumed[j])) <= self.assumed_bound + tol
        });
        let terminal_ok = norm(own.errors[n]) <= self.terminal_level + tol
            && pred.is_none_or(|p| norm(p.errors[n]) <= self.terminal_level + tol);
        let safety_ok = pred.is_none_or(|p| {
            (1..=n).all(|j| own.errors[j][0] - p.errors[j][0] <= situation.safety_level + tol)
        });
        assumed_ok && terminal_ok && safety_ok
    }

    /// Cost (6.10) of the plans, the integral as `T sum_j`, inputs relative to `u_ff`.
    fn cost(&self, own: &Track, pred: Option<&Track>, situation: &Situation) -> f64 {
        let (w, t, n) = (&self.weights, self.period_s, self.horizon);
        let quad = |z: Pair, d: [f64; 2]| d[0] * z[0] * z[0] + d[1] * z[1] * z[1];
        let mut cost = 0.0;
        for j in 0..n {
            let z = own.errors[j];
            let du = own.inputs[j] - own.feedforward[j];
            cost +=
                t * (quad(z, w.q) + quad(sub(z, situation.own_assumed[j]), w.f) + w.r * du * du);
            if let Some(p) = pred {
                let dup = p.inputs[j] - p.feedforward[j];
                cost += t
                    * (quad(sub(z, situation.predecessor_assumed[j]), w.h)
                        + quad(p.errors[j], w.q_pred)
                        + w.r_pred * dup * dup);
            }
        }
        cost += quad(own.errors[n], w.p);
        if let Some(p) = pred {
            cost += quad(p.errors[n], w.p_pred);
        }
        cost
    }
}
