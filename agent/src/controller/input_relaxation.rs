//! The second exact shortcut of the Chapter 4 step, for the steps where the predesigned law
//! alone breaks the input bound. Problem (4.16) without its two cones (tube (4.16e), terminal
//! set (4.14)) is a QP in the inputs alone. With `u(k) = K (w x(k) - s(k)) + c(k)` and the
//! dynamics, the inputs are `u = G c + h`: `h` are the law's own inputs (`c = 0`) and `G` is
//! unit lower block-triangular, `G(k, j) = w K Phi^(k-1-j) B` with `Phi = A + w B K`, fixed by
//! `w`. In `d = u - h` the relaxation reads
//!
//! `min d' M d  s.t.  -u_max - h <= d <= u_max - h`,  `M = G^-T P_bar G^-1`
//!
//! (`P_bar = diag(P, ..., P)`), a box-constrained QP with a positive definite `M`. If its
//! minimiser, rolled out, also satisfies the tube and the terminal set, it is the minimiser of
//! (4.16): the relaxation's optimum is then feasible for the smaller set, and the cost is
//! strictly convex. The controller checks exactly that and otherwise calls Clarabel.
//!
//! The box QP is solved by the primal active-set method for bounds (Nocedal & Wright,
//! *Numerical Optimization*, 2nd ed., Algorithm 16.3 specialised to bounds): each iteration
//! minimises over the free variables with the others at their bounds, steps as far as the box
//! allows, and frees the bound with the most negative multiplier at a stationary point. It
//! ends in finitely many iterations at the exact minimiser (up to rounding). It is written
//! here because no permissively licensed crate offers a dense one (`quadprog` is GPL-2.0) and
//! Clarabel's interior-point method, built for the conic problem, is what it saves.

use nalgebra::{DMatrix, DVector};

use super::cholesky::Cholesky;

/// Bounded iterations (each frees or fixes one variable): beyond them the step goes to Clarabel.
const ITERATIONS_PER_VARIABLE: usize = 4;

/// Where a variable of the box QP is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// The relaxation of one agent's (4.16) for one weight sum, with its solver's buffers.
#[derive(Debug, Clone)]
pub(crate) struct InputRelaxation {
    m: usize,
    /// `G^-1`: maps `d = u - h` to the stacked `c`.
    g_inverse: DMatrix<f64>,
    /// `M = G^-T P_bar G^-1`.
    hessian: DMatrix<f64>,
    /// The free variables' system `M_FF`, factorised in place.
    system: Cholesky,
    /// The free variables, and their part of the target.
    free: Vec<usize>,
    free_target: Vec<f64>,
    d: DVector<f64>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    target: DVector<f64>,
    gradient: DVector<f64>,
    c: DVector<f64>,
    bounds: Vec<Bound>,
}

/// The model matrices the relaxation is built from.
pub(crate) struct RelaxationModel<'a> {
    pub b: &'a DMatrix<f64>,
    pub gain_k: &'a DMatrix<f64>,
    pub cost_weight_p: &'a DMatrix<f64>,
    /// `A + w B K`.
    pub a_closed: &'a DMatrix<f64>,
    pub weight_sum: f64,
    pub horizon: usize,
}

impl InputRelaxation {
    pub fn new(model: &RelaxationModel<'_>) -> Self {
        let m = model.b.ncols();
        let dim = m * model.horizon;
        let g = input_map(model);
        // G is unit lower triangular (its diagonal is the identity's, written above nothing
        // else), so the triangular solve cannot meet a zero pivot, whatever the model.
        let g_inverse = g
            .solve_lower_triangular(&DMatrix::identity(dim, dim))
            .expect("a unit lower triangular matrix is invertible");
        let mut p_bar = DMatrix::zeros(dim, dim);
        for k in 0..model.horizon {
            p_bar
                .view_mut((k * m, k * m), (m, m))
                .copy_from(model.cost_weight_p);
        }
        let hessian = g_inverse.transpose() * p_bar * &g_inverse;
        // Symmetric by construction; made exactly so, as the factorisation reads one triangle.
        let hessian = (&hessian + hessian.transpose()) * 0.5;
        let zeros = || DVector::zeros(dim);
        Self {
            m,
            g_inverse,
            hessian,
            system: Cholesky::zeros(dim),
            free: Vec::with_capacity(dim),
            free_target: vec![0.0; dim],
            d: zeros(),
            lower: zeros(),
            upper: zeros(),
            target: zeros(),
            gradient: zeros(),
            c: zeros(),
            bounds: vec![Bound::Free; dim],
        }
    }

    /// Minimises the relaxation for the law's inputs `law_inputs` (`h`, one per step of the
    /// horizon) and writes the minimiser's `c` into `plan_c`. `false` when the active-set
    /// iterations did not end (the caller then solves the full problem).
    pub fn solve(
        &mut self,
        law_inputs: &[DVector<f64>],
        u_max: f64,
        plan_c: &mut [DVector<f64>],
    ) -> bool {
        self.start(law_inputs, u_max);
        let limit = ITERATIONS_PER_VARIABLE * self.d.len();
        let mut solved = false;
        for _ in 0..limit {
            match self.iterate() {
                Some(true) => solved = true,
                Some(false) => continue,
                None => {}
            }
            break;
        }
        if solved {
            let d = std::mem::take(&mut self.d);
            self.write_plan(&d, plan_c);
            self.d = d;
        }
        solved
    }

    /// `M = G^-T P_bar G^-1`: the cost (4.15) as a quadratic form in `d = u - h`.
    pub fn hessian(&self) -> &DMatrix<f64> {
        &self.hessian
    }

    /// The `c` sequence of the inputs `u = h + d` into `plan_c`.
    pub fn write_plan(&mut self, d: &DVector<f64>, plan_c: &mut [DVector<f64>]) {
        self.c.gemv(1.0, &self.g_inverse, d, 0.0);
        for (k, c) in plan_c.iter_mut().enumerate() {
            c.copy_from(&self.c.rows(k * self.m, self.m));
        }
    }

    /// Bounds of `d` from `h`, and the feasible start nearest to `d = 0` (the law).
    fn start(&mut self, law_inputs: &[DVector<f64>], u_max: f64) {
        for (k, h) in law_inputs.iter().enumerate() {
            for (i, h_i) in h.iter().enumerate() {
                let index = k * self.m + i;
                self.lower[index] = -u_max - h_i;
                self.upper[index] = u_max - h_i;
                (self.d[index], self.bounds[index]) = if self.lower[index] > 0.0 {
                    (self.lower[index], Bound::Lower)
                } else if self.upper[index] < 0.0 {
                    (self.upper[index], Bound::Upper)
                } else {
                    (0.0, Bound::Free)
                };
            }
        }
    }

    /// One active-set iteration: `Some(true)` at the minimiser, `Some(false)` after a step or a
    /// freed bound, `None` if the reduced system could not be factorised.
    fn iterate(&mut self) -> Option<bool> {
        self.minimise_over_free()?;
        let (step, blocking) = self.longest_step();
        for i in 0..self.d.len() {
            if self.bounds[i] == Bound::Free {
                self.d[i] += step * (self.target[i] - self.d[i]);
            }
        }
        if let Some((i, bound)) = blocking {
            self.d[i] = match bound {
                Bound::Lower => self.lower[i],
                _ => self.upper[i],
            };
            self.bounds[i] = bound;
            return Some(false);
        }
        Some(self.free_worst_bound())
    }

    /// `target`: the minimiser over the free variables with the fixed ones where they are,
    /// `M_FF t_F = -M_FW d_W`, solved over the free variables alone (a smaller system with
    /// each bound that is fixed).
    fn minimise_over_free(&mut self) -> Option<()> {
        let dim = self.d.len();
        self.free.clear();
        self.free
            .extend((0..dim).filter(|&i| self.bounds[i] == Bound::Free));
        let free_count = self.free.len();
        let hessian = self.hessian.as_slice();
        self.system.resize(free_count);
        let system = self.system.matrix_mut();
        for (column, &j) in system.chunks_exact_mut(free_count.max(1)).zip(&self.free) {
            let hessian_column = &hessian[j * dim..(j + 1) * dim];
            for (entry, &i) in column.iter_mut().zip(&self.free) {
                *entry = hessian_column[i];
            }
        }
        for (rhs, &i) in self.free_target.iter_mut().zip(&self.free) {
            *rhs = 0.0;
            for j in (0..dim).filter(|&j| self.bounds[j] != Bound::Free) {
                *rhs -= hessian[j * dim + i] * self.d[j];
            }
        }
        // M is positive definite, and so is every principal submatrix; a failure here is
        // rounding in a badly conditioned M, and the step goes to Clarabel.
        if !self.system.factor() {
            return None;
        }
        self.system.solve(&mut self.free_target[..free_count]);
        self.target.copy_from(&self.d);
        for (&i, t) in self.free.iter().zip(&self.free_target) {
            self.target[i] = *t;
        }
        Some(())
    }

    /// The largest step in `[0, 1]` from `d` towards `target` that stays in the box, and the
    /// bound that stops it (if it is shorter than 1).
    fn longest_step(&self) -> (f64, Option<(usize, Bound)>) {
        let mut step = 1.0;
        let mut blocking = None;
        for i in 0..self.d.len() {
            if self.bounds[i] != Bound::Free {
                continue;
            }
            let direction = self.target[i] - self.d[i];
            let (room, bound) = if direction > 0.0 {
                (self.upper[i] - self.d[i], Bound::Upper)
            } else if direction < 0.0 {
                (self.lower[i] - self.d[i], Bound::Lower)
            } else {
                continue;
            };
            let limit = (room / direction).max(0.0);
            if limit < step {
                step = limit;
                blocking = Some((i, bound));
            }
        }
        (step, blocking)
    }

    /// At a minimiser over the free variables: frees the fixed variable whose multiplier has
    /// the wrong sign (the most negative one). `true` when there is none: the KKT conditions
    /// hold and `d` is the minimiser.
    fn free_worst_bound(&mut self) -> bool {
        self.gradient.gemv(1.0, &self.hessian, &self.d, 0.0);
        // Rounding in the gradient is relative to its size.
        let tolerance = 1e-12 * (1.0 + self.gradient.amax());
        let mut worst: Option<(usize, f64)> = None;
        for (i, bound) in self.bounds.iter().enumerate() {
            let multiplier = match bound {
                Bound::Free => continue,
                Bound::Lower => self.gradient[i],
                Bound::Upper => -self.gradient[i],
            };
            if multiplier < -tolerance && worst.is_none_or(|(_, w)| multiplier < w) {
                worst = Some((i, multiplier));
            }
        }
        match worst {
            Some((i, _)) => {
                self.bounds[i] = Bound::Free;
                false
            }
            None => true,
        }
    }
}

/// `G`: the stacked inputs' dependence on the stacked `c` (`u = G c + h`).
fn input_map(model: &RelaxationModel<'_>) -> DMatrix<f64> {
    let m = model.b.ncols();
    let horizon = model.horizon;
    let dim = m * horizon;
    let mut g = DMatrix::identity(dim, dim);
    // power = Phi^(k-1-j) B, for k - 1 - j = 0, 1, ...
    let mut power = model.b.clone();
    let wk = model.gain_k * model.weight_sum;
    for lag in 1..horizon {
        let block = &wk * &power;
        for j in 0..horizon - lag {
            let k = j + lag;
            g.view_mut((k * m, j * m), (m, m)).copy_from(&block);
        }
        power = model.a_closed * power;
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small relaxation with a made-up model: the box QP's KKT conditions at its answer, and
    /// `u = G c + h` inside the bounds.
    #[test]
    fn the_box_qp_answer_satisfies_the_kkt_conditions() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
        let gain_k = DMatrix::from_row_slice(1, 2, &[-0.8, -1.2]);
        let weight_sum = 2.0;
        let a_closed = &a + &b * &gain_k * weight_sum;
        let p = DMatrix::from_row_slice(1, 1, &[1.0]);
        let model = RelaxationModel {
            b: &b,
            gain_k: &gain_k,
            cost_weight_p: &p,
            a_closed: &a_closed,
            weight_sum,
            horizon: 6,
        };
        let mut relaxation = InputRelaxation::new(&model);
        let h: Vec<DVector<f64>> = [1.5, -0.9, 0.4, 0.2, -0.1, 0.05]
            .iter()
            .map(|v| DVector::from_element(1, *v))
            .collect();
        let mut plan_c = vec![DVector::zeros(1); 6];
        assert!(relaxation.solve(&h, 0.5, &mut plan_c));
        let g = input_map(&model);
        let c = DVector::from_iterator(6, plan_c.iter().map(|c| c[0]));
        let u = &g * &c + DVector::from_iterator(6, h.iter().map(|h| h[0]));
        assert!(u.amax() <= 0.5 + 1e-12, "inputs {u}");
        // Stationarity with signed multipliers: the gradient in d points out of the box where a
        // bound is active and vanishes elsewhere.
        let d = &u - DVector::from_iterator(6, h.iter().map(|h| h[0]));
        let gradient = &relaxation.hessian * &d;
        for i in 0..6 {
            if (u[i] - 0.5).abs() < 1e-12 {
                assert!(gradient[i] <= 1e-10, "upper bound {i}: {gradient}");
            } else if (u[i] + 0.5).abs() < 1e-12 {
                assert!(gradient[i] >= -1e-10, "lower bound {i}: {gradient}");
            } else {
                assert!(gradient[i].abs() <= 1e-10, "free {i}: {gradient}");
            }
        }
        assert!(
            (u[0] - 0.5).abs() < 1e-12,
            "the law's first input is beyond the bound"
        );
    }
}
