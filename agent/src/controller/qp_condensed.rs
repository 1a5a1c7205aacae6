//! Condensed layout of problem (4.16) as a Clarabel conic program
//! `min 1/2 z' P z  s.t.  A z + slack = b, slack in cones`.
//!
//! The predicted states are eliminated: with `A_w = A + w B K` (the predesigned law in closed
//! loop, see [`PredesignedLaw`]) the states are affine in the free inputs,
//! `x(k) = g(k) + sum_{j<k} A_w^(k-1-j) B c(j)`, where `g` is the law's own prediction from the
//! measured state with the neighbour sums as known offsets (`g(0) = x(0)`,
//! `g(k+1) = A_w g(k) - B K s(k)`). The decision vector is only `z = c(0..N-1)` (`N m`
//! entries, against `N (m + n)` in the sparse layout of [`super::qp_layout`]), and there are no
//! equality rows. Row blocks, in order:
//! 1. inputs `|u(k)| <= u_max` with `u(k) = c(k) + K (w x(k) - s(k))`, `2 m N` rows
//!    (upper bounds of step `k`, then its lower bounds), nonnegative cone;
//! 2. tube (4.16e) `||x(k) - x_hat_i(k)|| <= eta`, `k = 1..N-1`, one second-order cone of
//!    dimension `n + 1` each;
//! 3. terminal set (4.14), `||L^T x(N) - centre|| <= radius`, one second-order cone.
//!
//! `P` and the sparsity of `A` are fixed (every block `A_w^p B` is stored densely); `A`'s values
//! depend on `w` (polynomially, through the powers of `A_w`) and are recomputed in place when
//! the weight sum changes. Everything that changes from step to step lives in `b`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector};

use super::assumed::PredesignedLaw;
use super::linalg::Dims;
use super::qp_layout::{ConstraintModel, StepData};

/// Condensed layout with its own buffers (powers of the closed loop, the law's prediction).
#[derive(Debug, Clone)]
pub(crate) struct CondensedLayout {
    n: usize,
    m: usize,
    horizon: usize,
    gain_k: DMatrix<f64>,
    s_factor_t: DMatrix<f64>,
    /// `A_w^p B`, `p = 0..N-1`.
    powers_b: Vec<DMatrix<f64>>,
    /// `K A_w^p B`, `p = 0..N-2`.
    gain_powers_b: Vec<DMatrix<f64>>,
    /// `L^T A_w^p B`, `p = 0..N-1`.
    factor_powers_b: Vec<DMatrix<f64>>,
    /// The law's prediction `g(0..=N)` of the current step.
    free: Vec<DVector<f64>>,
}

impl CondensedLayout {
    pub fn new(dims: Dims, horizon: usize, model: &ConstraintModel<'_>) -> Self {
        let Dims { n, m } = dims;
        Self {
            n,
            m,
            horizon,
            gain_k: model.gain_k.clone(),
            s_factor_t: model.s_factor_t.clone(),
            powers_b: vec![DMatrix::zeros(n, m); horizon],
            gain_powers_b: vec![DMatrix::zeros(m, m); horizon],
            factor_powers_b: vec![DMatrix::zeros(n, m); horizon],
            free: vec![DVector::zeros(n); horizon + 1],
        }
    }

    pub fn num_variables(&self) -> usize {
        self.horizon * self.m
    }

    /// First of the `2 m` rows of the input bound at `k` (upper bounds, then lower bounds).
    fn input_row(&self, k: usize) -> usize {
        2 * self.m * k
    }

    /// First row of the tube cone at `k = 1..N-1`.
    fn tube_row(&self, k: usize) -> usize {
        self.input_row(self.horizon) + (k - 1) * (self.n + 1)
    }

    fn terminal_row(&self) -> usize {
        self.input_row(self.horizon) + (self.horizon - 1) * (self.n + 1)
    }

    pub fn num_constraints(&self) -> usize {
        self.terminal_row() + self.n + 1
    }

    pub fn cones(&self) -> Vec<SupportedConeT<f64>> {
        let mut cones = vec![SupportedConeT::NonnegativeConeT(2 * self.m * self.horizon)];
        cones.extend((1..self.horizon).map(|_| SupportedConeT::SecondOrderConeT(self.n + 1)));
        cones.push(SupportedConeT::SecondOrderConeT(self.n + 1));
        cones
    }

    /// Recomputes the blocks `A_w^p B`, `K A_w^p B`, `L^T A_w^p B` for the law's weight sum
    /// (no allocation).
    fn update_powers(&mut self, law: &PredesignedLaw, b: &DMatrix<f64>) {
        for p in 0..self.horizon {
            let (done, todo) = self.powers_b.split_at_mut(p);
            match done.last() {
                Some(previous) => todo[0].gemm(1.0, law.a_closed(), previous, 0.0),
                None => todo[0].copy_from(b),
            }
            let power = &self.powers_b[p];
            self.gain_powers_b[p].gemm(1.0, &self.gain_k, power, 0.0);
            self.factor_powers_b[p].gemm(1.0, &self.s_factor_t, power, 0.0);
        }
    }

    /// Visits the nonzeros of column `col` (entry `jj` of `c(j)`) in increasing row order, with
    /// their values at the weight sum the powers were last computed for.
    fn visit_column(&self, col: usize, weight_sum: f64, mut visit: impl FnMut(usize, f64)) {
        let (n, m, horizon) = (self.n, self.m, self.horizon);
        let (j, jj) = (col / m, col % m);
        for k in j..horizon {
            // u(k) = c(k) + w K x(k) - K s(k); x(k) holds A_w^(k-1-j) B c(j) for k > j.
            let coefficient = |i: usize| match k - j {
                0 => f64::from(u8::from(i == jj)),
                p => weight_sum * self.gain_powers_b[p - 1][(i, jj)],
            };
            let row = self.input_row(k);
            (0..m).for_each(|i| visit(row + i, coefficient(i)));
            (0..m).for_each(|i| visit(row + m + i, -coefficient(i)));
        }
        for k in (j + 1)..horizon {
            let row = self.tube_row(k) + 1;
            let block = &self.powers_b[k - 1 - j];
            (0..n).for_each(|i| visit(row + i, -block[(i, jj)]));
        }
        let row = self.terminal_row() + 1;
        let block = &self.factor_powers_b[horizon - 1 - j];
        (0..n).for_each(|i| visit(row + i, -block[(i, jj)]));
    }

    /// The constraint matrix for `law`'s weight sum.
    pub fn constraint_matrix(&mut self, law: &PredesignedLaw, b: &DMatrix<f64>) -> CscMatrix<f64> {
        self.update_powers(law, b);
        let cols = self.num_variables();
        let mut colptr = Vec::with_capacity(cols + 1);
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        colptr.push(0);
        for col in 0..cols {
            self.visit_column(col, law.weight_sum(), |row, value| {
                rowval.push(row);
                nzval.push(value);
            });
            colptr.push(rowval.len());
        }
        CscMatrix::new(self.num_constraints(), cols, colptr, rowval, nzval)
    }

    /// Writes the constraint matrix's values for `law`'s weight sum into `out` (the order of
    /// [`Self::constraint_matrix`]; no allocation).
    pub fn constraint_values_into(
        &mut self,
        law: &PredesignedLaw,
        b: &DMatrix<f64>,
        out: &mut [f64],
    ) {
        self.update_powers(law, b);
        let mut next = 0;
        for col in 0..self.num_variables() {
            self.visit_column(col, law.weight_sum(), |_, value| {
                out[next] = value;
                next += 1;
            });
        }
    }

    /// Upper triangle of `1/2 z' P z` with `P = blockdiag(2 P_i)`: the thesis cost (4.15).
    pub fn objective_matrix(&self, cost_weight_p: &DMatrix<f64>) -> CscMatrix<f64> {
        let cols = self.num_variables();
        let mut colptr = Vec::with_capacity(cols + 1);
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        colptr.push(0);
        for col in 0..cols {
            let (first, j) = (col - col % self.m, col % self.m);
            for i in 0..=j {
                rowval.push(first + i);
                nzval.push(2.0 * cost_weight_p[(i, j)]);
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(cols, cols, colptr, rowval, nzval)
    }

    /// Fills `b` for one step (no allocation; `scratch_n`/`scratch_m` have lengths `n`/`m`).
    pub fn fill_b(
        &mut self,
        data: &StepData<'_>,
        scratch_n: &mut DVector<f64>,
        scratch_m: &mut DVector<f64>,
        b: &mut [f64],
    ) {
        let (n, m) = (self.n, self.m);
        self.free[0].copy_from(data.x0);
        data.law.extend(&mut self.free, 1, data.neighbour_sum);
        let w = data.law.weight_sum();
        for k in 0..self.horizon {
            // The law's part of u(k): w K g(k) - K s(k).
            scratch_m.gemv(w, data.gain_k, &self.free[k], 0.0);
            scratch_m.gemv(-1.0, data.gain_k, &data.neighbour_sum[k], 1.0);
            let row = self.input_row(k);
            for (i, offset) in scratch_m.iter().enumerate() {
                b[row + i] = data.u_max - offset;
                b[row + m + i] = data.u_max + offset;
            }
        }
        for k in 1..self.horizon {
            let row = self.tube_row(k);
            b[row] = data.tube_radius;
            let offsets = self.free[k].iter().zip(data.tube_centre[k].iter());
            for (slot, (free, centre)) in b[row + 1..row + 1 + n].iter_mut().zip(offsets) {
                *slot = free - centre;
            }
        }
        let row = self.terminal_row();
        b[row] = data.terminal_radius;
        scratch_n.gemv(1.0, &self.s_factor_t, &self.free[self.horizon], 0.0);
        let offsets = scratch_n.iter().zip(data.terminal_centre.iter());
        for (slot, (free, centre)) in b[row + 1..row + 1 + n].iter_mut().zip(offsets) {
            *slot = free - centre;
        }
    }

    /// Copies `c(0..N)` out of the solver's primal solution.
    pub fn read_inputs(&self, z: &[f64], c: &mut [DVector<f64>]) {
        for (k, slot) in c.iter_mut().enumerate().take(self.horizon) {
            slot.copy_from_slice(&z[k * self.m..(k + 1) * self.m]);
        }
    }
}
