//! The third shortcut of the Chapter 4 step, for the steps where (4.16) has no solution: a
//! proof that the terminal set (4.14) cannot be reached with inputs inside the bound, which makes
//! the whole problem infeasible without asking Clarabel (whose interior-point method takes
//! longest exactly on infeasible problems, to build its own certificate).
//!
//! The inputs are `u = h + d`, `h` the law's own inputs; the dynamics `x(k+1) = A x(k) + B u(k)`
//! give `x(N) = x_law(N) + sum_j A^(N-1-j) B d(j)`, so the terminal condition
//! `||L^T x(N) - centre|| <= r` reads `||W d + e|| <= r` with `W = L^T [A^(N-1) B ... B]`
//! (fixed by the model) and `e = L^T x_law(N) - centre`. The input bound is the box
//! `-u_max - h <= d <= u_max - h`. For every `y`, `||z||^2 >= 2 y'z - ||y||^2`, hence over the box
//!
//! `||W d + e||^2 >= 2 y'e - ||y||^2 + 2 sum_i min(g_i lo_i, g_i hi_i)`,  `g = W' y`,
//!
//! a lower bound that needs no optimality of `y` (weak duality). When it exceeds `r^2` no input
//! sequence within the bound reaches the terminal set, whatever the tube does: the problem is
//! infeasible. `y` is taken at `W d + e` for the `d` of a few projected-gradient steps on the
//! box, where the bound is tight (zero duality gap at the minimiser). When the bound does not
//! prove it, nothing is concluded and Clarabel decides.

use nalgebra::{DMatrix, DVector};

/// Projected-gradient steps tried before giving the step to Clarabel.
const MAX_STEPS: usize = 200;
/// How often the lower bound is evaluated during the steps.
const CHECK_EVERY: usize = 10;
/// Relative margin of the proof over rounding (the bound is computed in floating point).
const MARGIN: f64 = 1e-9;

/// The terminal-set reach test of one agent's (4.16), with its buffers.
#[derive(Debug, Clone)]
pub(crate) struct TerminalReach {
    /// `W = L^T [A^(N-1) B, ..., A B, B]`, `n x N m`.
    w: DMatrix<f64>,
    /// `1 / (2 lambda_max(W' W))`: the gradient step of `||W d + e||^2`.
    step: f64,
    d: DVector<f64>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    residual: DVector<f64>,
    gradient: DVector<f64>,
}

impl TerminalReach {
    /// `a`, `b`: the model; `s_factor_t`: `L^T`; `horizon`: `N`.
    pub fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        s_factor_t: &DMatrix<f64>,
        horizon: usize,
    ) -> Self {
        let m = b.ncols();
        let mut w = DMatrix::zeros(s_factor_t.nrows(), horizon * m);
        // Column block j is L^T A^(N-1-j) B: built from the last block backwards.
        let mut power_b = b.clone();
        for j in (0..horizon).rev() {
            w.view_mut((0, j * m), (s_factor_t.nrows(), m))
                .copy_from(&(s_factor_t * &power_b));
            power_b = a * power_b;
        }
        let largest = (&w * w.transpose())
            .symmetric_eigenvalues()
            .max()
            .max(f64::MIN_POSITIVE);
        let len = horizon * m;
        Self {
            step: 1.0 / (2.0 * largest),
            w,
            d: DVector::zeros(len),
            lower: DVector::zeros(len),
            upper: DVector::zeros(len),
            residual: DVector::zeros(s_factor_t.nrows()),
            gradient: DVector::zeros(len),
        }
    }

    /// Whether no input sequence within `u_max` brings `L^T x(N)` within `radius` of its
    /// centre, proven by the lower bound above. `law_inputs`: `h(0..N)`; `offset`:
    /// `e = L^T x_law(N) - centre`. `false` means "not proven", not "reachable". No allocation.
    pub fn proves_unreachable(
        &mut self,
        law_inputs: &[DVector<f64>],
        u_max: f64,
        offset: &DVector<f64>,
        radius: f64,
    ) -> bool {
        let m = law_inputs.first().map_or(0, |u| u.len());
        for (k, h) in law_inputs.iter().enumerate().take(self.d.len() / m.max(1)) {
            for i in 0..m {
                self.lower[k * m + i] = -u_max - h[i];
                self.upper[k * m + i] = u_max - h[i];
            }
        }
        // Start at the point of the box nearest to d = 0 (the law itself, clamped).
        for i in 0..self.d.len() {
            self.d[i] = 0.0f64.clamp(self.lower[i], self.upper[i]);
        }
        let target = radius * radius * (1.0 + MARGIN) + f64::MIN_POSITIVE;
        for iteration in 0..MAX_STEPS {
            self.residual.copy_from(offset);
            self.residual.gemv(1.0, &self.w, &self.d, 1.0);
            if self.residual.norm_squared() <= radius * radius {
                // This d reaches the terminal set: nothing to prove.
                return false;
            }
            self.gradient.gemv_tr(1.0, &self.w, &self.residual, 0.0);
            if iteration % CHECK_EVERY == 0 && self.lower_bound(offset) > target {
                return true;
            }
            for i in 0..self.d.len() {
                let moved = self.d[i] - 2.0 * self.step * self.gradient[i];
                self.d[i] = moved.clamp(self.lower[i], self.upper[i]);
            }
        }
        false
    }

    /// `2 y'e - ||y||^2 + 2 sum_i min(g_i lo_i, g_i hi_i)` at `y = residual`, `g = gradient`
    /// (`= W' y`, computed by the caller).
    fn lower_bound(&self, offset: &DVector<f64>) -> f64 {
        let y = &self.residual;
        let box_term: f64 = (0..self.gradient.len())
            .map(|i| {
                let g = self.gradient[i];
                (g * self.lower[i]).min(g * self.upper[i])
            })
            .sum();
        2.0 * y.dot(offset) - y.norm_squared() + 2.0 * box_term
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A double integrator, two steps: `x(2)` is reachable within a ball around the origin of
    /// the position only if the inputs can push hard enough.
    fn reach() -> TerminalReach {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.5, 1.0]);
        TerminalReach::new(&a, &b, &DMatrix::identity(2, 2), 2)
    }

    #[test]
    fn a_target_out_of_reach_is_proven_and_one_within_reach_is_not() {
        let mut reach = reach();
        let h = [DVector::zeros(1), DVector::zeros(1)];
        // With |u| <= 1 over two steps x(2) - x_law(2) = [1.5 d0 + 0.5 d1, d0 + d1] moves at
        // most 2 in position; a target 10 away cannot be reached, one 1 away can.
        let far = DVector::from_vec(vec![10.0, 0.0]);
        assert!(reach.proves_unreachable(&h, 1.0, &far, 0.5));
        let near = DVector::from_vec(vec![1.0, 0.0]);
        assert!(!reach.proves_unreachable(&h, 1.0, &near, 0.5));
    }

    #[test]
    fn the_bound_never_exceeds_the_true_minimum() {
        let mut reach = reach();
        let h = [DVector::from_vec(vec![0.3]), DVector::from_vec(vec![-0.2])];
        // Brute force over the box: the smallest distance of x(2) from the target.
        let e = DVector::from_vec(vec![2.4, -1.1]);
        let (lo, hi) = (|k: usize| -1.0 - h[k][0], |k: usize| 1.0 - h[k][0]);
        let mut best = f64::INFINITY;
        for i in 0..=400 {
            for j in 0..=400 {
                let d0 = lo(0) + (hi(0) - lo(0)) * f64::from(i) / 400.0;
                let d1 = lo(1) + (hi(1) - lo(1)) * f64::from(j) / 400.0;
                let z = [e[0] + 1.5 * d0 + 0.5 * d1, e[1] + d0 + d1];
                best = best.min(z[0] * z[0] + z[1] * z[1]);
            }
        }
        // Just above the true distance: never proven; clearly below it: proven.
        let distance = best.sqrt();
        assert!(!reach.proves_unreachable(&h, 1.0, &e, distance * 1.001));
        assert!(reach.proves_unreachable(&h, 1.0, &e, distance * 0.98));
    }
}
