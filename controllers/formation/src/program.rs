//! The condensed QP of one formation agent, built once: the decision is the acceleration plan
//! `U = [u(0); ...; u(N-1)]` (`u(l)` in `R^axes`), the Hessian and the box `|U|_inf <= u_max` are
//! fixed, and each step only changes the linear term `q` (`DefaultSolver::update_q`).
//!
//! Per axis, from `(p0, v0)`: `p(k) = p0 + k T v0 + sum_{l<k} T^2 (k - l - 1/2) u(l)` and
//! `v(k) = v0 + sum_{l<k} T u(l)`, so with weights `w_p`, `w_v` on the position and velocity
//! errors against targets `p*(k)`, `v*(k)`, the cost is `1/2 U' P U + q' U + const` with
//! `P = 2 (sum_k w_p G_p(k)' G_p(k) + w_v G_v(k)' G_v(k) + r I)` (the same for every axis) and
//! `q = 2 sum_k (w_p G_p(k)' (p_free(k) - p*(k)) + w_v G_v(k)' (v_free(k) - v*(k)))`.

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use kind::ControllerError;
use msgs::agent_to_coordinator::SolveStatus;
use numerics::sparse::Triplets;

/// The weights of the cost, summed over the agent's neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// `w_p = q sum_j a_ij`.
    pub position: f64,
    /// `w_v = s sum_j a_ij + g`.
    pub velocity: f64,
    /// `r`.
    pub input: f64,
}

/// The solver and what it is rebuilt from each step.
pub struct Program {
    axes: usize,
    horizon: usize,
    dt: f64,
    weights: Weights,
    solver: DefaultSolver<f64>,
    /// `q`, refilled every step.
    linear: Vec<f64>,
}

impl std::fmt::Debug for Program {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Program")
            .field("axes", &self.axes)
            .field("horizon", &self.horizon)
            .field("weights", &self.weights)
            .finish_non_exhaustive()
    }
}

/// `G_p(k)[l]`: how much `u(l)` moves `p(k)` (one axis).
fn position_gain(k: usize, l: usize, dt: f64) -> f64 {
    if l < k {
        dt * dt * (k - l) as f64 - 0.5 * dt * dt
    } else {
        0.0
    }
}

/// `G_v(k)[l]`: how much `u(l)` moves `v(k)` (one axis).
fn velocity_gain(k: usize, l: usize, dt: f64) -> f64 {
    if l < k {
        dt
    } else {
        0.0
    }
}

impl Program {
    pub fn new(
        (axes, horizon, dt): (usize, usize, f64),
        weights: Weights,
        u_max: f64,
    ) -> Result<Self, ControllerError> {
        let variables = axes * horizon;
        let mut hessian = Triplets::default();
        for l in 0..horizon {
            for m in l..horizon {
                let h = Self::hessian_entry((l, m), (horizon, dt), weights);
                for axis in 0..axes {
                    hessian.push(l * axes + axis, m * axes + axis, 2.0 * h);
                }
            }
        }
        let hessian = hessian.into_csc(variables, variables);
        // U <= u_max and -U <= u_max.
        let mut box_rows = Triplets::default();
        box_rows.push_identity(0, 0, variables, 1.0);
        box_rows.push_identity(variables, 0, variables, -1.0);
        let box_rows = box_rows.into_csc(2 * variables, variables);
        let settings = DefaultSettings {
            verbose: false,
            // Off so that `update_q` is accepted.
            presolve_enable: false,
            input_sparse_dropzeros: false,
            ..DefaultSettings::default()
        };
        let linear = vec![0.0; variables];
        let bound = vec![u_max; 2 * variables];
        let cones = [SupportedConeT::NonnegativeConeT(2 * variables)];
        let solver = DefaultSolver::new(&hessian, &linear, &box_rows, &bound, &cones, settings)
            .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(ControllerError::SolverSetup(
                "the solver does not accept data updates".into(),
            ));
        }
        Ok(Self {
            axes,
            horizon,
            dt,
            weights,
            solver,
            linear,
        })
    }

    /// `H[l][m] = sum_k (w_p G_p(k)[l] G_p(k)[m] + w_v G_v(k)[l] G_v(k)[m]) + r [l = m]`.
    fn hessian_entry((l, m): (usize, usize), (horizon, dt): (usize, f64), w: Weights) -> f64 {
        let tracking: f64 = (1..=horizon)
            .map(|k| {
                w.position * position_gain(k, l, dt) * position_gain(k, m, dt)
                    + w.velocity * velocity_gain(k, l, dt) * velocity_gain(k, m, dt)
            })
            .sum();
        tracking + if l == m { w.input } else { 0.0 }
    }

    /// Lets the next solves take at most `remaining` (`None`: no limit), the step's compute
    /// budget left (`kind::StepContext::remaining`); Clarabel then stops with `MaxTime`.
    pub fn limit_time(
        &mut self,
        remaining: Option<std::time::Duration>,
    ) -> Result<(), ControllerError> {
        numerics::time_limit::set(&mut self.solver, remaining).map_err(ControllerError::SolverSetup)
    }

    /// Solves for the plan that brings the free response `(p_free, v_free)` to the targets
    /// `(p*, v*)`; each slice holds `N` rows of `axes` numbers, row `k - 1` for `k = 1..=N`.
    /// The plan, row `l` for `u(l)`, goes to `plan` when the solver's answer is usable.
    pub fn solve(
        &mut self,
        errors: (&[f64], &[f64]),
        plan: &mut [f64],
    ) -> Result<SolveStatus, ControllerError> {
        let (position_error, velocity_error) = errors;
        let (axes, dt, w) = (self.axes, self.dt, self.weights);
        for l in 0..self.horizon {
            for axis in 0..axes {
                let gradient: f64 = (1..=self.horizon)
                    .map(|k| {
                        let row = (k - 1) * axes + axis;
                        w.position * position_gain(k, l, dt) * position_error[row]
                            + w.velocity * velocity_gain(k, l, dt) * velocity_error[row]
                    })
                    .sum();
                self.linear[l * axes + axis] = 2.0 * gradient;
            }
        }
        self.solver
            .update_q(&self.linear)
            .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
        self.solver.solve();
        let status = numerics::status::from_clarabel(self.solver.solution.status);
        let x = &self.solver.solution.x;
        if !status.is_usable() {
            return Ok(status);
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Ok(SolveStatus::NumericalError);
        }
        plan.copy_from_slice(x);
        Ok(status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::advance;

    const DT: f64 = 0.5;
    const HORIZON: usize = 4;
    const WEIGHTS: Weights = Weights {
        position: 2.0,
        velocity: 1.5,
        input: 0.1,
    };

    /// The cost of `plan` on one axis, by simulating the double integrator: the free response
    /// from `(p0, v0)` is `(p0 + k T v0, v0)`, so with targets `p* = p_free - e_p` (and alike
    /// for `v`) the errors are the simulated states minus those targets.
    fn simulated_cost(plan: &[f64], (p0, v0): (f64, f64), errors: (&[f64], &[f64])) -> f64 {
        let (mut p, mut v) = (p0, v0);
        let mut cost = 0.0;
        for (l, a) in plan.iter().enumerate() {
            (p, v) = advance(p, v, *a, DT);
            let k = l + 1;
            let p_target = p0 + k as f64 * DT * v0 - errors.0[l];
            let v_target = v0 - errors.1[l];
            cost += WEIGHTS.position * (p - p_target).powi(2)
                + WEIGHTS.velocity * (v - v_target).powi(2)
                + WEIGHTS.input * a * a;
        }
        cost
    }

    #[test]
    fn the_unconstrained_plan_minimises_the_simulated_cost() {
        let mut program = Program::new((1, HORIZON, DT), WEIGHTS, 1e3).expect("builds");
        let errors = ([1.0, 0.7, -0.2, 0.4], [0.3, -0.5, 0.1, 0.0]);
        let mut plan = [0.0; HORIZON];
        let status = program
            .solve((&errors.0, &errors.1), &mut plan)
            .expect("solves");
        assert!(status.is_usable(), "{status:?}");
        let start = (1.2, -0.4);
        let best = simulated_cost(&plan, start, (&errors.0, &errors.1));
        for i in 0..HORIZON {
            for step in [-1e-3, 1e-3] {
                let mut moved = plan;
                moved[i] += step;
                let cost = simulated_cost(&moved, start, (&errors.0, &errors.1));
                assert!(cost > best, "u({i}) {step:+}: {cost} <= {best}");
            }
        }
    }

    #[test]
    fn a_tight_bound_holds_and_binds() {
        let u_max = 0.05;
        let mut program = Program::new((2, HORIZON, DT), WEIGHTS, u_max).expect("builds");
        // Far from the targets on both axes: the unconstrained plan would exceed the bound.
        let errors: Vec<f64> = (0..2 * HORIZON)
            .map(|i| if i % 2 == 0 { 5.0 } else { -5.0 })
            .collect();
        let mut plan = [0.0; 2 * HORIZON];
        let status = program
            .solve((&errors, &errors), &mut plan)
            .expect("solves");
        assert!(status.is_usable(), "{status:?}");
        let largest = plan.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        assert!(largest <= u_max * (1.0 + 1e-6), "{largest}");
        assert!(
            largest >= u_max * (1.0 - 1e-6),
            "the bound should bind: {largest}"
        );
        // Positive errors (ahead of the target) brake, negative ones push.
        assert!(plan[0] < 0.0 && plan[1] > 0.0, "{plan:?}");
    }
}
