//! The exact shortcut of the Chapter 4 step: when the predesigned law alone (`c = 0`) satisfies
//! every constraint of (4.16), it is the problem's unique optimum, because the cost (4.15)
//! `sum_k c(k)' P c(k)` is positive definite in `c` (`P` is checked positive definite on load)
//! and zero only at `c = 0`. Checking that takes one roll-out of the law and no solver.

use nalgebra::{DMatrix, DVector};

use super::assumed::PredesignedLaw;

/// The constraints of (4.16) at one step, with the law's prediction to check against them.
pub(crate) struct LawCheck<'a> {
    pub law: &'a PredesignedLaw,
    pub gain_k: &'a DMatrix<f64>,
    /// `L^T` with `S = L L^T`.
    pub s_factor_t: &'a DMatrix<f64>,
    /// `s(k)`, `k = 0..=N` at least.
    pub neighbour_sum: &'a [DVector<f64>],
    /// Own tube centre, `k = 0..N` at least.
    pub tube_centre: &'a [DVector<f64>],
    pub u_max: f64,
    pub tube_radius: f64,
    pub terminal_centre: &'a DVector<f64>,
    pub terminal_radius: f64,
}

impl LawCheck<'_> {
    /// Rolls the law out from `states[0]` into `states[1..=N]` (`N = states.len() - 1`) and says
    /// whether that prediction satisfies the input bounds, the tube (4.16e) and the terminal set
    /// (4.14) exactly as the conic program states them (no tolerance: a `true` means `c = 0` is
    /// feasible, hence optimal). No allocation (`scratch_n`, `scratch_m`: lengths `n`, `m`).
    pub fn holds(
        &self,
        states: &mut [DVector<f64>],
        scratch_n: &mut DVector<f64>,
        scratch_m: &mut DVector<f64>,
    ) -> bool {
        let horizon = states.len() - 1;
        self.law.extend(states, 1, self.neighbour_sum);
        let w = self.law.weight_sum();
        let inputs_within = (0..horizon).all(|k| {
            scratch_m.gemv(w, self.gain_k, &states[k], 0.0);
            scratch_m.gemv(-1.0, self.gain_k, &self.neighbour_sum[k], 1.0);
            scratch_m.amax() <= self.u_max
        });
        let in_tube =
            |k: usize| states[k].metric_distance(&self.tube_centre[k]) <= self.tube_radius;
        if !inputs_within || !(1..horizon).all(in_tube) {
            return false;
        }
        scratch_n.gemv(1.0, self.s_factor_t, &states[horizon], 0.0);
        *scratch_n -= self.terminal_centre;
        scratch_n.norm() <= self.terminal_radius
    }
}
