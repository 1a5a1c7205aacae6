//! Robust DMPC consensus controller, thesis Section 4.4, problem (4.16).
//!
//! Each step: build the neighbour sums `s(k) = sum_j a_ij x_hat_j(k)` from the delivered
//! broadcasts (4.7), the own tube centre (previous plan shifted), write them into the conic
//! program's `b`, solve (`c = 0` without the solver when the predesigned law alone is feasible,
//! which makes it the optimum: [`super::law_feasible`]; else, when the law breaks only the
//! input bound, the cone-free relaxation's optimum if it lies in the cones, which makes it the
//! optimum too: [`super::input_relaxation`]; else, when the terminal set is provably out of
//! reach within the input bound, infeasible: [`super::terminal_reach`]; else the problem
//! condensed to its inputs, over the terminal cone first by a search for its multiplier
//! (`controller::terminal_multiplier`), then with the cones that answer misses by a search for
//! their multipliers too and, when it fails, by a dense interior-point method:
//! [`super::condensed_cones`]; else, when that does not reach its
//! tolerances, Clarabel), and roll
//! the chosen `c` sequence out through the protocol
//! `u(k) = K (w x(k) - s(k)) + c(k)` (note 5: `+` sign) from the measured state.
//!
//! Rolling out (rather than returning the solver's `x`) makes the broadcast exactly consistent
//! with the inputs; the inputs are clamped to `u_max`, which for a solved problem only removes
//! solver-tolerance residuals and for the shifted candidate is the documented saturation.

mod setup;
mod solve;

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver};
use models::vectors::refill;
use nalgebra::{DMatrix, DVector};

use super::assumed::{
    free_response_into, own_tube_centre_into, weighted_neighbour_sum_into, PredesignedLaw,
};
use super::condensed_cones::CondensedCones;
use super::input_relaxation::InputRelaxation;
use super::linalg::{self, Dims};
use super::qp_layout::{
    terminal_ball, AffineConstraintValues, ConstraintModel, QpLayout, StepData,
};
use super::terminal_reach::TerminalReach;
use super::{
    ConicProgram, Controller, ControllerError, Fallback, RobustConsensusParams, SolveStatus,
    StepContext, StepOutcome,
};
use setup::{build_solver, condensed_model, relaxation_model, validate};

/// Weight sum the solver is first built with (thesis convention `a_ij = 1 / |N_i|`); the
/// constraint values are re-targeted in place if the neighbours' weights sum differently.
const NOMINAL_WEIGHT_SUM: f64 = 1.0;

/// Robust DMPC consensus controller (problem (4.16)) with a Clarabel solver built once.
pub struct RobustConsensus {
    model: Model,
    layout: QpLayout,
    solver: DefaultSolver<f64>,
    constraint_values: AffineConstraintValues,
    constraint_nzval: Vec<f64>,
    /// Copies of the matrices the solver was built with (its own are not readable), for
    /// [`RobustConsensus::conic_program`].
    constraint_matrix: CscMatrix<f64>,
    objective: CscMatrix<f64>,
    b: Vec<f64>,
    /// Predesigned law at the weight sum the solver's constraint matrix currently encodes.
    law: PredesignedLaw,
    /// The cone-free relaxation at the law's weight sum.
    relaxation: InputRelaxation,
    /// The whole problem condensed to the inputs, for the dense solver (at the law's weight
    /// sum).
    condensed: CondensedCones,
    /// The proof that the terminal set is out of reach (independent of the weight sum).
    terminal_reach: TerminalReach,
    options: SolveOptions,
    paths: SolvePaths,
    work: Workspace,
    memory: Memory,
    /// The vectors of the last outcome the runtime gave back ([`Controller::recycle`]).
    spare: Spare,
}

/// See [`RobustConsensus::spare`].
#[derive(Default)]
struct Spare {
    inputs: Vec<DVector<f64>>,
    states: Vec<DVector<f64>>,
}

/// How many steps each way of solving (4.16) answered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolvePaths {
    /// `c = 0`: the law alone is feasible.
    pub law: u64,
    /// The cone-free relaxation's optimum, which lay in the cones.
    pub relaxation: u64,
    /// Infeasible, proven without a solver: the terminal set out of reach within the bound.
    pub infeasible: u64,
    /// The condensed problem's dense interior-point method, solved to its tolerances.
    pub condensed: u64,
    /// The programs those steps solved by the interior-point method (none when the terminal
    /// multiplier's search decides, one when the cones first included do).
    pub condensed_programs: u64,
    /// Of the condensed steps, those the terminal multiplier's search answered alone.
    pub condensed_by_multiplier: u64,
    /// Of the condensed steps, those the search over several cones' multipliers answered
    /// (after the terminal one's).
    pub condensed_by_multipliers: u64,
    /// Clarabel, whatever its status.
    pub solver: u64,
}

#[derive(Debug, Clone)]
struct Model {
    dims: Dims,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    gain_k: DMatrix<f64>,
    cost_weight_p: DMatrix<f64>,
    /// `L^T` with `S = L L^T`.
    s_factor_t: DMatrix<f64>,
    horizon: usize,
    tube_radius: f64,
    epsilon_squared: f64,
    u_max: f64,
    fleet_size: usize,
    broadcast_extension: usize,
}

impl Model {
    /// States in a broadcast: `x(0..=N)` plus the extension.
    fn broadcast_len(&self) -> usize {
        self.horizon + 1 + self.broadcast_extension
    }
}

/// How the controller solves (4.16); [`Default`] is what the agent runs.
#[derive(Debug, Clone)]
pub struct SolveOptions {
    /// Clarabel's settings (presolve and zero dropping are switched off whatever they say, so
    /// that the solver accepts data updates). Default: Clarabel's defaults, tolerances 1e-8.
    pub settings: DefaultSettings<f64>,
    /// Skip the solver when `c = 0` is feasible, which makes it the optimum
    /// (`controller::law_feasible`). Off only to check or benchmark the shortcut against the
    /// solver.
    pub law_shortcut: bool,
    /// When the law breaks only the input bound, try the cone-free relaxation before the
    /// solver (`controller::input_relaxation`); needs `law_shortcut`. Off only to check or
    /// benchmark it against the solver.
    pub input_relaxation: bool,
    /// Before the solver, try to prove the terminal set out of reach within the input bound
    /// (`controller::terminal_reach`); needs `law_shortcut`. Off only to check or benchmark it.
    pub terminal_reach: bool,
    /// Before Clarabel, solve the condensed problem with the dense interior-point method
    /// (`controller::condensed_cones`); needs `law_shortcut`. Off only to check or benchmark it.
    pub condensed: bool,
    /// Solve the condensed problem over the bounds and the terminal cone first, adding the
    /// cones its optimum misses (`controller::condensed_cones`); else over every cone at once.
    /// Off only to check or benchmark it.
    pub cone_generation: bool,
    /// With `cone_generation`: the condensed problem over the bounds and the terminal cone by
    /// the search for that cone's multiplier (`controller::terminal_multiplier`) instead of the
    /// interior-point method. Off only to check or benchmark it.
    pub terminal_multiplier: bool,
    /// With `terminal_multiplier`: when that search's answer misses tube cones, search for the
    /// multipliers of the terminal cone and those cones before the interior-point programs
    /// (`controller::condensed_cones`). Off only to check or benchmark it.
    pub cone_multipliers: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            settings: DefaultSettings::default(),
            law_shortcut: true,
            input_relaxation: true,
            terminal_reach: true,
            condensed: true,
            cone_generation: true,
            terminal_multiplier: true,
            cone_multipliers: true,
        }
    }
}

/// Preallocated per-step buffers.
#[derive(Debug, Clone)]
struct Workspace {
    /// One neighbour's assumed trajectory.
    assumed: Vec<DVector<f64>>,
    /// `s(k)`, one entry per broadcast state.
    neighbour_sum: Vec<DVector<f64>>,
    tube_centre: Vec<DVector<f64>>,
    terminal_centre: DVector<f64>,
    terminal_radius: f64,
    /// The `c` sequence being rolled out.
    plan_c: Vec<DVector<f64>>,
    states: Vec<DVector<f64>>,
    inputs: Vec<DVector<f64>>,
    /// The predesigned law's inputs over the horizon (`c = 0`), and its states `x(0..=N)`.
    law_inputs: Vec<DVector<f64>>,
    law_states: Vec<DVector<f64>>,
    scratch_n: DVector<f64>,
    scratch_m: DVector<f64>,
    /// `L^T x_law(N) - centre`: where the law alone ends, relative to the terminal set.
    terminal_offset: DVector<f64>,
    /// Whether the input relaxation's box QP solved at this step: the condensed problem's
    /// searches then start from its minimiser, their first box QP's.
    relaxed: bool,
}

/// What the controller remembers between steps (its last plan and solution): taken with
/// [`RobustConsensus::memory`] and put back with [`RobustConsensus::restore_memory`] to replay a
/// step from the same state (benchmarks, solver comparisons).
#[derive(Debug, Clone)]
pub struct PlanMemory(Memory);

/// What the controller remembers between steps.
#[derive(Debug, Clone)]
struct Memory {
    /// Tick and states `x(0..=N)` of the last applied plan (next tube centre).
    plan_tick: Option<u64>,
    plan: Vec<DVector<f64>>,
    /// Tick and `c*` of the last usable solution (source of the shifted candidate (4.19)).
    solution_tick: Option<u64>,
    solution_c: Vec<DVector<f64>>,
}

impl std::fmt::Debug for RobustConsensus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobustConsensus")
            .field("model", &self.model)
            .field("layout", &self.layout)
            .field("weight_sum", &self.law.weight_sum())
            .finish_non_exhaustive()
    }
}

impl RobustConsensus {
    /// The controller as the agent runs it ([`SolveOptions::default`]).
    pub fn new(params: &RobustConsensusParams) -> Result<Self, ControllerError> {
        Self::with_options(params, SolveOptions::default())
    }

    /// The controller with other solve options (tests and benchmarks).
    pub fn with_options(
        params: &RobustConsensusParams,
        options: SolveOptions,
    ) -> Result<Self, ControllerError> {
        let model = validate(params)?;
        let layout = QpLayout::new(model.dims, model.horizon);
        let constraint_model = ConstraintModel {
            a: &model.a,
            b: &model.b,
            gain_k: &model.gain_k,
            s_factor_t: &model.s_factor_t,
        };
        let (constraint_matrix, constraint_values) = layout.constraint_matrix(&constraint_model);
        let objective = layout.objective_matrix(&model.cost_weight_p);
        let solver = build_solver(
            &layout,
            &objective,
            &constraint_matrix,
            options.settings.clone(),
        )?;
        let law = PredesignedLaw::new(&model.a, &model.b, &model.gain_k, NOMINAL_WEIGHT_SUM);
        let relaxation = InputRelaxation::new(&relaxation_model(&model, &law));
        let condensed = CondensedCones::new(&condensed_model(&model, &relaxation));
        let terminal_reach =
            TerminalReach::new(&model.a, &model.b, &model.s_factor_t, model.horizon);
        Ok(Self {
            constraint_nzval: constraint_matrix.nzval.clone(),
            constraint_matrix,
            objective,
            b: vec![0.0; layout.num_constraints()],
            work: Workspace::new(&model),
            memory: Memory::new(&model),
            spare: Spare::default(),
            model,
            layout,
            solver,
            constraint_values,
            law,
            relaxation,
            condensed,
            terminal_reach,
            options,
            paths: SolvePaths::default(),
        })
    }

    /// Points the solver's constraint matrix and the law at the weight sum `w` (first step, or
    /// a change of neighbour weights; never with the fixed graphs of Chapter 4 after tick 0).
    fn retarget_weight_sum(&mut self, weight_sum: f64) -> Result<(), ControllerError> {
        if weight_sum == self.law.weight_sum() {
            return Ok(());
        }
        self.constraint_values
            .evaluate_into(weight_sum, &mut self.constraint_nzval);
        self.solver
            .update_A(&self.constraint_nzval)
            .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        self.law.set_weight_sum(&self.model.a, weight_sum);
        self.relaxation = InputRelaxation::new(&relaxation_model(&self.model, &self.law));
        self.condensed = CondensedCones::new(&condensed_model(&self.model, &self.relaxation));
        Ok(())
    }

    /// Everything a step does before it solves: checks, neighbour sums (4.7), own tube centre,
    /// terminal ball. The conic program's `b` is only written when Clarabel is called
    /// ([`Self::fill_b`]): most steps never need it.
    fn prepare(&mut self, ctx: &StepContext<'_>) -> Result<(), ControllerError> {
        let n = self.model.dims.n;
        linalg::check_vector("measured state", ctx.state, n)?;
        let weight_sum = linalg::validate_neighbours(ctx.neighbours, n)?;
        self.retarget_weight_sum(weight_sum)?;
        let work = &mut self.work;
        weighted_neighbour_sum_into(
            ctx.neighbours,
            ctx.tick,
            &self.model.a,
            &mut work.assumed,
            &mut work.neighbour_sum,
        )?;
        let plan = self
            .memory
            .plan_tick
            .map(|t| (t, self.memory.plan.as_slice()));
        own_tube_centre_into(
            plan,
            ctx.tick,
            ctx.state,
            &self.model.a,
            &self.law,
            &work.neighbour_sum,
            &mut work.tube_centre,
        );
        work.terminal_radius = terminal_ball(
            &self.model.s_factor_t,
            &work.neighbour_sum[self.model.horizon],
            self.law.weight_sum(),
            self.model.epsilon_squared,
            self.model.fleet_size,
            &mut work.terminal_centre,
        );
        Ok(())
    }

    /// The conic program this controller would solve at `ctx` (problem (4.16), Clarabel's
    /// form), without solving it or changing what the controller remembers. For benchmarks and
    /// for comparing solvers on the same data.
    pub fn conic_program(
        &mut self,
        ctx: &StepContext<'_>,
    ) -> Result<ConicProgram, ControllerError> {
        self.prepare(ctx)?;
        self.fill_b(ctx.state)?;
        let mut constraints = self.constraint_matrix.clone();
        constraints.nzval.copy_from_slice(&self.constraint_nzval);
        Ok(ConicProgram {
            objective: self.objective.clone(),
            linear_cost: vec![0.0; self.layout.num_variables()],
            constraints,
            b: self.b.clone(),
            cones: self.layout.cones(),
        })
    }

    /// Writes `b` for this step (after [`Self::prepare`]).
    fn fill_b(&mut self, state: &DVector<f64>) -> Result<(), ControllerError> {
        let (model, work) = (&self.model, &mut self.work);
        let data = StepData {
            x0: state,
            neighbour_sum: &work.neighbour_sum,
            tube_centre: &work.tube_centre,
            law: &self.law,
            gain_k: &model.gain_k,
            u_max: model.u_max,
            tube_radius: model.tube_radius,
            terminal_radius: work.terminal_radius,
            terminal_centre: &work.terminal_centre,
        };
        self.layout
            .fill_b(&data, &mut work.scratch_n, &mut work.scratch_m, &mut self.b);
        linalg::check_finite("conic program data b", &self.b)
    }

    /// Puts the `c` sequence to roll out into `work.plan_c` and says which fallback, if any.
    fn choose_plan(&mut self, tick: u64, status: SolveStatus) -> Option<Fallback> {
        let work = &mut self.work;
        if status.is_usable() {
            for (kept, new) in self.memory.solution_c.iter_mut().zip(&work.plan_c) {
                kept.copy_from(new);
            }
            self.memory.solution_tick = Some(tick);
            return None;
        }
        match self.memory.solution_tick {
            Some(solution_tick) => {
                // (4.19): drop the elements already consumed since t'', append zeros.
                let shift =
                    usize::try_from(tick.saturating_sub(solution_tick)).unwrap_or(usize::MAX);
                for (k, slot) in work.plan_c.iter_mut().enumerate() {
                    match self.memory.solution_c.get(k.saturating_add(shift)) {
                        Some(kept) => slot.copy_from(kept),
                        None => slot.fill(0.0),
                    }
                }
                Some(Fallback::ShiftedCandidate)
            }
            None => {
                work.plan_c.iter_mut().for_each(|c| c.fill(0.0));
                Some(Fallback::PredesignedSaturated)
            }
        }
    }

    /// Simulates `work.plan_c` through the protocol from `state` (inputs clamped to `u_max`),
    /// extends the trajectory with the predesigned law, and returns the cost (4.15) of the
    /// effective `c = u - K (w x - s)`.
    fn roll_out(&mut self, state: &DVector<f64>) -> f64 {
        let (model, work) = (&self.model, &mut self.work);
        let w = self.law.weight_sum();
        work.states[0].copy_from(state);
        let mut cost = 0.0;
        for k in 0..model.horizon {
            let (done, todo) = work.states.split_at_mut(k + 1);
            let (x, next) = (&done[k], &mut todo[0]);
            let u = &mut work.inputs[k];
            u.copy_from(&work.plan_c[k]);
            u.gemv(w, &model.gain_k, x, 1.0);
            u.gemv(-1.0, &model.gain_k, &work.neighbour_sum[k], 1.0);
            work.scratch_m.copy_from(u);
            linalg::saturate(u, model.u_max);
            // effective c = c + (sat(u) - u)
            work.scratch_m.axpy(1.0, u, -1.0);
            work.scratch_m.axpy(1.0, &work.plan_c[k], 1.0);
            cost += linalg::quadratic_form(&model.cost_weight_p, &work.scratch_m);
            next.gemv(1.0, &model.a, x, 0.0);
            next.gemv(1.0, &model.b, u, 1.0);
        }
        self.law
            .extend(&mut work.states, model.horizon + 1, &work.neighbour_sum);
        cost
    }

    /// A copy of what the controller remembers between steps.
    pub fn memory(&self) -> PlanMemory {
        PlanMemory(self.memory.clone())
    }

    /// Puts back what [`Self::memory`] took: the next step is computed as it was then. No
    /// allocation.
    pub fn restore_memory(&mut self, memory: &PlanMemory) {
        let (kept, saved) = (&mut self.memory, &memory.0);
        for (k, s) in kept.plan.iter_mut().zip(&saved.plan) {
            k.copy_from(s);
        }
        for (k, s) in kept.solution_c.iter_mut().zip(&saved.solution_c) {
            k.copy_from(s);
        }
        (kept.plan_tick, kept.solution_tick) = (saved.plan_tick, saved.solution_tick);
    }

    /// How many steps each way of solving answered, since the controller was built.
    pub fn solve_paths(&self) -> SolvePaths {
        self.paths
    }

    fn remember_plan(&mut self, tick: u64) {
        for (kept, state) in self.memory.plan.iter_mut().zip(&self.work.states) {
            kept.copy_from(state);
        }
        self.memory.plan_tick = Some(tick);
    }
}

impl Controller for RobustConsensus {
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        let mut states = vec![DVector::zeros(initial_state.len()); self.model.broadcast_len()];
        free_response_into(&self.model.a, initial_state, &mut states);
        states
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        self.prepare(ctx)?;
        let status = self.solve(ctx.state, ctx.deadline)?;
        // Only the deadline gives `MaxTime` (Clarabel's time limit is infinite without one).
        let budget_missed = status == SolveStatus::MaxTime;
        let fallback = self.choose_plan(ctx.tick, status);
        let cost = self.roll_out(ctx.state);
        linalg::check_finite_all("planned inputs", &self.work.inputs)?;
        linalg::check_finite_all("broadcast trajectory", &self.work.states)?;
        self.remember_plan(ctx.tick);
        let mut inputs = std::mem::take(&mut self.spare.inputs);
        refill(&mut inputs, self.work.inputs.iter().map(|u| u.as_slice()));
        let mut broadcast = std::mem::take(&mut self.spare.states);
        refill(
            &mut broadcast,
            self.work.states.iter().map(|x| x.as_slice()),
        );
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
        "robust_consensus"
    }

    fn recycle(&mut self, outcome: StepOutcome) {
        self.spare = Spare {
            inputs: outcome.inputs,
            states: outcome.broadcast,
        };
    }
}

impl Workspace {
    fn new(model: &Model) -> Self {
        let Dims { n, m } = model.dims;
        let states = |len: usize| vec![DVector::zeros(n); len];
        Self {
            assumed: states(model.broadcast_len()),
            neighbour_sum: states(model.broadcast_len()),
            tube_centre: states(model.horizon + 1),
            terminal_centre: DVector::zeros(n),
            terminal_radius: 0.0,
            plan_c: vec![DVector::zeros(m); model.horizon],
            states: states(model.broadcast_len()),
            inputs: vec![DVector::zeros(m); model.horizon],
            law_inputs: vec![DVector::zeros(m); model.horizon],
            law_states: states(model.horizon + 1),
            scratch_n: DVector::zeros(n),
            scratch_m: DVector::zeros(m),
            terminal_offset: DVector::zeros(n),
            relaxed: false,
        }
    }
}

impl Memory {
    fn new(model: &Model) -> Self {
        let Dims { n, m } = model.dims;
        Self {
            plan_tick: None,
            plan: vec![DVector::zeros(n); model.horizon + 1],
            solution_tick: None,
            solution_c: vec![DVector::zeros(m); model.horizon],
        }
    }
}
