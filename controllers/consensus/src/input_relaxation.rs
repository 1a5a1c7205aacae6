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
//! strictly convex. The controller checks exactly that and otherwise goes on to the condensed
//! problem ([`super::condensed_cones`]).
//!
//! The box QP is solved by the exact active-set method of [`super::box_qp`]; Clarabel's
//! interior-point method, built for the conic problem, is what it saves.

use nalgebra::{DMatrix, DVector};

use super::box_qp::BoxQp;

/// The relaxation of one agent's (4.16) for one weight sum, with its solver.
#[derive(Debug, Clone)]
pub(crate) struct InputRelaxation {
    m: usize,
    /// `G^-1`: maps `d = u - h` to the stacked `c`.
    g_inverse: DMatrix<f64>,
    /// The box QP in `d`, with `H = M = G^-T P_bar G^-1` and `g = 0`.
    box_qp: BoxQp,
    c: DVector<f64>,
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
        Self {
            m,
            g_inverse,
            box_qp: BoxQp::new(hessian),
            c: DVector::zeros(dim),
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
        self.set_bounds(law_inputs, u_max);
        self.box_qp.start_nearest_zero();
        let solved = self.box_qp.solve();
        if solved {
            plan_of(
                &self.g_inverse,
                self.m,
                self.box_qp.solution(),
                &mut self.c,
                plan_c,
            );
        }
        solved
    }

    /// The box QP of the last [`Self::solve`], at its minimiser when that returned `true`.
    pub fn box_qp(&self) -> &BoxQp {
        &self.box_qp
    }

    /// `M = G^-T P_bar G^-1`: the cost (4.15) as a quadratic form in `d = u - h`.
    pub fn hessian(&self) -> &DMatrix<f64> {
        &self.box_qp.hessian
    }

    /// The `c` sequence of the inputs `u = h + d` into `plan_c`.
    pub fn write_plan(&mut self, d: &DVector<f64>, plan_c: &mut [DVector<f64>]) {
        plan_of(&self.g_inverse, self.m, d, &mut self.c, plan_c);
    }

    /// The bounds of `d` from `h`: `-u_max - h <= d <= u_max - h`.
    fn set_bounds(&mut self, law_inputs: &[DVector<f64>], u_max: f64) {
        for (k, h) in law_inputs.iter().enumerate() {
            for (i, h_i) in h.iter().enumerate() {
                let index = k * self.m + i;
                self.box_qp.lower[index] = -u_max - h_i;
                self.box_qp.upper[index] = u_max - h_i;
            }
        }
    }
}

/// `c = G^-1 d` (in `c`), one step's `m` entries into each of `plan_c`.
fn plan_of(
    g_inverse: &DMatrix<f64>,
    m: usize,
    d: &DVector<f64>,
    c: &mut DVector<f64>,
    plan_c: &mut [DVector<f64>],
) {
    c.gemv(1.0, g_inverse, d, 0.0);
    for (k, step_c) in plan_c.iter_mut().enumerate() {
        step_c.copy_from(&c.rows(k * m, m));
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
        let gradient = relaxation.hessian() * &d;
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
