//! How a Chapter 4 step solves (4.16): `c = 0` when the law is feasible, the input relaxation,
//! the proof of infeasibility (these three exact), the condensed problem (the terminal cone's
//! multiplier search, then the search over several cones' multipliers, then the dense
//! interior-point method), and Clarabel, in that order; each module says when its answer is
//! the problem's.

use clarabel::solver::IPSolver;
use nalgebra::DVector;

use super::super::box_qp::BoxQp;
use super::super::condensed_cones::{
    Answered, CondensedCones, CondensedOptions, CondensedProgram, CondensedShape, CondensedStep,
};
use super::super::law_feasible::{LawCheck, LawVerdict};
use super::super::{ControllerError, SolveStatus, StepContext};
use super::setup::condensed_model;
use super::{Model, RobustConsensus, Workspace};

impl RobustConsensus {
    /// The constraints of this step, for checking a prediction against them.
    fn law_check(&self) -> LawCheck<'_> {
        let (model, work) = (&self.model, &self.work);
        LawCheck {
            law: &self.law,
            gain_k: &model.gain_k,
            s_factor_t: &model.s_factor_t,
            neighbour_sum: &work.neighbour_sum,
            tube_centre: &work.tube_centre,
            u_max: model.u_max,
            tube_radius: model.tube_radius,
            terminal_centre: &work.terminal_centre,
            terminal_radius: work.terminal_radius,
        }
    }

    /// Which constraints `c = 0` meets at this step; rolls the law into `work.states` and its
    /// inputs into `work.law_inputs`.
    fn law_verdict(&mut self, state: &DVector<f64>) -> LawVerdict {
        // The buffers the check writes are taken out of the workspace (no allocation: empty
        // vectors) so that the check can borrow the rest of it.
        let mut states = std::mem::take(&mut self.work.states);
        let mut law_inputs = std::mem::take(&mut self.work.law_inputs);
        let mut scratch_n = std::mem::take(&mut self.work.scratch_n);
        states[0].copy_from(state);
        let horizon_states = &mut states[..=self.model.horizon];
        let verdict = self
            .law_check()
            .check(horizon_states, &mut law_inputs, &mut scratch_n);
        (self.work.states, self.work.law_inputs, self.work.scratch_n) =
            (states, law_inputs, scratch_n);
        // Only a step that may go on to the terminal-reach proof or the condensed problem needs
        // where the law goes.
        if verdict != LawVerdict::Feasible {
            self.keep_law_prediction();
        }
        verdict
    }

    /// Keeps the law's prediction (just rolled into `work.states`) and where it ends relative
    /// to the terminal set.
    fn keep_law_prediction(&mut self) {
        let work = &mut self.work;
        for (kept, state) in work.law_states.iter_mut().zip(&work.states) {
            kept.copy_from(state);
        }
        work.terminal_offset.gemv(
            1.0,
            &self.model.s_factor_t,
            &work.states[self.model.horizon],
            0.0,
        );
        work.terminal_offset -= &work.terminal_centre;
    }

    /// The condensed program (`controller::condensed_cones`) this controller would hand its
    /// dense solver at `ctx`, in `shape`, with a solver of its own at the gap and feasibility
    /// tolerance `tolerance`; for benchmarks and solver comparisons. Changes nothing the
    /// controller remembers.
    pub fn condensed_program(
        &mut self,
        ctx: &StepContext<'_>,
        shape: CondensedShape,
        tolerance: f64,
    ) -> Result<CondensedProgram, ControllerError> {
        self.prepare(ctx)?;
        self.law_verdict(ctx.state);
        self.keep_law_prediction();
        let model = condensed_model(&self.model, &self.relaxation);
        Ok(CondensedCones::program(
            &model,
            &condensed_step(&self.model, &self.work, None),
            shape,
            tolerance,
        ))
    }

    /// Whether (4.16) is proven infeasible without the solver (after [`Self::law_verdict`]).
    fn terminal_out_of_reach(&mut self) -> bool {
        let work = &self.work;
        self.terminal_reach.proves_unreachable(
            &work.law_inputs,
            self.model.u_max,
            &work.terminal_offset,
            work.terminal_radius,
        )
    }

    /// The relaxation's optimum into `work.plan_c`, if it lies in the cones (then it is the
    /// optimum of (4.16)); rolls it out into `work.states` to check.
    fn relaxation_solves(&mut self, state: &DVector<f64>) -> bool {
        let work = &mut self.work;
        if !self
            .relaxation
            .solve(&work.law_inputs, self.model.u_max, &mut work.plan_c)
        {
            return false;
        }
        self.work.relaxed = true;
        // The step rolls the chosen plan out again afterwards (a few microseconds): simpler
        // than telling it that this roll-out already is the plan's.
        self.roll_out(state);
        let states = std::mem::take(&mut self.work.states);
        let mut scratch_n = std::mem::take(&mut self.work.scratch_n);
        let inside = self
            .law_check()
            .cones_hold(&states[..=self.model.horizon], &mut scratch_n);
        (self.work.states, self.work.scratch_n) = (states, scratch_n);
        inside
    }

    /// The condensed problem's optimum into `work.plan_c`, if the dense solver reaches its
    /// tolerances (after [`Self::law_verdict`]).
    fn condensed_solves(&mut self) -> bool {
        let relaxed = self.work.relaxed.then(|| self.relaxation.box_qp());
        let step = condensed_step(&self.model, &self.work, relaxed);
        let options = CondensedOptions {
            cone_generation: self.options.cone_generation,
            terminal_multiplier: self.options.terminal_multiplier,
            cone_multipliers: self.options.cone_multipliers,
        };
        match self.condensed.solve(&step, options) {
            Ok(Answered::Multiplier) => self.paths.condensed_by_multiplier += 1,
            Ok(Answered::Multipliers) => self.paths.condensed_by_multipliers += 1,
            Ok(Answered::Programs(programs)) => self.paths.condensed_programs += programs as u64,
            Err(_) => return false,
        }
        self.relaxation
            .write_plan(self.condensed.solution(), &mut self.work.plan_c);
        true
    }

    /// Solves (4.16) after [`Self::prepare`]: `c = 0` if that is feasible (and the shortcut is
    /// on), else the input relaxation's optimum if it lies in the cones, else by Clarabel (with
    /// `b` written now). Returns the classified status; when it is usable,
    /// `work.plan_c` holds the solution.
    ///
    /// With a `deadline` (the step's compute budget), the exact shortcuts still run (they take
    /// microseconds), the condensed problem only if the deadline has not passed, and Clarabel
    /// with the time that is left as its `time_limit`: a step out of time returns
    /// `SolveStatus::MaxTime` (and the caller its documented fallback).
    pub(super) fn solve(
        &mut self,
        state: &DVector<f64>,
        deadline: Option<std::time::Instant>,
    ) -> Result<SolveStatus, ControllerError> {
        self.work.relaxed = false;
        if self.options.law_shortcut {
            match self.law_verdict(state) {
                LawVerdict::Feasible => {
                    self.work.plan_c.iter_mut().for_each(|c| c.fill(0.0));
                    self.paths.law += 1;
                    return Ok(SolveStatus::Solved);
                }
                LawVerdict::InputsBeyondBound
                    if self.options.input_relaxation && self.relaxation_solves(state) =>
                {
                    self.paths.relaxation += 1;
                    return Ok(SolveStatus::Solved);
                }
                _ if self.options.terminal_reach && self.terminal_out_of_reach() => {
                    self.paths.infeasible += 1;
                    return Ok(SolveStatus::PrimalInfeasible);
                }
                _ => {}
            }
            if kind::controller::expired(deadline) {
                return Ok(SolveStatus::MaxTime);
            }
            if self.options.condensed && self.condensed_solves() {
                self.paths.condensed += 1;
                return Ok(SolveStatus::Solved);
            }
        }
        if kind::controller::expired(deadline) {
            return Ok(SolveStatus::MaxTime);
        }
        self.paths.solver += 1;
        numerics::time_limit::set(&mut self.solver, kind::controller::remaining(deadline))
            .map_err(ControllerError::SolverSetup)?;
        self.fill_b(state)?;
        self.solver
            .update_b(&self.b)
            .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        self.solver.solve();
        let status = super::super::status::from_clarabel(self.solver.solution.status);
        let solution_finite = self.solver.solution.x.iter().all(|v| v.is_finite());
        let status = match (status.is_usable(), solution_finite) {
            (true, false) => SolveStatus::NumericalError,
            _ => status,
        };
        if status.is_usable() {
            self.layout
                .read_inputs(&self.solver.solution.x, &mut self.work.plan_c);
        }
        Ok(status)
    }
}

/// This step's data for the condensed program (after the law's prediction is kept).
fn condensed_step<'a>(
    model: &'a Model,
    work: &'a Workspace,
    relaxed: Option<&'a BoxQp>,
) -> CondensedStep<'a> {
    CondensedStep {
        relaxed,
        law_states: &work.law_states,
        law_inputs: &work.law_inputs,
        tube_centre: &work.tube_centre,
        u_max: model.u_max,
        tube_radius: model.tube_radius,
        terminal_offset: &work.terminal_offset,
        terminal_radius: work.terminal_radius,
    }
}
