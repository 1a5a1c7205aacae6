//! The convex subproblem of the sequential convex programme: problem (3.4) with the model and
//! the policy linearised around a plan's exact rollouts, in epigraph form, as one Clarabel
//! second-order cone program built once per agent.
//!
//! Variables: open-loop inputs `u_ol(s)`, policy coefficients `[a_s, b_s, c_s]` (`s >= 1`), and
//! per scenario `sigma` the states `x_sigma(1..=N)` and inputs `u_sigma(0..N)`; the epigraph
//! variable `gamma`. One layout serves every triggering interval `H`: stage `s` is tied to the
//! open-loop input (`u_sigma(s) = u_ol(s)`) or to the linearised policy by the VALUES of the
//! same rows, so changing `H` is a data update, never a rebuild (presolve and zero dropping are
//! off; every entry that can ever be non-zero is in the pattern).
//!
//! Rows, in order: dynamics and input links (zero cone); input, position and trust-region
//! bounds (non-negative cone); per scenario the cost epigraph `J_sigma <= gamma` as
//! `||(2 y_sigma, gamma - 1)|| <= gamma + 1` with `J_sigma = ||y_sigma||^2`; per scenario the
//! terminal set `||x_sigma(N)||_P <= rho`; per scenario and stage `1..=N` the consistency
//! constraint (3.4d) `||x_sigma(s) - x_b(s)|| <= Delta`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};

use super::plan::{scenario_disturbance, Context, Evaluation, Plan, Stage, State, SCENARIOS};
use crate::controller::{status, ControllerError, SolveStatus};

/// Consistency bound written when the constraint is off (`t_0`): far outside any state the
/// position and terminal constraints allow, so the cone never binds.
const CONSISTENCY_OFF: f64 = 1e3;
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

/// Column indices.
#[derive(Debug, Clone, Copy)]
struct Columns {
    horizon: usize,
}

impl Columns {
    fn open_loop(self, stage: usize) -> usize {
        stage
    }
    /// `k` = 0, 1, 2 for `a`, `b`, `c`; `stage >= 1`.
    fn policy(self, stage: usize, k: usize) -> usize {
        self.horizon + 3 * (stage - 1) + k
    }
    fn scenario_base(self, sigma: usize) -> usize {
        self.horizon + 3 * (self.horizon - 1) + sigma * 3 * self.horizon
    }
    /// `stage` in `1..=N`.
    fn state(self, sigma: usize, stage: usize, i: usize) -> usize {
        self.scenario_base(sigma) + 2 * (stage - 1) + i
    }
    fn input(self, sigma: usize, stage: usize) -> usize {
        self.scenario_base(sigma) + 2 * self.horizon + stage
    }
    fn gamma(self) -> usize {
        self.scenario_base(SCENARIOS)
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
    triplets: Vec<(usize, usize, f64)>,
}

impl Sink for PatternSink {
    fn entry(&mut self, row: usize, col: usize, value: f64) {
        self.triplets.push((row, col, value));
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

/// Row-wise assembly of `A` (through a sink) and `b`, in a fixed order independent of the
/// values, so the same traversal both builds the pattern and updates it.
struct Assembly<'s, S: Sink> {
    stage: &'s Stage,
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
        self.dynamics(lin);
        self.input_links(lin);
        self.bounds();
        self.trust_region(lin);
        self.cost_cones(lin);
        self.terminal_cones();
        self.consistency_cones(lin);
    }

    /// `x(s+1) = f(xbar, ubar) + J (x - xbar) + g (u - ubar)`.
    fn dynamics(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        for sigma in 0..SCENARIOS {
            let d = scenario_disturbance(sigma, self.stage.w_bound, self.stage.v_bound);
            let rollout = &lin.evaluation.rollouts[sigma];
            for s in 0..n {
                let (xbar, ubar) = (rollout.states[s], rollout.inputs[s]);
                let (jac, g) = self.stage.model.jacobians(xbar, d);
                let next = self.stage.model.step(xbar, ubar, d);
                for i in 0..2 {
                    // rhs = f(xbar, ubar) - J xbar - g ubar; at s = 0 x is the measured state,
                    // a constant, so J x0 stays on the right-hand side: rhs = f - g ubar.
                    let jx = jac[i][0] * xbar[0] + jac[i][1] * xbar[1];
                    let rhs = if s == 0 {
                        next[i] - g[i] * ubar
                    } else {
                        next[i] - jx - g[i] * ubar
                    };
                    let row = self.new_row(rhs);
                    self.put(row, self.cols.state(sigma, s + 1, i), 1.0);
                    if s > 0 {
                        self.put(row, self.cols.state(sigma, s, 0), -jac[i][0]);
                        self.put(row, self.cols.state(sigma, s, 1), -jac[i][1]);
                    }
                    self.put(row, self.cols.input(sigma, s), -g[i]);
                }
            }
        }
    }

    /// `u_sigma(s) = u_ol(s)` for `s < H`, the policy linearised around the plan otherwise:
    /// `u - (kappa xbar) a - ||xbar||^2 b - c - (abar kappa + 2 bbar xbar') x
    ///   = -abar kappa xbar - 2 bbar ||xbar||^2`.
    fn input_links(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        let gain = self.stage.gain;
        for sigma in 0..SCENARIOS {
            let rollout = &lin.evaluation.rollouts[sigma];
            for s in 0..n {
                let open = s < lin.plan.interval;
                let xbar = rollout.states[s];
                let [abar, bbar, _] = lin.plan.policy[s];
                let kx = gain[0] * xbar[0] + gain[1] * xbar[1];
                let sq = xbar[0] * xbar[0] + xbar[1] * xbar[1];
                let rhs = if open {
                    0.0
                } else {
                    -abar * kx - 2.0 * bbar * sq
                };
                let row = self.new_row(rhs);
                self.put(row, self.cols.input(sigma, s), 1.0);
                self.put(row, self.cols.open_loop(s), if open { -1.0 } else { 0.0 });
                if s > 0 {
                    let on = if open { 0.0 } else { 1.0 };
                    self.put(row, self.cols.policy(s, 0), -kx * on);
                    self.put(row, self.cols.policy(s, 1), -sq * on);
                    self.put(row, self.cols.policy(s, 2), -on);
                    for i in 0..2 {
                        let slope = abar * gain[i] + 2.0 * bbar * xbar[i];
                        self.put(row, self.cols.state(sigma, s, i), -slope * on);
                    }
                }
            }
        }
    }

    /// `|u_sigma(s)| <= u_max`, `|x_sigma(s)_1| <= position_max` for `s >= 1`.
    fn bounds(&mut self) {
        let n = self.stage.horizon;
        for sigma in 0..SCENARIOS {
            for s in 0..n {
                for sign in [1.0, -1.0] {
                    let row = self.new_row(self.stage.u_max);
                    self.put(row, self.cols.input(sigma, s), sign);
                }
            }
            for s in 1..=n {
                for sign in [1.0, -1.0] {
                    let row = self.new_row(self.stage.position_max);
                    self.put(row, self.cols.state(sigma, s, 0), sign);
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
        for sigma in 0..SCENARIOS {
            let row = self.new_row(1.0);
            self.put(row, self.cols.gamma(), -1.0);
            let row = self.new_row(-1.0);
            self.put(row, self.cols.gamma(), -1.0);
            for s in 0..n {
                let w = self.stage.stage_weight(s, lin.plan.interval);
                let centre = square.centre(neighbour_mean(&lin.ctx.neighbours, s));
                self.factor_rows(sigma, s, &square.factor_t, w.sqrt(), lin.ctx.x0, centre);
                let row = self.new_row(0.0);
                self.put(
                    row,
                    self.cols.input(sigma, s),
                    -2.0 * (w * self.stage.input_weight).sqrt(),
                );
            }
            self.factor_rows(sigma, n, &terminal, 1.0, lin.ctx.x0, [0.0; 2]);
        }
    }

    /// Two rows `2 scale L' (x_sigma(s) - offset)`; at `s = 0` the state is the constant `x0`.
    fn factor_rows(
        &mut self,
        sigma: usize,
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
                self.put(row, self.cols.state(sigma, s, 0), -2.0 * scale * l[0]);
                self.put(row, self.cols.state(sigma, s, 1), -2.0 * scale * l[1]);
            }
        }
    }

    fn terminal_cones(&mut self) {
        let n = self.stage.horizon;
        let lp = upper_factor(&self.stage.terminal_weight);
        for sigma in 0..SCENARIOS {
            self.new_row(self.stage.terminal_level);
            for l in lp {
                let row = self.new_row(0.0);
                self.put(row, self.cols.state(sigma, n, 0), -l[0]);
                self.put(row, self.cols.state(sigma, n, 1), -l[1]);
            }
        }
    }

    fn consistency_cones(&mut self, lin: &Linearisation<'_>) {
        let n = self.stage.horizon;
        for sigma in 0..SCENARIOS {
            for s in 1..=n {
                let (bound, reference) = match &lin.ctx.consistency_reference {
                    Some(reference) => (lin.ctx.consistency_bound, reference[s]),
                    None => (CONSISTENCY_OFF, [0.0; 2]),
                };
                self.new_row(bound);
                for (i, target) in reference.iter().enumerate() {
                    let row = self.new_row(-target);
                    self.put(row, self.cols.state(sigma, s, i), -1.0);
                }
            }
        }
    }
}

fn neighbour_mean(neighbours: &[Vec<State>], stage: usize) -> State {
    if neighbours.is_empty() {
        return [0.0; 2];
    }
    let count = neighbours.len() as f64;
    let sum = neighbours.iter().fold([0.0; 2], |acc, x| {
        [acc[0] + x[stage][0], acc[1] + x[stage][1]]
    });
    [sum[0] / count, sum[1] / count]
}

/// The state and coupling terms of one stage as one square: with `c` neighbours of mean `m`,
/// `x'Q x + sum_j (x - x_j)'Q_c (x - x_j) = (x - m_s)'M (x - m_s) + const`, where
/// `M = Q + c Q_c` and `m_s = M^-1 c Q_c m`. Two cost rows per stage instead of four.
#[derive(Debug, Clone, Copy)]
struct StageCostSquare {
    /// `M`.
    weight: [[f64; 2]; 2],
    /// `L'` with `M = L L'`.
    factor_t: [[f64; 2]; 2],
    /// `M^-1 c Q_c`: maps the neighbours' mean to the centre `m_s`.
    centring: [[f64; 2]; 2],
}

impl StageCostSquare {
    fn of(stage: &Stage, neighbour_count: usize) -> Self {
        let count = neighbour_count as f64;
        let (q, qc) = (stage.state_weight, stage.coupling_weight);
        let weight = [0, 1].map(|i| [0, 1].map(|j| q[i][j] + count * qc[i][j]));
        let det = weight[0][0] * weight[1][1] - weight[0][1] * weight[1][0];
        let inverse = [
            [weight[1][1] / det, -weight[0][1] / det],
            [-weight[1][0] / det, weight[0][0] / det],
        ];
        let centring = [0, 1]
            .map(|i| [0, 1].map(|j| count * (inverse[i][0] * qc[0][j] + inverse[i][1] * qc[1][j])));
        Self {
            weight,
            factor_t: upper_factor(&weight),
            centring,
        }
    }

    fn centre(&self, mean: State) -> State {
        let g = &self.centring;
        [
            g[0][0] * mean[0] + g[0][1] * mean[1],
            g[1][0] * mean[0] + g[1][1] * mean[1],
        ]
    }
}

/// What the subproblem's cost rows leave out of the exact cost (3.4a) of every scenario: per
/// stage, `w_s (sum_j x_j'Q_c x_j - m_s'M m_s)`, the exact cost at `x = 0` minus the square's.
fn cost_constant(stage: &Stage, lin: &Linearisation<'_>) -> f64 {
    let neighbours = &lin.ctx.neighbours;
    if neighbours.is_empty() {
        return 0.0;
    }
    let square = StageCostSquare::of(stage, neighbours.len());
    (0..stage.horizon)
        .map(|s| {
            let exact = stage.stage_cost([0.0; 2], 0.0, neighbours, s);
            let centre = square.centre(neighbour_mean(neighbours, s));
            stage.stage_weight(s, lin.plan.interval) * (exact - quad(&square.weight, centre))
        })
        .sum()
}

fn quad(m: &[[f64; 2]; 2], x: State) -> f64 {
    x[0] * (m[0][0] * x[0] + m[0][1] * x[1]) + x[1] * (m[1][0] * x[0] + m[1][1] * x[1])
}

/// `L'` (upper triangular) with `M = L L'`; `M` was checked positive definite on construction.
pub fn upper_factor(m: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let l00 = m[0][0].sqrt();
    let l10 = m[1][0] / l00;
    let l11 = (m[1][1] - l10 * l10).sqrt();
    [[l00, l10], [0.0, l11]]
}

/// The subproblem's Clarabel solver and the buffers its data is updated through.
pub struct Program {
    cols: Columns,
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
    /// Builds the solver once, around `lin` (any plan of the right horizon will do).
    pub fn new(stage: &Stage, lin: &Linearisation<'_>) -> Result<Self, ControllerError> {
        let cols = Columns {
            horizon: stage.horizon,
        };
        let mut pattern = PatternSink {
            triplets: Vec::new(),
        };
        let mut b = Vec::new();
        Assembly {
            stage,
            cols,
            sink: &mut pattern,
            b: &mut b,
            row: 0,
        }
        .all(lin);
        let (a, slots) = csc_with_slots(b.len(), cols.count(), &pattern.triplets);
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
            &cones(stage.horizon),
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
            solver,
            slots,
            nzval: a.nzval,
            b,
            cost_constant: 0.0,
        })
    }

    /// Re-assembles around `lin`, solves, and writes the proposed plan into `out`.
    pub fn solve(
        &mut self,
        stage: &Stage,
        lin: &Linearisation<'_>,
        out: &mut Plan,
    ) -> Result<SolveStatus, ControllerError> {
        self.b.clear();
        let mut values = ValueSink {
            slots: &self.slots,
            nzval: &mut self.nzval,
            next: 0,
        };
        Assembly {
            stage,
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
        self.cost_constant = cost_constant(stage, lin);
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
        self.solver.solution.x[self.cols.gamma()] + self.cost_constant
    }
}

fn regularisation(cols: Columns) -> CscMatrix<f64> {
    let n = cols.count();
    let diag: Vec<(usize, usize, f64)> =
        (0..cols.gamma()).map(|c| (c, c, REGULARISATION)).collect();
    csc_with_slots(n, n, &diag).0
}

fn cones(horizon: usize) -> Vec<SupportedConeT<f64>> {
    use SupportedConeT::{NonnegativeConeT, SecondOrderConeT, ZeroConeT};
    let per = SCENARIOS * horizon;
    let trust = 2 * (horizon + 3 * (horizon - 1));
    let mut cones = vec![
        ZeroConeT(2 * per + per),
        NonnegativeConeT(2 * per + 2 * per + trust),
    ];
    cones.extend((0..SCENARIOS).map(|_| SecondOrderConeT(2 + 3 * horizon + 2)));
    cones.extend((0..SCENARIOS).map(|_| SecondOrderConeT(3)));
    cones.extend((0..per).map(|_| SecondOrderConeT(3)));
    cones
}

/// CSC matrix of the triplets (no duplicates) and, per triplet, its slot in `nzval`.
fn csc_with_slots(
    rows: usize,
    cols: usize,
    triplets: &[(usize, usize, f64)],
) -> (CscMatrix<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..triplets.len()).collect();
    order.sort_by_key(|&k| (triplets[k].1, triplets[k].0));
    let mut slots = vec![0; triplets.len()];
    let mut colptr = vec![0; cols + 1];
    let mut rowval = Vec::with_capacity(triplets.len());
    let mut nzval = Vec::with_capacity(triplets.len());
    for (slot, &k) in order.iter().enumerate() {
        let (row, col, value) = triplets[k];
        slots[k] = slot;
        colptr[col + 1] += 1;
        rowval.push(row);
        nzval.push(value);
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(rows, cols, colptr, rowval, nzval), slots)
}

#[cfg(test)]
mod tests {
    use super::super::plan::tests::thesis_stage;
    use super::*;

    /// The square and its constant together are the exact stage cost, at any state.
    #[test]
    fn stage_cost_square_plus_constant_is_the_stage_cost() {
        let mut stage = thesis_stage();
        stage.coupling_weight = [[0.5, 0.1], [0.1, 0.3]];
        let neighbours = vec![
            vec![[0.4, -0.3]; 5],
            vec![[-1.2, 0.7]; 5],
            vec![[0.1, 2.0]; 5],
        ];
        let square = StageCostSquare::of(&stage, neighbours.len());
        let centre = square.centre(neighbour_mean(&neighbours, 2));
        let constant =
            stage.stage_cost([0.0; 2], 0.0, &neighbours, 2) - quad(&square.weight, centre);
        for x in [[0.0, 0.0], [1.5, -0.7], [-0.3, 0.9], [4.0, 3.0]] {
            let exact = stage.stage_cost(x, 0.0, &neighbours, 2);
            let l = square.factor_t;
            let y = [0, 1].map(|i| l[i][0] * (x[0] - centre[0]) + l[i][1] * (x[1] - centre[1]));
            let squared = y[0] * y[0] + y[1] * y[1];
            assert!(
                (squared + constant - exact).abs() < 1e-12,
                "{x:?}: {squared} + {constant} vs {exact}"
            );
        }
    }
}
