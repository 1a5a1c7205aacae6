//! One SCP subproblem of (6.11) as a Clarabel conic program
//! `min 1/2 x' P x + q' x  s.t.  A x + s = b, s in cones`, built once; each SCP iteration
//! only rewrites the linearised dynamics' values in `A`, and `b` and `q`.
//!
//! Decision vector, per member `p` (0 = own vessel, 1 = local copy of the predecessor):
//! `[u(0..N), z(1..=N)]`. Rows, in cone order:
//! 1. zero cone: linearised dynamics `z(j+1) - Jq z(j) - Ju u(j) = c(j)` per member (`2N` each);
//!    with a predecessor, (6.11h) `u_pred(0) = u^a_{i-1}(0)`;
//! 2. nonnegative: input bounds (6.11c)/(6.11i) (`2N` per member); safety (6.11k)
//!    `E (z(j) - z_pred(j)) <= d_x - d_hat_safe`, `j = 1..=N`;
//! 3. second-order cones: (6.11d) `||z(j) - z^a(j)|| <= delta_check`, `j = 1..N-1` (`j = 0` is
//!    data); terminal sets (6.11e) and (6.11j) `||z(N)|| <= epsilon`.
//!
//! The objective is (6.10) with the integral as `T sum_j` (rectangle rule) and every weight
//! diagonal, so `P` is diagonal and fixed; the assumed trajectories and feed-forwards enter `q`.
//!
//! Row generation: each subproblem is first solved without the safety rows and the
//! assumed-trajectory cones ([`Rows::Core`]: dynamics, (6.11h), input bounds and terminal sets;
//! the input bounds bind at almost every follower step, the others rarely). `P`
//! is positive definite, so the optimum is unique, and when that relaxation's optimum meets the
//! rows it left out it is the optimum of the whole subproblem; otherwise the program with every
//! row ([`Rows::All`]) decides. A relaxation that is infeasible makes the whole one infeasible.

use crate::params::PlatoonWeights;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SupportedConeT, SupportedConeT::*,
};

use super::nominal::{Linearisation, Pair};
use kind::ControllerError;

/// Which rows a program has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Rows {
    /// Dynamics, (6.11h), the input bounds and the terminal sets.
    Core,
    /// Also the safety rows (6.11k) and the assumed-trajectory cones (6.11d).
    All,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub horizon: usize,
    /// 1 (lead ASV) or 2 (own + predecessor copy).
    pub members: usize,
    pub rows: Rows,
}

impl Layout {
    /// The layout with every row; [`Subproblem::new`] derives both programs' layouts from it.
    pub fn new(horizon: usize, members: usize) -> Self {
        Self {
            horizon,
            members,
            rows: Rows::All,
        }
    }
    fn all(&self) -> bool {
        self.rows == Rows::All
    }
    fn block(&self) -> usize {
        3 * self.horizon
    }
    pub fn num_variables(&self) -> usize {
        self.members * self.block()
    }
    pub fn u_col(&self, p: usize, j: usize) -> usize {
        p * self.block() + j
    }
    /// `j` in `1..=N`, `c` 0 = position, 1 = velocity.
    pub fn z_col(&self, p: usize, j: usize, c: usize) -> usize {
        p * self.block() + self.horizon + 2 * (j - 1) + c
    }
    fn dyn_row(&self, p: usize, j: usize, c: usize) -> usize {
        p * 2 * self.horizon + 2 * j + c
    }
    fn fix_row(&self) -> usize {
        2 * self.horizon * self.members
    }
    fn num_eq(&self) -> usize {
        2 * self.horizon * self.members + (self.members - 1)
    }
    fn bound_row(&self, p: usize, j: usize, lower: bool) -> usize {
        self.num_eq() + p * 2 * self.horizon + 2 * j + usize::from(lower)
    }
    fn safety_row(&self, j: usize) -> usize {
        self.num_eq() + 2 * self.horizon * self.members + (j - 1)
    }
    fn num_nonneg(&self) -> usize {
        let safety = if self.all() { self.members - 1 } else { 0 };
        2 * self.horizon * self.members + safety * self.horizon
    }
    fn num_assumed_cones(&self) -> usize {
        if self.all() {
            self.horizon - 1
        } else {
            0
        }
    }
    fn soc_start(&self) -> usize {
        self.num_eq() + self.num_nonneg()
    }
    fn assumed_row(&self, j: usize) -> usize {
        self.soc_start() + 3 * (j - 1)
    }
    fn terminal_row(&self, p: usize) -> usize {
        self.soc_start() + 3 * self.num_assumed_cones() + 3 * p
    }
    pub fn num_rows(&self) -> usize {
        self.soc_start() + 3 * self.num_assumed_cones() + 3 * self.members
    }
    fn cones(&self) -> Vec<SupportedConeT<f64>> {
        let mut cones = vec![
            ZeroConeT(self.num_eq()),
            NonnegativeConeT(self.num_nonneg()),
        ];
        let socs = self.num_assumed_cones() + self.members;
        cones.extend((0..socs).map(|_| SecondOrderConeT(3)));
        cones
    }
}

/// Where the varying values of one dynamics step live in `A`'s `nzval`.
#[derive(Debug, Clone, Copy, Default)]
struct StepSlots {
    psi_u: usize,
    phi_u: usize,
    /// `None` at `j = 0` (`z(0)` is data).
    psi_mu: Option<usize>,
    phi_mu: Option<usize>,
}

/// Per-member data of one SCP iteration.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MemberData<'a> {
    pub z0: Pair,
    /// Linearisation at `(q^l(j), u^l(j))`, `j = 0..N`.
    pub lin: &'a [Linearisation],
    /// Linearisation points in absolute coordinates, `j = 0..N`.
    pub q_lin: &'a [Pair],
    pub u_lin: &'a [f64],
    /// `q_des(t_k + j T)`, `j = 0..=N`.
    pub desired: &'a [Pair],
    /// Feed-forward `u_ff(t_k + j T)`, `j = 0..N` (the "zero" input of the error dynamics).
    pub feedforward: &'a [f64],
    pub input_bound: f64,
}

/// Everything else one subproblem needs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ProblemData<'a> {
    pub own: MemberData<'a>,
    pub predecessor: Option<MemberData<'a>>,
    /// `z^a_i(j)`, `j = 0..=N`.
    pub own_assumed: &'a [Pair],
    /// `z^a_{i-1}(j)`, `j = 0..=N` (zeros for the lead ASV, whose `H` is 0).
    pub predecessor_assumed: &'a [Pair],
    /// `u^a_{i-1}(0)`.
    pub predecessor_assumed_input: f64,
    pub safety_level: f64,
    pub assumed_bound: f64,
    pub terminal_level: f64,
    /// The step's deadline: each solve gets the time left as Clarabel's `time_limit`.
    pub deadline: Option<std::time::Instant>,
}

/// The subproblem, by row generation over two programs.
pub(crate) struct Subproblem {
    core: Program,
    all: Program,
    /// Whether the last solve needed every row.
    all_rows_used: bool,
    /// `false`: every solve goes to the program with every row (tests compare the two).
    generation: bool,
    /// Solves the relaxation decided, and solves that needed every row.
    pub decided: [u64; 2],
}

impl Subproblem {
    pub fn new(
        layout: Layout,
        weights: PlatoonWeights,
        period_s: f64,
    ) -> Result<Self, ControllerError> {
        let program = |rows| Program::new(Layout { rows, ..layout }, weights, period_s);
        Ok(Self {
            core: program(Rows::Core)?,
            all: program(Rows::All)?,
            all_rows_used: false,
            generation: true,
            decided: [0; 2],
        })
    }

    /// Writes one iteration's data and solves: the relaxation first, every row when its
    /// optimum misses one. Returns Clarabel's status.
    pub fn solve(
        &mut self,
        data: &ProblemData<'_>,
    ) -> Result<clarabel::solver::SolverStatus, ControllerError> {
        use clarabel::solver::SolverStatus::{AlmostSolved, PrimalInfeasible, Solved};
        if !self.generation {
            self.all_rows_used = true;
            return self.all.solve(data);
        }
        let status = self.core.solve(data)?;
        // Out of time: the program with every row would be too.
        if status == clarabel::solver::SolverStatus::MaxTime {
            return Ok(status);
        }
        let relaxation_decides = match status {
            PrimalInfeasible => true,
            Solved | AlmostSolved => {
                self.core.solution_finite() && self.core.meets_left_out_rows(data)
            }
            _ => false,
        };
        self.all_rows_used = !relaxation_decides;
        self.decided[usize::from(self.all_rows_used)] += 1;
        if relaxation_decides {
            Ok(status)
        } else {
            self.all.solve(data)
        }
    }

    /// Row generation on (the default) or off.
    #[cfg(test)]
    pub fn set_generation(&mut self, on: bool) {
        self.generation = on;
    }

    fn last(&self) -> &Program {
        if self.all_rows_used {
            &self.all
        } else {
            &self.core
        }
    }

    pub fn solution_finite(&self) -> bool {
        self.last().solution_finite()
    }

    /// The inputs `u(0..N)` of member `p` in the last solution.
    pub fn inputs_of(&self, p: usize, out: &mut [f64]) {
        self.last().inputs_of(p, out);
    }
}

/// Excess a left-out row may have and still count as met, relative to its bound (at least 1):
/// of the order of Clarabel's feasibility tolerance (1e-8).
const LEFT_OUT_SLACK: f64 = 1e-7;

/// One Clarabel program of the subproblem, with the rows of its layout.
struct Program {
    layout: Layout,
    solver: DefaultSolver<f64>,
    slots: Vec<Vec<StepSlots>>,
    nzval: Vec<f64>,
    b: Vec<f64>,
    q: Vec<f64>,
    weights: PlatoonWeights,
    period_s: f64,
}

impl Program {
    fn new(
        layout: Layout,
        weights: PlatoonWeights,
        period_s: f64,
    ) -> Result<Self, ControllerError> {
        let mut t = numerics::sparse::Triplets::default();
        let n = layout.horizon;
        for p in 0..layout.members {
            for j in 0..n {
                for c in 0..2 {
                    let row = layout.dyn_row(p, j, c);
                    t.push(row, layout.z_col(p, j + 1, c), 1.0);
                    t.push(row, layout.u_col(p, j), -1.0);
                    if j >= 1 {
                        t.push(row, layout.z_col(p, j, 1), -1.0);
                        if c == 0 {
                            t.push(row, layout.z_col(p, j, 0), -1.0);
                        }
                    }
                }
                t.push(layout.bound_row(p, j, false), layout.u_col(p, j), 1.0);
                t.push(layout.bound_row(p, j, true), layout.u_col(p, j), -1.0);
            }
            for c in 0..2 {
                t.push(layout.terminal_row(p) + 1 + c, layout.z_col(p, n, c), -1.0);
            }
        }
        if layout.members == 2 {
            t.push(layout.fix_row(), layout.u_col(1, 0), 1.0);
        }
        if layout.members == 2 && layout.all() {
            for j in 1..=n {
                t.push(layout.safety_row(j), layout.z_col(0, j, 0), 1.0);
                t.push(layout.safety_row(j), layout.z_col(1, j, 0), -1.0);
            }
        }
        for j in 1..=layout.num_assumed_cones() {
            for c in 0..2 {
                t.push(layout.assumed_row(j) + 1 + c, layout.z_col(0, j, c), -1.0);
            }
        }
        let a = t.into_csc(layout.num_rows(), layout.num_variables());
        let slots = (0..layout.members)
            .map(|p| {
                (0..n)
                    .map(|j| StepSlots {
                        psi_u: position(&a, layout.dyn_row(p, j, 0), layout.u_col(p, j)),
                        phi_u: position(&a, layout.dyn_row(p, j, 1), layout.u_col(p, j)),
                        psi_mu: (j >= 1)
                            .then(|| position(&a, layout.dyn_row(p, j, 0), layout.z_col(p, j, 1))),
                        phi_mu: (j >= 1)
                            .then(|| position(&a, layout.dyn_row(p, j, 1), layout.z_col(p, j, 1))),
                    })
                    .collect()
            })
            .collect();
        let objective = objective_matrix(&layout, &weights, period_s);
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            // Iterative refinement of each KKT solve is spent on digits the SCP's 1e-4
            // acceptance never sees, on a problem of 30 variables: without it the mid-run
            // follower step took 639-739 us instead of 879-1398 (three alternating pairs,
            // bench `tube_platoon`), and `fleet reproduce fig-6` printed the same digits but
            // one, a final norm at the solver's residual (2.68e-11, now 1.75e-11); the
            // 20-vessel run had 1 `almost_solved` step of 6000 instead of 5. (Refining to
            // 1e-9 instead of 1e-13 had already taken the step from 693 to 599 us.)
            iterative_refinement_enable: false,
            ..DefaultSettings::default()
        };
        let q = vec![0.0; layout.num_variables()];
        let b = vec![0.0; layout.num_rows()];
        let solver = DefaultSolver::new(&objective, &q, &a, &b, &layout.cones(), settings)
            .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(ControllerError::SolverSetup(
                "solver does not accept data updates".into(),
            ));
        }
        Ok(Self {
            layout,
            solver,
            slots,
            nzval: a.nzval.clone(),
            b,
            q,
            weights,
            period_s,
        })
    }

    /// Writes one iteration's data and solves; returns Clarabel's status.
    fn solve(
        &mut self,
        data: &ProblemData<'_>,
    ) -> Result<clarabel::solver::SolverStatus, ControllerError> {
        self.fill(data);
        let err =
            |e: clarabel::solver::DataUpdateError| ControllerError::SolverSetup(e.to_string());
        kind::checks::check_finite("platoon program data", &self.b)?;
        kind::checks::check_finite("platoon program data", &self.q)?;
        kind::checks::check_finite("platoon program data", &self.nzval)?;
        self.solver.update_A(&self.nzval).map_err(err)?;
        self.solver.update_b(&self.b).map_err(err)?;
        self.solver.update_q(&self.q).map_err(err)?;
        numerics::time_limit::set(&mut self.solver, kind::controller::remaining(data.deadline))
            .map_err(ControllerError::SolverSetup)?;
        self.solver.solve();
        Ok(self.solver.solution.status)
    }

    fn solution_finite(&self) -> bool {
        self.solver.solution.x.iter().all(|v| v.is_finite())
    }

    /// Whether the last solution meets the rows a [`Rows::Core`] program leaves out: the safety
    /// rows and the assumed-trajectory cones, as [`Rows::All`] states them.
    fn meets_left_out_rows(&self, data: &ProblemData<'_>) -> bool {
        let (x, layout, n) = (&self.solver.solution.x, self.layout, self.layout.horizon);
        let within =
            |value: f64, bound: f64| value <= bound + LEFT_OUT_SLACK * bound.abs().max(1.0);
        let safety_ok = data.predecessor.is_none()
            || (1..=n).all(|j| {
                let gap = x[layout.z_col(0, j, 0)] - x[layout.z_col(1, j, 0)];
                within(gap, data.safety_level)
            });
        let assumed_ok = (1..n).all(|j| {
            let offset = [0, 1].map(|c| x[layout.z_col(0, j, c)] - data.own_assumed[j][c]);
            within(offset[0].hypot(offset[1]), data.assumed_bound)
        });
        safety_ok && assumed_ok
    }

    fn fill(&mut self, data: &ProblemData<'_>) {
        let layout = self.layout;
        let n = layout.horizon;
        let members = std::iter::once(data.own).chain(data.predecessor);
        for (p, member) in members.enumerate() {
            self.fill_dynamics(p, &member);
            for j in 0..n {
                self.b[layout.bound_row(p, j, false)] = member.input_bound;
                self.b[layout.bound_row(p, j, true)] = member.input_bound;
            }
            self.b[layout.terminal_row(p)] = data.terminal_level;
            self.fill_member_cost(p, &member, data);
        }
        if layout.members == 2 {
            self.b[layout.fix_row()] = data.predecessor_assumed_input;
        }
        for j in (1..=n).filter(|_| layout.members == 2 && layout.all()) {
            self.b[layout.safety_row(j)] = data.safety_level;
        }
        for j in 1..=layout.num_assumed_cones() {
            let row = layout.assumed_row(j);
            self.b[row] = data.assumed_bound;
            self.b[row + 1] = -data.own_assumed[j][0];
            self.b[row + 2] = -data.own_assumed[j][1];
        }
    }

    fn fill_dynamics(&mut self, p: usize, member: &MemberData<'_>) {
        for j in 0..self.layout.horizon {
            let lin = &member.lin[j];
            let slots = self.slots[p][j];
            self.nzval[slots.psi_u] = -lin.psi_u;
            self.nzval[slots.phi_u] = -lin.phi_u;
            if let (Some(psi), Some(phi)) = (slots.psi_mu, slots.phi_mu) {
                self.nzval[psi] = -lin.psi_mu;
                self.nzval[phi] = -lin.phi_mu;
            }
            // c = value - Jq q^l - Ju u^l + Jq d(j) - d(j+1)  (+ Jq z(0) at j = 0)
            let mut shift = sub2(member.desired[j], member.q_lin[j]);
            if j == 0 {
                shift = [shift[0] + member.z0[0], shift[1] + member.z0[1]];
            }
            let jq = [shift[0] + lin.psi_mu * shift[1], lin.phi_mu * shift[1]];
            let du = -member.u_lin[j];
            let next = member.desired[j + 1];
            self.b[self.layout.dyn_row(p, j, 0)] = lin.value[0] + jq[0] + lin.psi_u * du - next[0];
            self.b[self.layout.dyn_row(p, j, 1)] = lin.value[1] + jq[1] + lin.phi_u * du - next[1];
        }
    }

    fn fill_member_cost(&mut self, p: usize, member: &MemberData<'_>, data: &ProblemData<'_>) {
        let (w, t, layout) = (&self.weights, self.period_s, self.layout);
        let r = if p == 0 { w.r } else { w.r_pred };
        for j in 0..layout.horizon {
            self.q[layout.u_col(p, j)] = -2.0 * t * r * member.feedforward[j];
        }
        for j in 1..=layout.horizon {
            for c in 0..2 {
                let linear = if p == 0 && j < layout.horizon {
                    let h = if data.predecessor.is_some() {
                        w.h[c]
                    } else {
                        0.0
                    };
                    -2.0 * t
                        * (h * data.predecessor_assumed[j][c] + w.f[c] * data.own_assumed[j][c])
                } else {
                    0.0
                };
                self.q[layout.z_col(p, j, c)] = linear;
            }
        }
    }

    fn inputs_of(&self, p: usize, out: &mut [f64]) {
        let x = &self.solver.solution.x;
        for (j, slot) in out.iter_mut().enumerate().take(self.layout.horizon) {
            *slot = x[self.layout.u_col(p, j)];
        }
    }
}

fn objective_matrix(layout: &Layout, w: &PlatoonWeights, t: f64) -> CscMatrix<f64> {
    let mut diag = vec![0.0; layout.num_variables()];
    let n = layout.horizon;
    let has_pred = layout.members == 2;
    for p in 0..layout.members {
        let (r, q, terminal) = if p == 0 {
            (w.r, w.q, w.p)
        } else {
            (w.r_pred, w.q_pred, w.p_pred)
        };
        for j in 0..n {
            diag[layout.u_col(p, j)] = 2.0 * t * r;
        }
        for j in 1..=n {
            for c in 0..2 {
                diag[layout.z_col(p, j, c)] = if j == n {
                    2.0 * terminal[c]
                } else if p == 0 {
                    let h = if has_pred { w.h[c] } else { 0.0 };
                    2.0 * t * (q[c] + h + w.f[c])
                } else {
                    2.0 * t * q[c]
                };
            }
        }
    }
    let size = diag.len();
    CscMatrix::new(size, size, (0..=size).collect(), (0..size).collect(), diag)
}

fn sub2(a: Pair, b: Pair) -> Pair {
    [a[0] - b[0], a[1] - b[1]]
}

/// Index of entry `(row, col)` in `a.nzval` (it exists by construction).
fn position(a: &CscMatrix<f64>, row: usize, col: usize) -> usize {
    numerics::sparse::position(a, row, col).unwrap_or(0)
}
