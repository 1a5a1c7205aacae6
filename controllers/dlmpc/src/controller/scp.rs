//! Problem (5.25) by sequential convex programming.
//!
//! Decision: the `N` inputs, piecewise constant over `delta` (`S(delta)`). Each iteration
//! linearises the nominal model (5.25b) around the current plan (finite-difference Jacobians
//! of the RK4 step, condensed into sensitivities `dx_k/dtau`), keeps the quadratic tracking,
//! formation and input costs of (5.24) exact in that linearisation, replaces the collision cost
//! (5.23) by its first-order expansion (convexification), and adds a trust region. The
//! subproblem is a QP in the scaled step `z = dtau / tau_max`:
//! box `||tau||_inf <= tau_max` (5.25d) intersected with the trust region, and the stability
//! constraint (5.25e), affine in `tau(t_k)`: `g' tau_0 <= g' tau_a`. A step is accepted only if
//! the true (nonlinear) cost decreases. The first plan is the candidate of Theorem 5.1 (the
//! saturated auxiliary law first, then the previous solution shifted, the last input held), so
//! every subproblem is feasible at `z = 0`.
//!
//! The Clarabel problem is built once: the dense upper triangle of `P`, the box rows and the
//! stability row keep their sparsity; each iteration only writes `P`, `q`, `A`'s stability row
//! and `b`. (Chordal decomposition exists only with clarabel's `sdp` feature, not enabled here.)

use crate::auv::{no_current, AuvParams, AuvState, Integrator, Vec3};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use numerics::sparse::Triplets;

use kind::controller::SolveStatus;

use super::stage::{formation_residual, jacobians, quad, tracking_residual};

/// Trust-region radius in units of `tau_max`: the first step may move an input by 20 %.
const INITIAL_RADIUS: f64 = 0.2;
const MIN_RADIUS: f64 = 1e-4;
/// Steps smaller than this (in units of `tau_max`) mean convergence.
const STEP_TOLERANCE: f64 = 1e-4;

/// Fixed data of the problem.
#[derive(Debug, Clone)]
pub struct ScpConfig {
    pub model: AuvParams,
    pub substeps: u32,
    pub integrator: Integrator,
    pub dt: f64,
    pub horizon: usize,
    pub tau_max: f64,
    pub weight_formation: [f64; 6],
    pub weight_tracking: [f64; 6],
    pub weight_input: Vec3,
    /// The two state weights at the last predicted state `k = N`.
    pub weight_formation_terminal: [f64; 6],
    pub weight_tracking_terminal: [f64; 6],
    /// `(Gamma, k, R)` when the collision cost is on.
    pub collision: Option<(f64, f64, f64)>,
    /// Whether the collision cost is charged at `k = N` too.
    pub collision_at_terminal: bool,
    pub max_iterations: u32,
}

impl ScpConfig {
    /// `(tracking, formation)` weights of predicted state `k` (1..=N).
    pub fn state_weights(&self, k: usize) -> (&[f64; 6], &[f64; 6]) {
        if k == self.horizon {
            (
                &self.weight_tracking_terminal,
                &self.weight_formation_terminal,
            )
        } else {
            (&self.weight_tracking, &self.weight_formation)
        }
    }

    /// The collision cost's `(Gamma, k, R)` at predicted state `k`, if it is charged there.
    pub fn collision_at(&self, k: usize) -> Option<(f64, f64, f64)> {
        self.collision
            .filter(|_| k < self.horizon || self.collision_at_terminal)
    }

    /// One sampling period of the nominal model (5.25b).
    pub fn predict(&self, x: &AuvState, tau: &Vec3) -> AuvState {
        self.model.advance(
            self.integrator,
            x,
            tau,
            (0.0, self.dt),
            self.substeps,
            no_current,
        )
    }
}

/// One neighbour's assumed trajectory over the horizon and the desired offset `d_ij`.
#[derive(Debug, Clone)]
pub struct NeighbourPath {
    pub states: Vec<AuvState>,
    pub offset: [f64; 2],
}

/// What one step of the problem needs beyond the fixed data.
#[derive(Debug, Clone)]
pub struct StepData<'a> {
    pub x0: AuvState,
    /// `x_ir(t_k + k delta)`, k = 0..=N.
    pub reference: &'a [AuvState],
    pub neighbours: &'a [NeighbourPath],
    /// `g = R^T s` of (5.25e) and the saturated auxiliary input it is compared with.
    pub stability_gradient: Vec3,
    pub auxiliary: Vec3,
    /// The step's deadline (`kind::StepContext::deadline`): the SCP stops at the first
    /// iteration that starts after it, each subproblem gets the time left as Clarabel's
    /// `time_limit`.
    pub deadline: Option<std::time::Instant>,
}

#[derive(Debug, Clone)]
pub struct ScpResult {
    pub plan: Vec<Vec3>,
    pub cost: f64,
    pub status: SolveStatus,
    pub iterations: u32,
    /// True when a subproblem failed and the candidate (auxiliary law first) is returned.
    pub fell_back: bool,
    /// True when the deadline stopped the iterations: the best iterate is returned (it meets
    /// the box and (5.25e) like every accepted one), or the candidate if none was accepted.
    pub timed_out: bool,
}

pub struct Scp {
    config: ScpConfig,
    solver: DefaultSolver<f64>,
    p_values: Vec<f64>,
    a_values: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    sensitivities: Vec<DMatrix<f64>>,
    hessian: DMatrix<f64>,
    gradient: DVector<f64>,
}

impl Scp {
    pub fn new(config: ScpConfig) -> Result<Self, String> {
        let nv = 3 * config.horizon;
        let (p, p_values) = dense_upper(nv);
        let (a, a_values) = constraint_matrix(nv);
        let q = vec![0.0; nv];
        let b = vec![1.0; 2 * nv + 1];
        let cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(2 * nv + 1)];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            ..DefaultSettings::default()
        };
        let solver =
            DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| e.to_string())?;
        if !solver.is_data_update_allowed() {
            return Err("solver does not accept data updates".into());
        }
        Ok(Self {
            sensitivities: vec![DMatrix::zeros(6, nv); config.horizon + 1],
            hessian: DMatrix::zeros(nv, nv),
            gradient: DVector::zeros(nv),
            config,
            solver,
            p_values,
            a_values,
            q,
            b,
        })
    }

    /// The nominal trajectory `x_0..x_N` under `plan` (and `extra` more steps holding the last input).
    pub fn rollout(&self, x0: &AuvState, plan: &[Vec3], extra: usize) -> Vec<AuvState> {
        let c = &self.config;
        let mut states = Vec::with_capacity(plan.len() + extra + 1);
        states.push(*x0);
        let last = plan.last().copied().unwrap_or([0.0; 3]);
        for k in 0..plan.len() + extra {
            let tau = plan.get(k).copied().unwrap_or(last);
            let x = states[k];
            states.push(c.predict(&x, &tau));
        }
        states
    }

    /// Cost (5.24), the integral as a sum over the `N` sampling instants after `t_k`.
    pub fn cost(&self, data: &StepData<'_>, plan: &[Vec3], states: &[AuvState]) -> f64 {
        let c = &self.config;
        let mut total = 0.0;
        for k in 1..=c.horizon {
            let x = &states[k];
            let (tracking, formation) = c.state_weights(k);
            total += quad(&tracking_residual(x, &data.reference[k]), tracking);
            for n in data.neighbours {
                let xj = &n.states[k];
                total += quad(&formation_residual(x, xj, n.offset), formation);
                if let Some((gamma, smooth, radius)) = c.collision_at(k) {
                    let d = ((x[0] - xj[0]).powi(2) + (x[1] - xj[1]).powi(2)).sqrt();
                    total += gamma / (1.0 + (smooth * (d - 2.0 * radius)).exp());
                }
            }
            let tau = &plan[k - 1];
            total += (0..3)
                .map(|i| c.weight_input[i] * tau[i] * tau[i])
                .sum::<f64>();
        }
        total * c.dt
    }

    /// Runs the SCP from `candidate` (which must satisfy the box and (5.25e)).
    pub fn solve(&mut self, data: &StepData<'_>, candidate: Vec<Vec3>) -> ScpResult {
        let mut plan = candidate.clone();
        let mut states = self.rollout(&data.x0, &plan, 0);
        let mut cost = self.cost(data, &plan, &states);
        let mut radius = INITIAL_RADIUS;
        let mut status = SolveStatus::Solved;
        let mut iterations = 0;
        let (mut timed_out, mut accepted) = (false, 0u32);
        for _ in 0..self.config.max_iterations {
            if kind::controller::expired(data.deadline) {
                timed_out = true;
                break;
            }
            iterations += 1;
            self.linearise(data, &plan, &states);
            let sub = self.solve_subproblem(data, &plan, radius);
            let z = match sub {
                Ok(z) => z,
                // Only a deadline gives Clarabel a finite time limit.
                Err(SolveStatus::MaxTime) => {
                    timed_out = true;
                    break;
                }
                Err(failed) => {
                    status = failed;
                    let states = self.rollout(&data.x0, &candidate, 0);
                    let cost = self.cost(data, &candidate, &states);
                    return ScpResult {
                        plan: candidate,
                        cost,
                        status,
                        iterations,
                        fell_back: true,
                        timed_out: false,
                    };
                }
            };
            let tau_max = self.config.tau_max;
            let trial: Vec<Vec3> = plan
                .iter()
                .enumerate()
                .map(|(k, tau)| {
                    std::array::from_fn(|i| {
                        (tau[i] + tau_max * z[3 * k + i]).clamp(-tau_max, tau_max)
                    })
                })
                .collect();
            let trial_states = self.rollout(&data.x0, &trial, 0);
            let trial_cost = self.cost(data, &trial, &trial_states);
            let predicted = -(self.gradient.dot(&z) + 0.5 * z.dot(&(&self.hessian * &z)));
            let step = z.amax();
            if trial_cost.is_finite() && trial_cost < cost {
                if trial_cost <= cost - 0.75 * predicted {
                    radius = (2.0 * radius).min(1.0);
                }
                plan = trial;
                states = trial_states;
                cost = trial_cost;
                accepted += 1;
            } else {
                radius *= 0.25;
            }
            if step < STEP_TOLERANCE || radius < MIN_RADIUS {
                break;
            }
        }
        if timed_out {
            status = SolveStatus::MaxTime;
            if accepted == 0 {
                let states = self.rollout(&data.x0, &candidate, 0);
                let cost = self.cost(data, &candidate, &states);
                return ScpResult {
                    plan: candidate,
                    cost,
                    status,
                    iterations,
                    fell_back: true,
                    timed_out,
                };
            }
        }
        // The interior-point solution may exceed (5.25e) by solver tolerance (~1e-7): project
        // the first input back onto the half-space; if the box then cuts it, use the candidate.
        if !project_onto_stability(&mut plan[0], data, self.config.tau_max) {
            let states = self.rollout(&data.x0, &candidate, 0);
            let cost = self.cost(data, &candidate, &states);
            return ScpResult {
                plan: candidate,
                cost,
                status: SolveStatus::NumericalError,
                iterations,
                fell_back: true,
                timed_out,
            };
        }
        let states = self.rollout(&data.x0, &plan, 0);
        let cost = self.cost(data, &plan, &states);
        ScpResult {
            plan,
            cost,
            status,
            iterations,
            fell_back: false,
            timed_out,
        }
    }

    /// Sensitivities `dx_k / dtau` of the rollout, then the quadratic model of the cost in `z`.
    fn linearise(&mut self, data: &StepData<'_>, plan: &[Vec3], states: &[AuvState]) {
        self.propagate_sensitivities(plan, states);
        self.hessian.fill(0.0);
        self.gradient.fill(0.0);
        for (k, x) in states.iter().enumerate().skip(1) {
            let (tracking, formation) = self.config.state_weights(k);
            let (tracking, formation) = (*tracking, *formation);
            let residual = tracking_residual(x, &data.reference[k]);
            self.add_quadratic(k, &residual, &tracking);
            for n in data.neighbours {
                let residual = formation_residual(x, &n.states[k], n.offset);
                self.add_quadratic(k, &residual, &formation);
            }
        }
        self.add_input_cost(plan);
        for (k, x) in states.iter().enumerate().skip(1) {
            let Some(collision) = self.config.collision_at(k) else {
                continue;
            };
            for n in data.neighbours {
                self.add_collision_slope(k, x, &n.states[k], collision);
            }
        }
    }

    /// `S_0 = 0`, `S_{k+1} = A_k S_k + B_k E_k` (E_k selects input block k).
    fn propagate_sensitivities(&mut self, plan: &[Vec3], states: &[AuvState]) {
        self.sensitivities[0].fill(0.0);
        for (k, (x, tau)) in states.iter().zip(plan).enumerate() {
            let (a, b) = jacobians(&self.config, x, tau);
            let (done, rest) = self.sensitivities.split_at_mut(k + 1);
            let next = &mut rest[0];
            next.gemm(1.0, &a, &done[k], 0.0);
            next.view_mut((0, 3 * k), (6, 3)).copy_from(&b);
        }
    }

    /// Adds `dt ||r + S_k tau_max z||^2_W` to the quadratic model.
    fn add_quadratic(&mut self, k: usize, residual: &[f64; 6], w: &[f64; 6]) {
        let (dt, scale) = (self.config.dt, self.config.tau_max);
        let s = &self.sensitivities[k];
        let nv = s.ncols();
        for row in 0..6 {
            let weight = 2.0 * dt * w[row] * scale;
            if weight == 0.0 {
                continue;
            }
            for a in 0..nv {
                let sa = s[(row, a)];
                self.gradient[a] += weight * sa * residual[row];
                for b in 0..nv {
                    self.hessian[(a, b)] += weight * scale * sa * s[(row, b)];
                }
            }
        }
    }

    fn add_input_cost(&mut self, plan: &[Vec3]) {
        let (dt, scale, w) = (
            self.config.dt,
            self.config.tau_max,
            self.config.weight_input,
        );
        for (k, tau) in plan.iter().enumerate() {
            for (i, (&wi, &ti)) in w.iter().zip(tau).enumerate() {
                let j = 3 * k + i;
                self.hessian[(j, j)] += 2.0 * dt * wi * scale * scale;
                self.gradient[j] += 2.0 * dt * wi * ti * scale;
            }
        }
    }

    /// First-order expansion of the collision cost (5.23) between `x` and `xj` at step `k`.
    fn add_collision_slope(
        &mut self,
        k: usize,
        x: &AuvState,
        xj: &AuvState,
        (gamma, smooth, radius): (f64, f64, f64),
    ) {
        let (dx, dy) = (x[0] - xj[0], x[1] - xj[1]);
        let d = (dx * dx + dy * dy).sqrt().max(1e-9);
        let e = (smooth * (d - 2.0 * radius)).exp();
        // d/dd of Gamma / (1 + e^{k (d - 2R)}), finite for every d.
        let slope = if e.is_finite() {
            -gamma * smooth * e / ((1.0 + e) * (1.0 + e))
        } else {
            0.0
        };
        let (gx, gy) = (slope * dx / d, slope * dy / d);
        let factor = self.config.dt * self.config.tau_max;
        let s = &self.sensitivities[k];
        for (col, g) in self.gradient.iter_mut().enumerate() {
            *g += factor * (gx * s[(0, col)] + gy * s[(1, col)]);
        }
    }

    fn solve_subproblem(
        &mut self,
        data: &StepData<'_>,
        plan: &[Vec3],
        radius: f64,
    ) -> Result<DVector<f64>, SolveStatus> {
        let c = &self.config;
        let nv = 3 * c.horizon;
        let mut idx = 0;
        for col in 0..nv {
            for row in 0..=col {
                self.p_values[idx] = 0.5 * (self.hessian[(row, col)] + self.hessian[(col, row)]);
                idx += 1;
            }
        }
        self.q.copy_from_slice(self.gradient.as_slice());
        for (k, tau) in plan.iter().enumerate() {
            for (i, &t) in tau.iter().enumerate() {
                let j = 3 * k + i;
                self.b[j] = ((c.tau_max - t) / c.tau_max).clamp(0.0, radius);
                self.b[nv + j] = ((c.tau_max + t) / c.tau_max).clamp(0.0, radius);
            }
        }
        let g = data.stability_gradient;
        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        let (row, rhs) = if norm > 1e-12 {
            let unit: Vec3 = std::array::from_fn(|i| g[i] / norm);
            let slack: f64 = (0..3)
                .map(|i| unit[i] * (data.auxiliary[i] - plan[0][i]))
                .sum();
            (unit, slack / c.tau_max)
        } else {
            ([0.0; 3], 1.0)
        };
        // Column j < 3 has three entries: +1, -1, then the stability row.
        for (j, value) in row.iter().enumerate() {
            self.a_values[3 * j + 2] = *value;
        }
        self.b[2 * nv] = rhs.max(0.0);
        let update = |r: Result<(), _>| r.map_err(|_| SolveStatus::NumericalError);
        update(self.solver.update_P(&self.p_values))?;
        update(self.solver.update_q(&self.q))?;
        update(self.solver.update_A(&self.a_values))?;
        update(self.solver.update_b(&self.b))?;
        let time_left = kind::controller::remaining(data.deadline);
        numerics::time_limit::set(&mut self.solver, time_left)
            .map_err(|_| SolveStatus::NumericalError)?;
        self.solver.solve();
        let status = numerics::status::from_clarabel(self.solver.solution.status);
        if !status.is_usable() {
            return Err(status);
        }
        let z = DVector::from_column_slice(&self.solver.solution.x);
        if z.iter().all(|v| v.is_finite()) {
            Ok(z)
        } else {
            Err(SolveStatus::NumericalError)
        }
    }
}

/// Makes `g' tau <= g' tau_a` hold exactly (moving `tau` along `-g`); false if the input box
/// then undoes it.
fn project_onto_stability(tau: &mut Vec3, data: &StepData<'_>, tau_max: f64) -> bool {
    let g = data.stability_gradient;
    let norm_sq: f64 = g.iter().map(|v| v * v).sum();
    let excess: f64 = (0..3).map(|i| g[i] * (tau[i] - data.auxiliary[i])).sum();
    if excess <= 0.0 || norm_sq == 0.0 {
        return true;
    }
    for i in 0..3 {
        tau[i] = (tau[i] - g[i] * excess / norm_sq).clamp(-tau_max, tau_max);
    }
    let after: f64 = (0..3).map(|i| g[i] * (tau[i] - data.auxiliary[i])).sum();
    after <= 1e-9 * (1.0 + norm_sq.sqrt() * tau_max)
}

fn dense_upper(n: usize) -> (CscMatrix<f64>, Vec<f64>) {
    let mut upper = Triplets::default();
    for col in 0..n {
        (0..=col).for_each(|row| upper.push(row, col, 1.0));
    }
    let matrix = upper.into_csc(n, n);
    let values = matrix.nzval.clone();
    (matrix, values)
}

/// Rows `0..nv`: `z <= upper`; `nv..2nv`: `-z <= lower`; `2nv`: the stability row on `z_0`.
fn constraint_matrix(nv: usize) -> (CscMatrix<f64>, Vec<f64>) {
    let mut rows = Triplets::default();
    rows.push_identity(0, 0, nv, 1.0);
    rows.push_identity(nv, 0, nv, -1.0);
    (0..3.min(nv)).for_each(|col| rows.push(2 * nv, col, 1.0));
    let matrix = rows.into_csc(2 * nv + 1, nv);
    let values = matrix.nzval.clone();
    (matrix, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> ScpConfig {
        ScpConfig {
            model: AuvParams::FALCON,
            substeps: 5,
            integrator: Integrator::Rk4,
            dt: 0.1,
            horizon: 6,
            tau_max: 1000.0,
            weight_formation: [1e4, 1e4, 1e3, 10.0, 10.0, 10.0],
            weight_tracking: [1e4, 1e4, 1e3, 1e2, 1e2, 1e2],
            weight_input: [1e-3; 3],
            weight_formation_terminal: [1e4, 1e4, 1e3, 10.0, 10.0, 10.0],
            weight_tracking_terminal: [1e4, 1e4, 1e3, 1e2, 1e2, 1e2],
            collision: Some((1e4, 8.0, 0.25)),
            collision_at_terminal: true,
            max_iterations: 8,
        }
    }

    /// A target 1 m ahead wants full surge; (5.25e) with `g = (1, 0, 0)` and `tau_a = 200`
    /// forbids more than 200 N on the first input only. The result keeps the box, the
    /// constraint, improves on the candidate, and uses the freedom of the later inputs.
    #[test]
    fn solution_keeps_the_box_and_the_stability_constraint() {
        let mut scp = Scp::new(config()).expect("builds");
        let x0 = [0.0, 0.0, 0.0, 0.3, 0.0, 0.0];
        let reference: Vec<AuvState> = (0..=6)
            .map(|k| [1.0 + 0.05 * f64::from(k), 0.0, 0.0, 0.5, 0.0, 0.0])
            .collect();
        let neighbour = NeighbourPath {
            states: vec![[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]; 7],
            offset: [0.0, -1.0],
        };
        let data = StepData {
            x0,
            reference: &reference,
            neighbours: std::slice::from_ref(&neighbour),
            stability_gradient: [1.0, 0.0, 0.0],
            auxiliary: [200.0, 0.0, 0.0],
            deadline: None,
        };
        let candidate = vec![[200.0, 0.0, 0.0]; 6];
        let candidate_cost = scp.cost(&data, &candidate, &scp.rollout(&x0, &candidate, 0));
        let result = scp.solve(&data, candidate);
        assert!(!result.fell_back, "{:?}", result.status);
        assert!(result.cost < candidate_cost);
        assert!(result.plan.iter().flatten().all(|t| t.abs() <= 1000.0));
        assert!(result.plan[0][0] <= 200.0 + 1e-9, "{:?}", result.plan[0]);
        assert!(result.plan[1][0] > 200.0, "{:?}", result.plan[1]);
    }
}
