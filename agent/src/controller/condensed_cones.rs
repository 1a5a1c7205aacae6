//! The fourth way the Chapter 4 step solves (4.16), for the steps the three shortcuts leave:
//! the whole problem condensed to its inputs and solved by the dense interior-point method of
//! [`super::cone_qp`], with Clarabel only when that does not reach its tolerances.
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
//! problem's; only the variables differ.

use nalgebra::{DMatrix, DVector};

use super::cone_qp::{Cone, ConeQp, NotSolved, Tolerances};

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

/// (4.16) condensed, with its solver and the right-hand side it fills each step.
#[derive(Debug, Clone)]
pub(crate) struct CondensedCones {
    n: usize,
    m: usize,
    horizon: usize,
    solver: ConeQp,
    linear_cost: DVector<f64>,
    rhs: DVector<f64>,
}

impl CondensedCones {
    pub fn new(model: &CondensedModel<'_>) -> Self {
        let (n, m, horizon) = (model.a.nrows(), model.b.ncols(), model.horizon);
        let inputs = m * horizon;
        let cone_rows = horizon * (n + 1);
        let mut g = DMatrix::zeros(2 * inputs + cone_rows, inputs);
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
            let row = 2 * inputs + (k - 1) * (n + 1) + 1;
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
        let mut cones = vec![Cone::Nonnegative { dim: 2 * inputs }];
        cones.extend((0..horizon).map(|_| Cone::SecondOrder { dim: n + 1 }));
        // The cost d' M d is 1/2 d' (2 M) d.
        let solver = ConeQp::new(model.hessian * 2.0, g, cones, Tolerances::default());
        Self {
            n,
            m,
            horizon,
            solver,
            linear_cost: DVector::zeros(inputs),
            rhs: DVector::zeros(2 * inputs + cone_rows),
        }
    }

    /// Solves this step's (4.16); the minimiser in `d` is [`Self::solution`]. Returns the
    /// interior-point iterations.
    pub fn solve(&mut self, step: &CondensedStep<'_>) -> Result<usize, NotSolved> {
        self.fill_rhs(step);
        self.solver.solve(&self.linear_cost, &self.rhs)
    }

    /// `d = u - h` of the last solve.
    pub fn solution(&self) -> &DVector<f64> {
        self.solver.solution()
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
