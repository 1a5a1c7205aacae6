//! The exact shortcut of the Chapter 4 step: when the predesigned law alone (`c = 0`) satisfies
//! every constraint of (4.16), it is the problem's unique optimum, because the cost (4.15)
//! `sum_k c(k)' P c(k)` is positive definite in `c` (`P` is checked positive definite on load)
//! and zero only at `c = 0`. Checking that takes one roll-out of the law and no solver. When
//! only the input bound fails, the law's inputs are what [`super::input_relaxation`] starts from.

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

/// Which constraints of (4.16) the law alone (`c = 0`) meets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LawVerdict {
    /// All of them: `c = 0` is the optimum.
    Feasible,
    /// Not the input bound (the cones are not checked then).
    InputsBeyondBound,
    /// The input bound, but not the tube or the terminal set.
    ConesViolated,
}

impl LawCheck<'_> {
    /// Rolls the law out from `states[0]` into `states[1..=N]` (`N = states.len() - 1`), its
    /// inputs into `law_inputs[0..N]`, and says which constraints that prediction satisfies,
    /// exactly as the conic program states them (no tolerance: `Feasible` means `c = 0` is
    /// feasible, hence optimal). No allocation (`scratch_n`: length `n`).
    pub fn check(
        &self,
        states: &mut [DVector<f64>],
        law_inputs: &mut [DVector<f64>],
        scratch_n: &mut DVector<f64>,
    ) -> LawVerdict {
        let horizon = states.len() - 1;
        self.law.extend(states, 1, self.neighbour_sum);
        let w = self.law.weight_sum();
        let mut inputs_within = true;
        for (k, u) in law_inputs.iter_mut().enumerate().take(horizon) {
            u.gemv(w, self.gain_k, &states[k], 0.0);
            u.gemv(-1.0, self.gain_k, &self.neighbour_sum[k], 1.0);
            inputs_within &= u.amax() <= self.u_max;
        }
        if !inputs_within {
            LawVerdict::InputsBeyondBound
        } else if self.cones_hold(states, scratch_n) {
            LawVerdict::Feasible
        } else {
            LawVerdict::ConesViolated
        }
    }

    /// Whether the prediction `states[0..=N]` lies in the tube (4.16e), `k = 1..N-1`, and ends
    /// in the terminal set (4.14), exactly as the conic program states them.
    pub fn cones_hold(&self, states: &[DVector<f64>], scratch_n: &mut DVector<f64>) -> bool {
        let horizon = states.len() - 1;
        let in_tube =
            |k: usize| states[k].metric_distance(&self.tube_centre[k]) <= self.tube_radius;
        if !(1..horizon).all(in_tube) {
            return false;
        }
        scratch_n.gemv(1.0, self.s_factor_t, &states[horizon], 0.0);
        *scratch_n -= self.terminal_centre;
        scratch_n.norm() <= self.terminal_radius
    }
}
