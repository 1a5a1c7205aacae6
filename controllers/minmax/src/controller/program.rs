//! The convex subproblem of the sequential convex programme: problem (3.4) with the model and
//! the policy linearised around a plan's exact rollouts, in epigraph form, as a Clarabel
//! second-order cone program over some of the scenarios (which ones is data; the scenario
//! generation in `scenarios.rs` decides), built once per agent for each scenario count.
//!
//! Variables: open-loop inputs `u_ol(s)`, policy coefficients `[a_s, b_s, c_s]` (`s >= 1`), and
//! per scenario slot `sigma` the states `x_sigma(1..=N)` and inputs `u_sigma(0..N)`; the epigraph
//! variable `gamma`. One layout serves every triggering interval `H`: stage `s` is tied to the
//! open-loop input (`u_sigma(s) = u_ol(s)`) or to the linearised policy by the VALUES of the
//! same rows, so changing `H` is a data update, never a rebuild (presolve and zero dropping are
//! off; every entry that can ever be non-zero is in the pattern).
//!
//! Rows, in order: dynamics and input links (zero cone); input, position and trust-region
//! bounds (non-negative cone); per scenario the cost epigraph `J_sigma <= gamma` as
//! `||(2 y_sigma, gamma - 1)|| <= gamma + 1` with `J_sigma = ||y_sigma||^2`; per scenario the
//! terminal set `||x_sigma(N)||_P <= rho`; per scenario and stage `1..=N` the consistency
//! constraint (3.4d) `||x_sigma(s) - x_b(s)|| <= Delta`. A [`ScenarioRows::Core`] program
//! leaves out the input and position bounds and the consistency constraint.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};

use super::cost_square::{cost_constant, neighbour_mean, upper_factor, StageCostSquare};
use super::linearised::{LinearPolicy, LinearStep};
use super::plan::{scenario_disturbance, Context, Evaluation, Plan, Stage, State};
use kind::controller::{ControllerError, SolveStatus};
use numerics::sparse::Triplets;
use numerics::status;

/// Consistency bound written when the constraint is off (`t_0`): far outside any state the
/// position and terminal constraints allow, so the cone never binds.
pub const CONSISTENCY_OFF: f64 = 1e3;
/// Keeps the variables that a given `H` leaves out of every constraint (open-loop inputs past
/// `H`, policy coefficients before it) at a defined value.
const REGULARISATION: f64 = 1e-6;

/// Trust-region half-widths on the decision variables, around the linearisation plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrustRegion {
    pub input: f64,
    pub policy: [f64; 3],
}

impl TrustRegion {
    pub fn scaled(self, factor: f64) -> Self {
        Self {
            input: self.input * factor,
            policy: self.policy.map(|r| r * factor),
        }
    }
}

/// Column indices. Scenario blocks are numbered by slot: the program hosts `scenarios` of the
/// disturbance scenarios, which ones is data (the assembly's scenario list).
#[derive(Debug, Clone, Copy)]
struct Columns {
    horizon: usize,
    scenarios: usize,
}

impl Columns {
    fn open_loop(self, stage: usize) -> usize {
        stage
    }
    /// `k` = 0, 1, 2 for `a`, `b`, `c`; `stage >= 1`.
    fn policy(self, stage: usize, k: usize) -> usize {
        self.horizon + 3 * (stage - 1) + k
    }
    fn scenario_base(self, slot: usize) -> usize {
        self.horizon + 3 * (self.horizon - 1) + slot * 3 * self.horizon
    }
    /// `stage` in `1..=N`.
    fn state(self, slot: usize, stage: usize, i: usize) -> usize {
        self.scenario_base(slot) + 2 * (stage - 1) + i
    }
    fn input(self, slot: usize, stage: usize) -> usize {
        self.scenario_base(slot) + 2 * self.horizon + stage
    }
    fn gamma(self) -> usize {
        self.scenario_base(self.scenarios)
    }
    fn count(self) -> usize {
        self.gamma() + 1
    }
}

/// Where the assembly writes A's entries: collecting the pattern, or updating values.
trait Sink {
    fn entry(&mut self, row: usize, col: usize, value: f64);
}

struct PatternSink {
    triplets: Triplets,
}

impl Sink for PatternSink {
    fn entry(&mut self, row: usize, col: usize, value: f64) {
        self.triplets.push(row, col, value);
    }
}

/// Writes the k-th emitted entry into its CSC slot.
struct ValueSink<'a> {
    slots: &'a [usize],
    nzval: &'a mut [f64],
    next: usize,
}

impl Sink for ValueSink<'_> {
    fn entry(&mut self, _row: usize, _col: usize, value: f64) {
        self.nzval[self.slots[self.next]] = value;
        self.next += 1;
    }
}

/// The data one subproblem is assembled from.
#[derive(Debug, Clone, Copy)]
pub struct Linearisation<'a> {
    pub plan: &'a Plan,
    pub evaluation: &'a Evaluation,
    pub ctx: &'a Context,
    pub trust: TrustRegion,
}

/// Which of each scenario's rows a program has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioRows {
    /// Dynamics, input links, cost epigraph and terminal set.
    Core,
    /// Also the input and position bounds and the consistency constraint (3.4d).
    All,
}

/// Row-wise assembly of `A` (through a sink) and `b`, in a fixed order independent of the
/// values, so the same traversal both builds the pattern and updates it.
struct Assembly<'s, S: Sink> {
    stage: &'s Stage,
    /// The scenario in each slot.
    scenarios: &'s [usize],
    rows: ScenarioRows,
    cols: Columns,
    sink: &'s mut S,
    b: &'s mut Vec<f64>,
    row: usize,
}

impl<S: Sink> Assembly<'_, S> {
    fn new_row(&mut self, rhs: f64) -> usize {
        self.b.push(rhs);
        self.row += 1;
        self.row - 1
    }
    fn put(&mut self, row: usize, col: usize, value: f64) {
        self.sink.entry(row, col, value);
    }

    fn all(&mut self, lin: &Linearisation<'_>) {
        let all = self.rows == ScenarioRows::All;
        self.dynamics(lin);
        self.input_links(lin);
        if all {
            self.bounds();
        }
        self.trust_region(lin);
        self.cost_cones(lin);
        self.terminal_cones();
        if all {
            self.consistency_cones(lin);
        }
    }

    /// `x(s+1) = f(xbar, ubar) + J (x - xbar) + g (u - ubar)`.
    fn dynamics(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        for (slot, &sigma) in self.scenarios.iter().enumerate() {
            let d = scenario_disturbance(sigma, self.stage.w_bound, self.stage.v_bound);
            let rollout = &lin.evaluation.rollouts[sigma];
            for s in 0..n {
                let (xbar, ubar) = (rollout.states[s], rollout.inputs[s]);
                let step = LinearStep::at(self.stage, xbar, ubar, d);
                for (i, jac) in step.jacobian.iter().enumerate() {
                    // At s = 0 x is the measured state, a constant: J x0 moves to the
                    // right-hand side.
                    let rhs = if s == 0 {
                        step.offset[i] + jac[0] * xbar[0] + jac[1] * xbar[1]
                    } else {
                        step.offset[i]
                    };
                    let row = self.new_row(rhs);
                    self.put(row, self.cols.state(slot, s + 1, i), 1.0);
                    if s > 0 {
                        self.put(row, self.cols.state(slot, s, 0), -jac[0]);
                        self.put(row, self.cols.state(slot, s, 1), -jac[1]);
                    }
                    self.put(row, self.cols.input(slot, s), -step.input_gain[i]);
                }
            }
        }
    }

    /// `u_sigma(s) = u_ol(s)` for `s < H`, the policy linearised around the plan otherwise
    /// ([`LinearPolicy`]).
    fn input_links(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        for (slot, &sigma) in self.scenarios.iter().enumerate() {
            let rollout = &lin.evaluation.rollouts[sigma];
            for s in 0..n {
                let open = s < lin.plan.interval;
                let policy =
                    LinearPolicy::at(self.stage.gain, rollout.states[s], lin.plan.policy[s]);
                let row = self.new_row(if open { 0.0 } else { policy.offset });
                self.put(row, self.cols.input(slot, s), 1.0);
                self.put(row, self.cols.open_loop(s), if open { -1.0 } else { 0.0 });
                if s > 0 {
                    let on = if open { 0.0 } else { 1.0 };
                    self.put(row, self.cols.policy(s, 0), -policy.kappa * on);
                    self.put(row, self.cols.policy(s, 1), -policy.square * on);
                    self.put(row, self.cols.policy(s, 2), -on);
                    for i in 0..2 {
                        self.put(row, self.cols.state(slot, s, i), -policy.slope[i] * on);
                    }
                }
            }
        }
    }

    /// `|u_sigma(s)| <= u_max`, `|x_sigma(s)_1| <= position_max` for `s >= 1`.
    fn bounds(&mut self) {
        let n = self.stage.horizon;
        for slot in 0..self.cols.scenarios {
            for s in 0..n {
                for sign in [1.0, -1.0] {
                    let row = self.new_row(self.stage.u_max);
                    self.put(row, self.cols.input(slot, s), sign);
                }
            }
            for s in 1..=n {
                for sign in [1.0, -1.0] {
                    let row = self.new_row(self.stage.position_max);
                    self.put(row, self.cols.state(slot, s, 0), sign);
                }
            }
        }
    }

    fn trust_region(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        for s in 0..n {
            let centre = lin.plan.open_loop[s];
            self.box_rows(self.cols.open_loop(s), centre, lin.trust.input);
        }
        for s in 1..n {
            for k in 0..3 {
                let centre = lin.plan.policy[s][k];
                self.box_rows(self.cols.policy(s, k), centre, lin.trust.policy[k]);
            }
        }
    }

    fn box_rows(&mut self, col: usize, centre: f64, radius: f64) {
        let row = self.new_row(centre + radius);
        self.put(row, col, 1.0);
        let row = self.new_row(radius - centre);
        self.put(row, col, -1.0);
    }

    /// Rows of `s = b - A z = (gamma + 1, gamma - 1, 2 y)`, `y` the square roots of the cost
    /// terms: per stage `sqrt(w) L' (x - m_s)` for the state and coupling terms together (see
    /// [`StageCostSquare`]), `sqrt(w R) u`, then `Lp' x(N)`. What that square leaves out is a
    /// constant, the same in every scenario, that [`cost_constant`] adds back to the prediction.
    fn cost_cones(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        let square = StageCostSquare::of(self.stage, lin.ctx.neighbours.len());
        let terminal = upper_factor(&self.stage.terminal_weight);
        for slot in 0..self.cols.scenarios {
            let row = self.new_row(1.0);
            self.put(row, self.cols.gamma(), -1.0);
            let row = self.new_row(-1.0);
            self.put(row, self.cols.gamma(), -1.0);
            for s in 0..n {
                let w = self.stage.stage_weight(s, lin.plan.interval);
                let centre = square.centre(neighbour_mean(&lin.ctx.neighbours, s));
                self.factor_rows(slot, s, &square.factor_t, w.sqrt(), lin.ctx.x0, centre);
                let row = self.new_row(0.0);
                self.put(
                    row,
                    self.cols.input(slot, s),
                    -2.0 * (w * self.stage.input_weight).sqrt(),
                );
            }
            self.factor_rows(slot, n, &terminal, 1.0, lin.ctx.x0, [0.0; 2]);
        }
    }

    /// Two rows `2 scale L' (x_sigma(s) - offset)`; at `s = 0` the state is the constant `x0`.
    fn factor_rows(
        &mut self,
        slot: usize,
        s: usize,
        factor_t: &[[f64; 2]; 2],
        scale: f64,
        x0: State,
        offset: State,
    ) {
        for l in factor_t {
            let shifted = if s == 0 {
                [x0[0] - offset[0], x0[1] - offset[1]]
            } else {
                offset
            };
            let value = 2.0 * scale * (l[0] * shifted[0] + l[1] * shifted[1]);
            let row = self.new_row(if s == 0 { value } else { -value });
            if s > 0 {
                self.put(row, self.cols.state(slot, s, 0), -2.0 * scale * l[0]);
                self.put(row, self.cols.state(slot, s, 1), -2.0 * scale * l[1]);
            }
        }
    }

    fn terminal_cones(&mut self) {
        let n = self.stage.horizon;
        let lp = upper_factor(&self.stage.terminal_weight);
        for slot in 0..self.cols.scenarios {
            self.new_row(self.stage.terminal_level);
            for l in lp {
                let row = self.new_row(0.0);
                self.put(row, self.cols.state(slot, n, 0), -l[0]);
                self.put(row, self.cols.state(slot, n, 1), -l[1]);
            }
        }
    }

    fn consistency_cones(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        for slot in 0..self.cols.scenarios {
            for s in 1..=n {
                let (bound, reference) = match &lin.ctx.consistency_reference {
                    Some(reference) => (lin.ctx.consistency_bound, reference[s]),
                    None => (CONSISTENCY_OFF, [0.0; 2]),
                };
                self.new_row(bound);
                for (i, target) in reference.iter().enumerate() {
                    let row = self.new_row(-target);
                    self.put(row, self.cols.state(slot, s, i), -1.0);
                }
            }
        }
    }
}

/// The subproblem's Clarabel solver and the buffers its data is updated through.
pub struct Program {
    cols: Columns,
    rows: ScenarioRows,
    solver: DefaultSolver<f64>,
    /// CSC slot of the k-th entry the assembly emits.
    slots: Vec<usize>,
    nzval: Vec<f64>,
    b: Vec<f64>,
    /// [`cost_constant`] of the last subproblem.
    cost_constant: f64,
}

impl std::fmt::Debug for Program {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Program")
            .field("variables", &self.cols.count())
            .field("rows", &self.b.len())
            .finish_non_exhaustive()
    }
}

impl Program {
    /// Builds the solver once, for `scenarios` scenario slots with `rows`, around `lin` (any
    /// plan of the right horizon will do).
    pub fn new(
        stage: &Stage,
        lin: &Linearisation<'_>,
        scenarios: usize,
        rows: ScenarioRows,
    ) -> Result<Self, ControllerError> {
        let cols = Columns {
            horizon: stage.horizon,
            scenarios,
        };
        let mut pattern = PatternSink {
            triplets: Triplets::default(),
        };
        let mut b = Vec::new();
        let slots: Vec<usize> = (0..scenarios).collect();
        Assembly {
            stage,
            scenarios: &slots,
            rows,
            cols,
            sink: &mut pattern,
            b: &mut b,
            row: 0,
        }
        .all(lin);
        let (a, slots) = pattern.triplets.into_csc_with_slots(b.len(), cols.count());
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            // One decade looser than Clarabel's default: the SCP's own acceptance test decides
            // on plans, and Table 3.1's figures do not move in the fifth digit (measured).
            tol_gap_abs: 1e-7,
            tol_gap_rel: 1e-7,
            tol_feas: 1e-7,
            // Refinement to 1e-13 spends a quarter of the time in triangular solves (perf);
            // 1e-9 keeps the KKT residual far below the tolerances above.
            iterative_refinement_reltol: 1e-9,
            iterative_refinement_abstol: 1e-9,
            ..DefaultSettings::default()
        };
        let mut q = vec![0.0; cols.count()];
        q[cols.gamma()] = 1.0;
        let solver = DefaultSolver::new(
            &regularisation(cols),
            &q,
            &a,
            &b,
            &cones(stage.horizon, scenarios, rows),
            settings,
        )
        .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(ControllerError::SolverSetup(
                "solver does not accept data updates".into(),
            ));
        }
        Ok(Self {
            cols,
            rows,
            solver,
            slots,
            nzval: a.nzval,
            b,
            cost_constant: 0.0,
        })
    }

    /// Re-assembles around `lin` with `scenarios` in its slots, solves, and writes the proposed
    /// plan into `out`.
    pub fn solve(
        &mut self,
        stage: &Stage,
        lin: &Linearisation<'_>,
        scenarios: &[usize],
        out: &mut Plan,
    ) -> Result<SolveStatus, ControllerError> {
        debug_assert_eq!(scenarios.len(), self.cols.scenarios);
        self.b.clear();
        let mut values = ValueSink {
            slots: &self.slots,
            nzval: &mut self.nzval,
            next: 0,
        };
        Assembly {
            stage,
            scenarios,
            rows: self.rows,
            cols: self.cols,
            sink: &mut values,
            b: &mut self.b,
            row: 0,
        }
        .all(lin);
        self.solver
            .update_A(&self.nzval)
            .and_then(|()| self.solver.update_b(&self.b))
            .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        self.cost_constant = cost_constant(stage, &lin.ctx.neighbours, lin.plan.interval);
        numerics::time_limit::set(
            &mut self.solver,
            kind::controller::remaining(lin.ctx.deadline),
        )
        .map_err(ControllerError::SolverSetup)?;
        self.solver.solve();
        let status = status::from_clarabel(self.solver.solution.status);
        let z = &self.solver.solution.x;
        if !status.is_usable() || z.iter().any(|v| !v.is_finite()) {
            return Ok(if status.is_usable() {
                SolveStatus::NumericalError
            } else {
                status
            });
        }
        out.interval = lin.plan.interval;
        for s in 0..stage.horizon {
            out.open_loop[s] = z[self.cols.open_loop(s)];
            if s > 0 {
                out.policy[s] = [0, 1, 2].map(|k| z[self.cols.policy(s, k)]);
            }
        }
        Ok(status)
    }
}

impl Program {
    /// The linearised model's prediction of the last proposed plan's worst-case cost: `gamma`
    /// and the constant the cost rows leave out.
    pub fn predicted_cost(&self) -> f64 {
        self.gamma() + self.cost_constant
    }

    /// The last solution's epigraph variable: the largest of the cost rows' squares.
    pub fn gamma(&self) -> f64 {
        self.solver.solution.x[self.cols.gamma()]
    }
}

fn regularisation(cols: Columns) -> CscMatrix<f64> {
    let n = cols.count();
    let mut diag = Triplets::default();
    (0..cols.gamma()).for_each(|c| diag.push(c, c, REGULARISATION));
    diag.into_csc_with_slots(n, n).0
}

fn cones(horizon: usize, scenarios: usize, rows: ScenarioRows) -> Vec<SupportedConeT<f64>> {
    use SupportedConeT::{NonnegativeConeT, SecondOrderConeT, ZeroConeT};
    let per = scenarios * horizon;
    let trust = 2 * (horizon + 3 * (horizon - 1));
    let bounds = match rows {
        ScenarioRows::Core => 0,
        ScenarioRows::All => 2 * per + 2 * per,
    };
    let mut cones = vec![ZeroConeT(2 * per + per), NonnegativeConeT(bounds + trust)];
    cones.extend((0..scenarios).map(|_| SecondOrderConeT(2 + 3 * horizon + 2)));
    cones.extend((0..scenarios).map(|_| SecondOrderConeT(3)));
    if rows == ScenarioRows::All {
        cones.extend((0..per).map(|_| SecondOrderConeT(3)));
    }
    cones
}
