//! The fourth way the Chapter 4 step solves (4.16), for the steps the three shortcuts leave:
//! the whole problem condensed to its inputs, solved by the dense methods of
//! [`super::terminal_multiplier`] and [`super::cone_qp`], with Clarabel only when they do not
//! reach their tolerances.
//!
//! In `d = u - h` (`h` the predesigned law's inputs, as in [`super::input_relaxation`]) the
//! predicted states are `x(k) = x_law(k) + S_k d` with `S_k = [A^(k-1) B, ..., B, 0, ...]` (the
//! open-loop response: the law's feedback is already in `x_law`), so (4.16) reads
//!
//! `min d' M d  s.t.  -u_max - h <= d <= u_max - h,`
//! `||x_law(k) - x_hat(k) + S_k d|| <= eta  (k = 1..N-1),  ||e + L^T S_N d|| <= r`
//!
//! with `e = L^T x_law(N) - centre`: 20 variables, 40 bounds and ten cones of dimension 6 in
//! Example 1, against the sparse program's 70 variables and 150 rows. The optimum is the same
//! problem's; only the variables differ. The step solves it over the bounds and the terminal
//! cone first, by the search for that cone's multiplier; when that optimum misses cones, by a
//! search for the multipliers of the terminal cone and those ([`multipliers`]), growing the set
//! by the cones each answer misses; and only when a search fails, by the interior-point
//! method's programs over the set reached ([`subsets`]).

mod multipliers;
mod subsets;

use nalgebra::{DMatrix, DVector};

use super::box_qp::BoxQp;
use super::cone_qp::{Cone, ConeQp, NotSolved, Tolerances};
use super::terminal_multiplier::TerminalMultiplier;
use multipliers::ConeMultipliers;
use subsets::ConeSubsets;

/// How [`CondensedCones::solve`] goes about it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CondensedOptions {
    /// Over the bounds and the terminal cone first, adding the cones that optimum misses;
    /// else over every cone at once.
    pub cone_generation: bool,
    /// With `cone_generation`: the first program (the terminal cone alone) by the search for
    /// its multiplier ([`super::terminal_multiplier`]) instead of the interior-point method.
    pub terminal_multiplier: bool,
    /// With `terminal_multiplier`: when that search's answer misses cones, a search for the
    /// multipliers of the terminal cone and those ([`multipliers`]) before the programs.
    pub cone_multipliers: bool,
}

/// How a solve was answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Answered {
    /// By the terminal multiplier's search alone.
    Multiplier,
    /// By the terminal multiplier's search, then the search over it and the cones it missed.
    Multipliers,
    /// By this many interior-point programs.
    Programs(usize),
}

/// Which sets the condensed program states: the problem's own, or the polytopic version of
/// the Chapter 4 solver benchmark (each cone `||v|| <= t` replaced by the box
/// `|v_i| <= t / sqrt(dim v)` inside it, as [`super::ConicProgram::polytopic_inner`] does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CondensedShape {
    /// The tube and terminal cones of (4.16).
    Cones,
    /// Each cone replaced by the box inside it.
    InnerBoxes,
}

/// Where the blocks of the whole program's rows lie: the bounds (a nonnegative orthant) first,
/// then second-order cones of one dimension.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    pub bounds: usize,
    pub cone_dim: usize,
    pub cones: usize,
}

impl Layout {
    /// The first row of cone `cone` (0-based; the cone of step `cone + 1`).
    pub fn cone_start(&self, cone: usize) -> usize {
        self.bounds + cone * self.cone_dim
    }

    /// The blocks in row order.
    pub fn blocks(&self) -> Vec<Cone> {
        let mut blocks = vec![Cone::Nonnegative { dim: self.bounds }];
        blocks.extend((0..self.cones).map(|_| Cone::SecondOrder { dim: self.cone_dim }));
        blocks
    }
}

/// The model the condensed program is built from.
pub(crate) struct CondensedModel<'a> {
    pub a: &'a DMatrix<f64>,
    pub b: &'a DMatrix<f64>,
    /// `L^T` with `S = L L^T`.
    pub s_factor_t: &'a DMatrix<f64>,
    pub horizon: usize,
    /// `M` of [`super::input_relaxation`], at the current weight sum.
    pub hessian: &'a DMatrix<f64>,
}

/// One step's data, besides the model.
pub(crate) struct CondensedStep<'a> {
    /// The input relaxation's box QP, if it was solved at this step: over the same box with
    /// the same `M`, its minimiser is the terminal search's first.
    pub relaxed: Option<&'a BoxQp>,
    /// The law's prediction `x_law(0..=N)`.
    pub law_states: &'a [DVector<f64>],
    /// The law's inputs `h(0..N)`.
    pub law_inputs: &'a [DVector<f64>],
    /// Own tube centre `x_hat(0..N)`.
    pub tube_centre: &'a [DVector<f64>],
    pub u_max: f64,
    pub tube_radius: f64,
    /// `L^T x_law(N) - centre`.
    pub terminal_offset: &'a DVector<f64>,
    pub terminal_radius: f64,
}

/// (4.16) condensed, with its solvers and the right-hand side it fills each step.
#[derive(Debug, Clone)]
pub(crate) struct CondensedCones {
    n: usize,
    m: usize,
    horizon: usize,
    solvers: ConeSubsets,
    terminal: TerminalMultiplier,
    multipliers: ConeMultipliers,
    linear_cost: DVector<f64>,
    rhs: DVector<f64>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    solution: DVector<f64>,
}

/// One step's condensed program with its own dense solver, for benchmarks and solver
/// comparisons ([`super::RobustConsensus::condensed_program`]).
#[derive(Debug, Clone)]
pub struct CondensedProgram {
    solver: ConeQp,
    linear_cost: DVector<f64>,
    rhs: DVector<f64>,
    hessian: DMatrix<f64>,
}

impl CondensedProgram {
    /// Solves it; the interior-point iterations, or why it stopped without an answer.
    pub fn solve(&mut self) -> Result<usize, NotSolved> {
        self.solver.solve(&self.linear_cost, &self.rhs)
    }

    /// The cost (4.15) of the last solve's answer, `d' M d`.
    pub fn objective(&self) -> f64 {
        let d = self.solver.solution();
        d.dot(&(&self.hessian * d))
    }
}

impl CondensedCones {
    pub fn new(model: &CondensedModel<'_>) -> Self {
        let (n, m, horizon) = (model.a.nrows(), model.b.ncols(), model.horizon);
        let (g, layout) = constraint_matrix(model);
        let rows = g.nrows();
        // The terminal cone's v = e - G_v d = e + T d.
        let terminal_map = -g.rows(layout.cone_start(horizon - 1) + 1, n);
        let terminal = TerminalMultiplier::new(model.hessian, terminal_map);
        let multipliers = ConeMultipliers::new(model.hessian, &g, layout);
        // The cost d' M d is 1/2 d' (2 M) d.
        let solvers = ConeSubsets::new(model.hessian * 2.0, g, layout, Tolerances::default());
        let inputs = || DVector::zeros(m * horizon);
        Self {
            n,
            m,
            horizon,
            solvers,
            terminal,
            multipliers,
            linear_cost: inputs(),
            rhs: DVector::zeros(rows),
            lower: inputs(),
            upper: inputs(),
            solution: inputs(),
        }
    }

    /// Solves this step's (4.16) as `options` say; the minimiser in `d` is
    /// [`Self::solution`].
    pub fn solve(
        &mut self,
        step: &CondensedStep<'_>,
        options: CondensedOptions,
    ) -> Result<Answered, NotSolved> {
        self.fill_rhs(step);
        let terminal = [self.horizon - 1];
        let programs = if !options.cone_generation {
            self.solvers.solve(&self.linear_cost, &self.rhs, None)?
        } else if options.terminal_multiplier && self.search_terminal_multiplier(step) {
            let d = self.terminal.solution();
            if self.solvers.lies_in_cones(&self.rhs, d, &terminal) {
                self.solution.copy_from(d);
                return Ok(Answered::Multiplier);
            }
            if options.cone_multipliers && self.search_cone_multipliers() {
                self.solution.copy_from(self.multipliers.solution());
                return Ok(Answered::Multipliers);
            }
            // The programs start from the set the searches reached: the terminal cone, the
            // cones its optimum misses and those the several cones' answers missed.
            self.solvers.solve_included(&self.linear_cost, &self.rhs)?
        } else {
            self.solvers
                .solve(&self.linear_cost, &self.rhs, Some(&terminal))?
        };
        self.solution.copy_from(self.solvers.solution());
        Ok(Answered::Programs(programs))
    }

    /// `d = u - h` of the last solve.
    pub fn solution(&self) -> &DVector<f64> {
        &self.solution
    }

    /// Whether the search found the optimum over the bounds and the terminal cone (after
    /// [`Self::fill_rhs`]).
    fn search_terminal_multiplier(&mut self, step: &CondensedStep<'_>) -> bool {
        let inputs = self.m * self.horizon;
        for i in 0..inputs {
            // Rows i: d_i <= u_max - h_i; rows inputs + i: -d_i <= u_max + h_i.
            self.upper[i] = self.rhs[i];
            self.lower[i] = -self.rhs[inputs + i];
        }
        self.terminal
            .solve(
                (&self.lower, &self.upper),
                step.terminal_offset,
                step.terminal_radius,
                step.relaxed,
            )
            .is_ok()
    }

    /// After the terminal search's answer missed some cones (the subsets' set is now the
    /// terminal cone and those): whether the search over that set, grown by the cones each of
    /// its answers misses, found the optimum over the bounds and every cone. If not, the set
    /// reached is where the programs start.
    fn search_cone_multipliers(&mut self) -> bool {
        self.multipliers.begin(self.terminal.box_qp(), &self.rhs);
        self.multipliers
            .start_at(self.horizon - 1, self.terminal.multiplier());
        // Each round's set includes the cones the last answer missed: at most one per cone.
        for _ in 0..self.horizon {
            if self.multipliers.solve(self.solvers.included()).is_err() {
                return false;
            }
            let d = self.multipliers.solution();
            if self.solvers.lies_in_cones_left_out(&self.rhs, d) {
                return true;
            }
        }
        false
    }

    /// This step's program in `shape`, with a solver of its own at the gap and feasibility
    /// tolerance `tolerance`.
    pub fn program(
        model: &CondensedModel<'_>,
        step: &CondensedStep<'_>,
        shape: CondensedShape,
        tolerance: f64,
    ) -> CondensedProgram {
        let tolerances = Tolerances {
            gap_abs: tolerance,
            gap_rel: tolerance,
            feasibility: tolerance,
        };
        let mut condensed = Self::new(model);
        condensed.fill_rhs(step);
        let hessian = model.hessian.clone();
        let (g, layout) = constraint_matrix(model);
        let (g, rhs, cones) = match shape {
            CondensedShape::Cones => (g, condensed.rhs, layout.blocks()),
            CondensedShape::InnerBoxes => condensed.inner_boxes(&g),
        };
        let solver = ConeQp::new(model.hessian * 2.0, g, cones, tolerances);
        CondensedProgram {
            solver,
            linear_cost: condensed.linear_cost,
            rhs,
            hessian,
        }
    }

    /// `G`, `h` and the cones with each second-order cone `(t, v)` (its `t` row of `G` zero:
    /// the radii are data) replaced by the rows `-t / sqrt(dim v) <= v_i <= t / sqrt(dim v)`.
    fn inner_boxes(&self, g: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>, Vec<Cone>) {
        let (n, inputs) = (self.n, self.m * self.horizon);
        let box_rows = 2 * inputs + 2 * n * self.horizon;
        let (mut boxed, mut rhs) = (DMatrix::zeros(box_rows, inputs), DVector::zeros(box_rows));
        boxed
            .rows_mut(0, 2 * inputs)
            .copy_from(&g.rows(0, 2 * inputs));
        rhs.rows_mut(0, 2 * inputs)
            .copy_from(&self.rhs.rows(0, 2 * inputs));
        let half_width_scale = 1.0 / (n as f64).sqrt();
        for k in 0..self.horizon {
            let cone = 2 * inputs + k * (n + 1);
            let half_width = self.rhs[cone] * half_width_scale;
            for i in 0..n {
                let (source, row) = (cone + 1 + i, 2 * inputs + 2 * (k * n + i));
                // v_i = h_i - G_i d: v_i <= w is s = (w - h_i) + G_i d >= 0, v_i >= -w is
                // s = (w + h_i) - G_i d >= 0.
                boxed.row_mut(row).copy_from(&(-g.row(source)));
                rhs[row] = half_width - self.rhs[source];
                boxed.row_mut(row + 1).copy_from(&g.row(source));
                rhs[row + 1] = half_width + self.rhs[source];
            }
        }
        (boxed, rhs, vec![Cone::Nonnegative { dim: box_rows }])
    }

    fn fill_rhs(&mut self, step: &CondensedStep<'_>) {
        let (n, m) = (self.n, self.m);
        let inputs = m * self.horizon;
        for (k, h) in step.law_inputs.iter().enumerate().take(self.horizon) {
            for (i, h_i) in h.iter().enumerate() {
                self.rhs[k * m + i] = step.u_max - h_i;
                self.rhs[inputs + k * m + i] = step.u_max + h_i;
            }
        }
        for k in 1..=self.horizon {
            let row = 2 * inputs + (k - 1) * (n + 1);
            if k == self.horizon {
                self.rhs[row] = step.terminal_radius;
                self.rhs
                    .rows_mut(row + 1, n)
                    .copy_from(step.terminal_offset);
            } else {
                self.rhs[row] = step.tube_radius;
                let mut offset = self.rhs.rows_mut(row + 1, n);
                offset.copy_from(&step.law_states[k]);
                offset -= &step.tube_centre[k];
            }
        }
    }
}

/// `G` of the condensed program (`s = h - G d`, one row per entry of the cones) and where its
/// blocks lie: the 2 `N m` bounds, then one second-order cone per step `k = 1..=N`.
fn constraint_matrix(model: &CondensedModel<'_>) -> (DMatrix<f64>, Layout) {
    let (n, m, horizon) = (model.a.nrows(), model.b.ncols(), model.horizon);
    let inputs = m * horizon;
    let layout = Layout {
        bounds: 2 * inputs,
        cone_dim: n + 1,
        cones: horizon,
    };
    let mut g = DMatrix::zeros(layout.cone_start(horizon), inputs);
    // Bounds: d <= u_max - h, then -d <= u_max + h.
    for i in 0..inputs {
        g[(i, i)] = 1.0;
        g[(inputs + i, i)] = -1.0;
    }
    // Cone k (k = 1..=N): rows (t, v) with v = offset + S_k d, written s = h - G d, so G
    // holds -S_k below a zero row. S_k's block j is A^(k-1-j) B; the terminal cone's is
    // L^T times it.
    let mut powers = vec![model.b.clone()];
    for _ in 1..horizon {
        let next = model.a * powers.last().expect("starts with B");
        powers.push(next);
    }
    for k in 1..=horizon {
        let row = layout.cone_start(k - 1) + 1;
        for j in 0..k {
            let block = &powers[k - 1 - j];
            let block = if k == horizon {
                model.s_factor_t * block
            } else {
                block.clone()
            };
            g.view_mut((row, j * m), (n, m)).copy_from(&(-block));
        }
    }
    (g, layout)
}

fn included_cones(included: &[bool]) -> impl Iterator<Item = usize> + '_ {
    included
        .iter()
        .enumerate()
        .filter(|(_, &i)| i)
        .map(|(k, _)| k)
}

#[cfg(test)]
mod tests;
