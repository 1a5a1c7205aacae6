//! Layout of problem (4.16) as a Clarabel conic program
//! `min 1/2 z' P z  s.t.  A z + slack = b, slack in cones`.
//!
//! Sparse formulation: `z = [c(0..N-1), x(1..N)]`, dynamics as equality constraints
//! `x(k+1) = (A + w B K) x(k) + B c(k) - B K s(k)` with `s(k) = sum_j a_ij x_hat_j(k)` and
//! `w = sum_j a_ij`. Row blocks, in order:
//! 1. dynamics, `N n` rows, zero cone;
//! 2. inputs `|u(k)| <= u_max` with `u(k) = K (w x(k) - s(k)) + c(k)`, `2 m N` rows, nonnegative;
//! 3. tube (4.16e) `||x(k) - x_hat_i(k)|| <= eta`, `k = 1..N-1` (`k = 0` is data), one
//!    second-order cone of dimension `n + 1` each;
//! 4. terminal set (4.14), one second-order cone of dimension `n + 1` (see [`terminal_ball`]).
//!
//! `P`, `q` and the sparsity of `A` are fixed; `A`'s values depend affinely on `w` only, so they
//! are stored as `base + w * slope`. Everything that changes from step to step lives in `b`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector};
use numerics::sparse::Triplets;

use super::assumed::PredesignedLaw;
use super::linalg::Dims;

/// Index arithmetic of the decision vector and the constraint rows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct QpLayout {
    n: usize,
    m: usize,
    horizon: usize,
}

/// Model matrices that enter the constraint matrix.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ConstraintModel<'a> {
    pub a: &'a DMatrix<f64>,
    pub b: &'a DMatrix<f64>,
    pub gain_k: &'a DMatrix<f64>,
    /// `L^T` with `S = L L^T`.
    pub s_factor_t: &'a DMatrix<f64>,
}

/// Per-step data that fills `b`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepData<'a> {
    /// Measured `x(t) = x(0|t)`.
    pub x0: &'a DVector<f64>,
    /// `s(k)`, `k = 0..=N` at least.
    pub neighbour_sum: &'a [DVector<f64>],
    /// Own tube centre `x_hat_i(k)`, `k = 0..N` at least.
    pub tube_centre: &'a [DVector<f64>],
    pub law: &'a PredesignedLaw,
    pub gain_k: &'a DMatrix<f64>,
    pub u_max: f64,
    pub tube_radius: f64,
    pub terminal_radius: f64,
    /// `L^T s(N) / (2 w)`.
    pub terminal_centre: &'a DVector<f64>,
}

/// Constraint-matrix values as an affine function of the weight sum `w`.
#[derive(Debug, Clone)]
pub(crate) struct AffineConstraintValues {
    base: Vec<f64>,
    slope: Vec<f64>,
}

impl AffineConstraintValues {
    /// Writes the nonzero values of `A(w)` into `out` (same length, no allocation).
    pub fn evaluate_into(&self, weight_sum: f64, out: &mut [f64]) {
        for ((value, base), slope) in out.iter_mut().zip(&self.base).zip(&self.slope) {
            *value = base + weight_sum * slope;
        }
    }
}

impl QpLayout {
    pub fn new(dims: Dims, horizon: usize) -> Self {
        Self {
            n: dims.n,
            m: dims.m,
            horizon,
        }
    }

    pub fn num_variables(&self) -> usize {
        self.horizon * (self.m + self.n)
    }

    /// Column of `c(k)`, `k = 0..N`.
    pub fn input_col(&self, k: usize) -> usize {
        k * self.m
    }

    /// Column of `x(k)`, `k = 1..=N`.
    fn state_col(&self, k: usize) -> usize {
        self.horizon * self.m + (k - 1) * self.n
    }

    fn dynamics_row(&self, k: usize) -> usize {
        k * self.n
    }

    /// First of the `2 m` rows of the input bound at `k` (upper bounds, then lower bounds).
    fn input_row(&self, k: usize) -> usize {
        self.horizon * self.n + 2 * self.m * k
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
        let mut cones = vec![
            SupportedConeT::ZeroConeT(self.horizon * self.n),
            SupportedConeT::NonnegativeConeT(2 * self.m * self.horizon),
        ];
        cones.extend((1..self.horizon).map(|_| SupportedConeT::SecondOrderConeT(self.n + 1)));
        cones.push(SupportedConeT::SecondOrderConeT(self.n + 1));
        cones
    }

    /// Upper triangle of the objective `1/2 z' P z` with `P = blockdiag(2 P_i)` on the `c`
    /// columns, so that the objective equals the thesis cost (4.15) `sum c' P_i c`.
    pub fn objective_matrix(&self, cost_weight_p: &DMatrix<f64>) -> CscMatrix<f64> {
        let mut triplets = Triplets::default();
        for k in 0..self.horizon {
            let col = self.input_col(k);
            for j in 0..self.m {
                for i in 0..=j {
                    triplets.push(col + i, col + j, 2.0 * cost_weight_p[(i, j)]);
                }
            }
        }
        self.assemble(triplets, self.num_variables())
    }

    /// The constraint matrix at `w = 1`, plus its values as an affine function of `w`.
    /// Every block is stored densely so the sparsity does not depend on `w` or on zeros.
    pub fn constraint_matrix(
        &self,
        model: &ConstraintModel<'_>,
    ) -> (CscMatrix<f64>, AffineConstraintValues) {
        let at_zero = self.constraint_matrix_at(model, 0.0);
        let at_one = self.constraint_matrix_at(model, 1.0);
        let slope = at_one
            .nzval
            .iter()
            .zip(&at_zero.nzval)
            .map(|(one, zero)| one - zero)
            .collect();
        let values = AffineConstraintValues {
            base: at_zero.nzval,
            slope,
        };
        (at_one, values)
    }

    fn constraint_matrix_at(&self, model: &ConstraintModel<'_>, weight_sum: f64) -> CscMatrix<f64> {
        let law = PredesignedLaw::new(model.a, model.b, model.gain_k, weight_sum);
        let mut triplets = Triplets::default();
        let (n, m) = (self.n, self.m);
        for k in 0..self.horizon {
            // x(k+1) - (A + w B K) x(k) - B c(k) = -B K s(k)   [+ (A + w B K) x(0) at k = 0]
            let row = self.dynamics_row(k);
            triplets.push_identity(row, self.state_col(k + 1), n, 1.0);
            triplets.push_block(row, self.input_col(k), model.b, -1.0);
            if k >= 1 {
                triplets.push_block(row, self.state_col(k), law.a_closed(), -1.0);
            }
            // +-(w K x(k) + c(k)) + slack = u_max +- K s(k)   [-+ w K x(0) at k = 0]
            let row = self.input_row(k);
            triplets.push_identity(row, self.input_col(k), m, 1.0);
            triplets.push_identity(row + m, self.input_col(k), m, -1.0);
            if k >= 1 {
                triplets.push_block(row, self.state_col(k), model.gain_k, weight_sum);
                triplets.push_block(row + m, self.state_col(k), model.gain_k, -weight_sum);
            }
        }
        for k in 1..self.horizon {
            // slack = (eta, x(k) - x_hat_i(k))
            triplets.push_identity(self.tube_row(k) + 1, self.state_col(k), n, -1.0);
        }
        // slack = (radius, L^T x(N) - L^T s(N) / (2 w))
        let row = self.terminal_row() + 1;
        triplets.push_block(row, self.state_col(self.horizon), model.s_factor_t, -1.0);
        self.assemble(triplets, self.num_constraints())
    }

    fn assemble(&self, triplets: Triplets, rows: usize) -> CscMatrix<f64> {
        triplets.into_csc(rows, self.num_variables())
    }

    /// Fills the right-hand side `b` for one step (no allocation; `scratch_n`/`scratch_m` have
    /// lengths `n`/`m`).
    pub fn fill_b(
        &self,
        data: &StepData<'_>,
        scratch_n: &mut DVector<f64>,
        scratch_m: &mut DVector<f64>,
        b: &mut [f64],
    ) {
        let (n, m) = (self.n, self.m);
        let w = data.law.weight_sum();
        for k in 0..self.horizon {
            let s = &data.neighbour_sum[k];
            scratch_n.gemv(-1.0, data.law.bk(), s, 0.0);
            scratch_m.gemv(1.0, data.gain_k, s, 0.0);
            if k == 0 {
                scratch_n.gemv(1.0, data.law.a_closed(), data.x0, 1.0);
                scratch_m.gemv(-w, data.gain_k, data.x0, 1.0);
            }
            let row = self.dynamics_row(k);
            b[row..row + n].copy_from_slice(scratch_n.as_slice());
            let row = self.input_row(k);
            for (i, offset) in scratch_m.iter().enumerate() {
                b[row + i] = data.u_max + offset;
                b[row + m + i] = data.u_max - offset;
            }
        }
        for k in 1..self.horizon {
            let row = self.tube_row(k);
            b[row] = data.tube_radius;
            for (slot, centre) in b[row + 1..row + 1 + n]
                .iter_mut()
                .zip(data.tube_centre[k].iter())
            {
                *slot = -centre;
            }
        }
        let row = self.terminal_row();
        b[row] = data.terminal_radius;
        for (slot, centre) in b[row + 1..row + 1 + n]
            .iter_mut()
            .zip(data.terminal_centre.iter())
        {
            *slot = -centre;
        }
    }

    /// Copies `c(0..N)` out of the solver's primal solution.
    pub fn read_inputs(&self, z: &[f64], c: &mut [DVector<f64>]) {
        for (k, slot) in c.iter_mut().enumerate().take(self.horizon) {
            let col = self.input_col(k);
            slot.copy_from_slice(&z[col..col + self.m]);
        }
    }
}

/// Terminal set (4.14) as a ball. With `S = L L^T`, `w = sum_j a_ij`, `s = sum_j a_ij x_hat_j(N)`:
/// `sum_j a_ij x' S (x - x_hat_j(N)) = w x' S x - x' S s
///   = w (||L^T x - L^T s / (2w)||^2 - s' S s / (4 w^2))`, so for `w > 0` the constraint
/// `<= eps^2 / M` is `||L^T x - centre|| <= radius` with `centre = L^T s / (2w)` and
/// `radius^2 = eps^2 / (M w) + ||centre||^2`. Writes `centre` and returns `radius`.
pub(crate) fn terminal_ball(
    s_factor_t: &DMatrix<f64>,
    neighbour_sum_at_n: &DVector<f64>,
    weight_sum: f64,
    epsilon_squared: f64,
    fleet_size: usize,
    centre: &mut DVector<f64>,
) -> f64 {
    centre.gemv(0.5 / weight_sum, s_factor_t, neighbour_sum_at_n, 0.0);
    let fleet = fleet_size as f64;
    (epsilon_squared / (fleet * weight_sum) + centre.norm_squared()).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_matrix(rng: &mut ChaCha8Rng, rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
    }

    fn random_vector(rng: &mut ChaCha8Rng, n: usize) -> DVector<f64> {
        DVector::from_fn(n, |_, _| rng.random_range(-2.0..2.0))
    }

    #[test]
    fn terminal_ball_is_the_completed_square_of_the_terminal_set() {
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        let (n, fleet, eps2) = (4, 5, 3.0);
        for _ in 0..200 {
            let root = random_matrix(&mut rng, n, n);
            let s = &root * root.transpose() + DMatrix::identity(n, n) * 0.1;
            let s_factor_t = super::super::linalg::cholesky_upper("S", &s).unwrap();
            let x = random_vector(&mut rng, n);
            let neighbours: Vec<(f64, DVector<f64>)> = (0..3)
                .map(|_| (rng.random_range(0.1..1.0), random_vector(&mut rng, n)))
                .collect();
            let w: f64 = neighbours.iter().map(|(a, _)| a).sum();
            let sum = neighbours
                .iter()
                .fold(DVector::zeros(n), |acc, (a, x_j)| acc + x_j * *a);
            // Quadratic form of (4.14), minus its bound.
            let quadratic: f64 = neighbours
                .iter()
                .map(|(a, x_j)| a * x.dot(&(&s * (&x - x_j))))
                .sum::<f64>()
                - eps2 / fleet as f64;
            let mut centre = DVector::zeros(n);
            let radius = terminal_ball(&s_factor_t, &sum, w, eps2, fleet, &mut centre);
            let cone = w * ((&s_factor_t * &x - &centre).norm_squared() - radius * radius);
            assert!(
                (quadratic - cone).abs() <= 1e-9 * (1.0 + quadratic.abs()),
                "{quadratic} vs {cone}"
            );
        }
    }

    #[test]
    fn layout_counts_rows_columns_and_cones() {
        let layout = QpLayout::new(Dims { n: 5, m: 2 }, 10);
        assert_eq!(layout.num_variables(), 70);
        assert_eq!(layout.num_constraints(), 50 + 40 + 9 * 6 + 6);
        let cone_rows: usize = layout
            .cones()
            .iter()
            .map(|cone| match cone {
                SupportedConeT::ZeroConeT(d)
                | SupportedConeT::NonnegativeConeT(d)
                | SupportedConeT::SecondOrderConeT(d) => *d,
                other => panic!("unexpected cone {other:?}"),
            })
            .sum();
        assert_eq!(cone_rows, layout.num_constraints());
    }
}
