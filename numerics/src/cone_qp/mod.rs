//! A dense interior-point solver for small convex cone QPs
//!
//! `min 1/2 x' P x + q' x  s.t.  G x + s = h,  s in K`,
//!
//! `K` a product of nonnegative orthants and second-order cones, `P` positive definite. It is
//! the primal-dual path-following method of CVXOPT's `coneqp` (L. Vandenberghe, *The CVXOPT
//! linear and quadratic cone program solvers*, 2010): Nesterov-Todd scaling, Mehrotra's
//! predictor-corrector, an infeasible start. Each iteration forms the reduced system
//! `P + G' W^-2 G` (dense, one rank-one term per second-order cone) and factorises it once.
//!
//! Why it exists next to Clarabel: the Chapter 4 step condensed to its 20 inputs is a problem of
//! this size. Clarabel's sparse machinery (a 240-row KKT system for the sparse form, iterative
//! refinement) costs 55-60 us per iteration on the step, and the condensed form's dense `G`
//! fills its sparse factor; an iteration here costs 15-20 us (HISTORY.md, 1.5). It does not
//! detect infeasibility: a problem it does not solve to its tolerances, within its iterations
//! and without stalling, is reported as not solved, and the caller goes to Clarabel.

mod cones;
mod rows;

use nalgebra::{DMatrix, DVector};

use crate::cholesky::Cholesky;
use crate::kernels;
use rows::ConstraintRows;

pub use cones::Cone;

/// Iterations before giving up (the Chapter 4 programs take 5-12).
const MAX_ITERATIONS: usize = 40;
/// The fraction of the longest step to the boundary that is taken.
const STEP_FRACTION: f64 = 0.99;
/// A step shorter than this, [`SHORT_STEPS`] times in a row, ends the solve as stalled: an
/// infeasible problem's iterates go on with steps of 0.3-1.5 % (measured on Example 2's), which
/// a feasible one's seldom take even once.
const SHORT_STEP: f64 = 0.05;
const SHORT_STEPS: usize = 3;

/// Stopping tolerances; the defaults are Clarabel's.
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    pub gap_abs: f64,
    pub gap_rel: f64,
    pub feasibility: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            gap_abs: 1e-8,
            gap_rel: 1e-8,
            feasibility: 1e-8,
        }
    }
}

/// Why a solve ended without an answer; the caller then solves with Clarabel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotSolved {
    /// The tolerances were not reached within `MAX_ITERATIONS`.
    IterationLimit,
    /// The steps stayed shorter than `SHORT_STEP` (`SHORT_STEPS` in a row): most often an
    /// infeasible problem.
    Stalled,
    /// The reduced system could not be factorised, or an iterate left the cones' interior.
    Numerical,
}

/// The blocks of `K`, in row order.
#[derive(Debug, Clone)]
struct Blocks {
    cones: Vec<Cone>,
    /// Where each cone's block starts.
    offsets: Vec<usize>,
}

impl Blocks {
    fn new(cones: Vec<Cone>) -> Self {
        let offsets = cones
            .iter()
            .scan(0, |row, cone| {
                let at = *row;
                *row += cone.dim();
                Some(at)
            })
            .collect();
        Self { cones, offsets }
    }

    fn rows(&self) -> usize {
        self.cones.iter().map(|c| c.dim()).sum()
    }

    /// Each block's cone, index and rows.
    fn iter(&self) -> impl Iterator<Item = (Cone, usize, std::ops::Range<usize>)> + '_ {
        self.cones
            .iter()
            .zip(&self.offsets)
            .enumerate()
            .map(|(index, (cone, &at))| (*cone, index, at..at + cone.dim()))
    }

    /// `out = f(block of u, block of v)` for every block.
    fn map2(
        &self,
        u: &DVector<f64>,
        v: &DVector<f64>,
        out: &mut DVector<f64>,
        f: impl Fn(Cone, &[f64], &[f64], &mut [f64]),
    ) {
        for (cone, _, range) in self.iter() {
            f(
                cone,
                &u.as_slice()[range.clone()],
                &v.as_slice()[range.clone()],
                &mut out.as_mut_slice()[range],
            );
        }
    }
}

/// The Nesterov-Todd scaling `W` of the current iterate, block by block.
#[derive(Debug, Clone)]
struct Scaling {
    /// Nonnegative blocks: `sqrt(s / z)`; second-order blocks: the unit vector `w_bar`.
    w: DVector<f64>,
    /// Per block (1 for nonnegative ones).
    beta: Vec<f64>,
}

impl Scaling {
    /// `out = W v`.
    fn apply(&self, blocks: &Blocks, v: &DVector<f64>, out: &mut DVector<f64>) {
        self.each_block(blocks, v, out, cones::apply_scaling);
    }

    /// `out = W^-1 v`.
    fn apply_inverse(&self, blocks: &Blocks, v: &DVector<f64>, out: &mut DVector<f64>) {
        self.each_block(blocks, v, out, cones::apply_inverse_scaling);
    }

    /// `out = f(block of w, beta, block of v)` for every block.
    fn each_block(
        &self,
        blocks: &Blocks,
        v: &DVector<f64>,
        out: &mut DVector<f64>,
        f: impl Fn(Cone, &[f64], f64, &[f64], &mut [f64]),
    ) {
        for (cone, index, range) in blocks.iter() {
            f(
                cone,
                &self.w.as_slice()[range.clone()],
                self.beta[index],
                &v.as_slice()[range.clone()],
                &mut out.as_mut_slice()[range],
            );
        }
    }
}

/// One problem's fixed data (`P`, `G`, the cones) and the solver's buffers.
#[derive(Debug, Clone)]
pub struct ConeQp {
    p: DMatrix<f64>,
    /// `G` by rows without its zeros.
    g: ConstraintRows,
    blocks: Blocks,
    /// Per block: for a second-order cone, the columns `0..lead` outside which its rows of
    /// `G` are zero, and `G_k' J G_k` over them; for a nonnegative one, nothing.
    leading: Vec<usize>,
    jordan_gram: Vec<DMatrix<f64>>,
    /// `P + G' G`, factorised once (`None` if it is not positive definite): the system of the
    /// starting point.
    start_factor: Option<Cholesky>,
    degree: f64,
    tolerances: Tolerances,
    scaling: Scaling,
    work: Work,
}

/// The iterate and the per-iteration buffers.
#[derive(Debug, Clone)]
struct Work {
    x: DVector<f64>,
    s: DVector<f64>,
    z: DVector<f64>,
    residual_x: DVector<f64>,
    residual_z: DVector<f64>,
    /// `W^-1 r_z`, for the iteration's two directions.
    scaled_residual_z: DVector<f64>,
    lambda: DVector<f64>,
    /// The reduced system, factorised in place (its lower triangle).
    reduced: Cholesky,
    dx: DVector<f64>,
    ds: DVector<f64>,
    dz: DVector<f64>,
    /// The last direction's `W^-1 ds` and `W dz`, for the corrector.
    ds_scaled: DVector<f64>,
    dz_scaled: DVector<f64>,
    /// The scaled complementarity target: `W^-1 ds + W dz = t`.
    t: DVector<f64>,
    rows_a: DVector<f64>,
    rows_b: DVector<f64>,
    cols: DVector<f64>,
}

impl ConeQp {
    /// `p`: `P` (positive definite, symmetric); `g`: `G` with one row per entry of `K`;
    /// `cones`: the blocks of `K` in row order, covering `G`'s rows.
    pub fn new(p: DMatrix<f64>, g: DMatrix<f64>, cones: Vec<Cone>, tolerances: Tolerances) -> Self {
        let blocks = Blocks::new(cones);
        assert_eq!(blocks.rows(), g.nrows(), "the cones cover G's rows");
        let sparse_g = ConstraintRows::new(&g);
        let (mut leading, mut jordan_gram) = (Vec::new(), Vec::new());
        for (cone, _, range) in blocks.iter() {
            let (lead, gram) = match cone {
                Cone::Nonnegative { .. } => (0, DMatrix::zeros(0, 0)),
                Cone::SecondOrder { dim } => {
                    let lead = sparse_g.leading_columns(range.clone());
                    let block = g.view((range.start, 0), (dim, lead));
                    let mut signed = block.clone_owned();
                    signed.rows_mut(1, dim - 1).neg_mut();
                    (lead, block.transpose() * signed)
                }
            };
            leading.push(lead);
            jordan_gram.push(gram);
        }
        let start_factor = Cholesky::of(&(&p + g.transpose() * &g));
        let degree = blocks.cones.iter().map(|c| c.degree()).sum::<usize>() as f64;
        let (cols, rows) = (g.ncols(), g.nrows());
        let scaling = Scaling {
            w: DVector::zeros(rows),
            beta: vec![1.0; blocks.cones.len()],
        };
        Self {
            p,
            g: sparse_g,
            blocks,
            leading,
            jordan_gram,
            start_factor,
            degree,
            tolerances,
            scaling,
            work: Work::new(cols, rows),
        }
    }

    /// Solves for the linear cost `q` and right-hand side `h`; the minimiser is
    /// [`Self::solution`]. Returns the iterations taken. No allocation.
    pub fn solve(&mut self, q: &DVector<f64>, h: &DVector<f64>) -> Result<usize, NotSolved> {
        self.start(q, h)?;
        self.compute_residuals(q, h);
        let mut short_steps = 0;
        for iteration in 0..MAX_ITERATIONS {
            // A Newton step of length a scales both (linear) residuals by exactly 1 - a, so
            // they are carried from step to step and only recomputed, to be sure of rounding,
            // when the carried ones meet the tolerances.
            if self.converged(q, h) {
                self.compute_residuals(q, h);
                if self.converged(q, h) {
                    return Ok(iteration);
                }
            }
            self.scale()?;
            self.factor_reduced()?;
            let mu = self.work.s.dot(&self.work.z) / self.degree;
            // Predictor: towards s o z = 0 (lambda \ (-lambda o lambda) = -lambda).
            self.work.t.copy_from(&self.work.lambda);
            self.work.t.neg_mut();
            self.direction();
            let predictor_step = self.step_to_boundary(1.0);
            let sigma = (1.0 - predictor_step).powi(3);
            self.corrector_target(sigma * mu);
            self.direction();
            let step = STEP_FRACTION * self.step_to_boundary(1.0 / STEP_FRACTION);
            short_steps = if step < SHORT_STEP {
                short_steps + 1
            } else {
                0
            };
            if short_steps == SHORT_STEPS {
                return Err(NotSolved::Stalled);
            }
            let work = &mut self.work;
            work.x.axpy(step, &work.dx, 1.0);
            work.s.axpy(step, &work.ds, 1.0);
            work.z.axpy(step, &work.dz, 1.0);
            work.residual_x *= 1.0 - step;
            work.residual_z *= 1.0 - step;
        }
        Err(NotSolved::IterationLimit)
    }

    /// The last solve's `x`.
    pub fn solution(&self) -> &DVector<f64> {
        &self.work.x
    }

    /// CVXOPT's start: the solution of `[P G'; G -I] [x; z] = [-q; h]`, then `s = h - G x`
    /// and `z = G x - h`, each moved into the interior along the cones' identity if needed.
    fn start(&mut self, q: &DVector<f64>, h: &DVector<f64>) -> Result<(), NotSolved> {
        let factor = self.start_factor.as_ref().ok_or(NotSolved::Numerical)?;
        let work = &mut self.work;
        work.x.fill(0.0);
        self.g.add_transpose_mul(1.0, h, &mut work.x);
        work.x.axpy(-1.0, q, 1.0);
        factor.solve(work.x.as_mut_slice());
        work.s.copy_from(h);
        self.g.mul_into(-1.0, &work.x, 1.0, &mut work.s);
        work.z.copy_from(&work.s);
        work.z.neg_mut();
        for vector in [&mut work.s, &mut work.z] {
            let outside = self
                .blocks
                .iter()
                .map(|(cone, _, range)| cones::distance_outside(cone, &vector.as_slice()[range]))
                .fold(f64::NEG_INFINITY, f64::max);
            if outside >= 0.0 {
                for (cone, _, range) in self.blocks.iter() {
                    cones::add_identity(cone, &mut vector.as_mut_slice()[range], 1.0 + outside);
                }
            }
        }
        Ok(())
    }

    /// Writes the residuals `P x + q + G' z` and `G x + s - h`.
    fn compute_residuals(&mut self, q: &DVector<f64>, h: &DVector<f64>) {
        let work = &mut self.work;
        work.residual_x.gemv(1.0, &self.p, &work.x, 0.0);
        work.residual_x += q;
        self.g.add_transpose_mul(1.0, &work.z, &mut work.residual_x);
        for ((r, s), h) in work.residual_z.iter_mut().zip(work.s.iter()).zip(h.iter()) {
            *r = s - h;
        }
        self.g.mul_into(1.0, &work.x, 1.0, &mut work.residual_z);
    }

    /// Whether the iterate meets the tolerances with the residuals as they stand (Clarabel's
    /// criteria: feasibility relative to the data and the iterate, the duality gap absolute or
    /// relative to the objective).
    fn converged(&mut self, q: &DVector<f64>, h: &DVector<f64>) -> bool {
        let work = &mut self.work;
        work.cols.gemv(1.0, &self.p, &work.x, 0.0);
        let (x, s, z) = (work.x.as_slice(), work.s.as_slice(), work.z.as_slice());
        let quadratic = kernels::dot(x, work.cols.as_slice());
        let primal_cost = 0.5 * quadratic + kernels::dot(q.as_slice(), x);
        let dual_cost = -0.5 * quadratic - kernels::dot(h.as_slice(), z);
        let gap = (primal_cost - dual_cost).abs().max(kernels::dot(s, z));
        let tol = &self.tolerances;
        let gap_met = gap <= tol.gap_abs
            || gap <= tol.gap_rel * primal_cost.abs().min(dual_cost.abs()).max(1.0);
        let x_max = kernels::amax(x);
        let primal_scale = 1.0 + kernels::amax(h.as_slice()) + x_max + kernels::amax(s);
        let dual_scale = 1.0 + kernels::amax(q.as_slice()) + x_max + kernels::amax(z);
        gap_met
            && kernels::amax(work.residual_z.as_slice()) <= tol.feasibility * primal_scale
            && kernels::amax(work.residual_x.as_slice()) <= tol.feasibility * dual_scale
    }

    /// The Nesterov-Todd scaling of the current `s, z`, `lambda = W z` and `W^-1 r_z`.
    fn scale(&mut self) -> Result<(), NotSolved> {
        let work = &mut self.work;
        for (cone, index, range) in self.blocks.iter() {
            self.scaling.beta[index] = cones::nt_scaling(
                cone,
                &work.s.as_slice()[range.clone()],
                &work.z.as_slice()[range.clone()],
                &mut self.scaling.w.as_mut_slice()[range],
            )
            .ok_or(NotSolved::Numerical)?;
        }
        self.scaling.apply(&self.blocks, &work.z, &mut work.lambda);
        // Both directions of the iteration start from it.
        self.scaling
            .apply_inverse(&self.blocks, &work.residual_z, &mut work.scaled_residual_z);
        Ok(())
    }

    /// Forms and factorises `P + G' W^-2 G`: `z_i / s_i` times each nonnegative row's outer
    /// product, and per second-order cone `(2 a a' - G_k' J G_k) / beta^2`, `a = G_k' J w`.
    fn factor_reduced(&mut self) -> Result<(), NotSolved> {
        let work = &mut self.work;
        let n = self.p.nrows();
        let reduced = work.reduced.matrix_mut();
        reduced.copy_from_slice(self.p.as_slice());
        // Only the lower triangle is formed: the factorisation reads no other.
        for (cone, index, range) in self.blocks.iter() {
            let w = &self.scaling.w;
            match cone {
                Cone::Nonnegative { .. } => {
                    for r in range {
                        let weight = 1.0 / (w[r] * w[r]);
                        let (first, values) = self.g.span(r);
                        if let &[value] = values {
                            // A bound's row: one diagonal entry.
                            reduced[first * n + first] += weight * value * value;
                            continue;
                        }
                        for (j, gj) in values.iter().enumerate() {
                            let at = (first + j) * n + first;
                            let column = &mut reduced[at + j..at + values.len()];
                            kernels::axpy(weight * gj, &values[j..], column);
                        }
                    }
                }
                Cone::SecondOrder { .. } => {
                    let lead = self.leading[index];
                    let a = &mut work.cols.as_mut_slice()[..lead];
                    a.fill(0.0);
                    for r in range.clone() {
                        let jw = if r == range.start { w[r] } else { -w[r] };
                        let (first, values) = self.g.span(r);
                        kernels::axpy(jw, values, &mut a[first..first + values.len()]);
                    }
                    // + (2 a a' - G_k' J G_k) / beta^2, column by column.
                    let inverse_beta_squared = self.scaling.beta[index].powi(-2);
                    let gram = self.jordan_gram[index].as_slice();
                    for j in 0..lead {
                        let column = &mut reduced[j * n + j..j * n + lead];
                        let scale = 2.0 * inverse_beta_squared * a[j];
                        let gram_column = &gram[j * lead + j..(j + 1) * lead];
                        for ((entry, a_i), g_ij) in column.iter_mut().zip(&a[j..]).zip(gram_column)
                        {
                            *entry += scale * a_i - inverse_beta_squared * g_ij;
                        }
                    }
                }
            }
        }
        if work.reduced.factor() {
            Ok(())
        } else {
            Err(NotSolved::Numerical)
        }
    }

    /// The Newton direction for the residuals `-r_x`, `-r_z` and the scaled complementarity
    /// target `t`, with the reduced system `H` factorised:
    /// `dx = H^-1 (-r_x + G' W^-1 (-W^-1 r_z - t))`, `W dz = W^-1 (G dx + r_z) + t`,
    /// `W^-1 ds = t - W dz`.
    fn direction(&mut self) {
        let (blocks, scaling, work) = (&self.blocks, &self.scaling, &mut self.work);
        work.rows_b.copy_from(&work.scaled_residual_z);
        work.rows_b.neg_mut();
        work.rows_b -= &work.t;
        scaling.apply_inverse(blocks, &work.rows_b, &mut work.rows_a);
        work.dx.copy_from(&work.residual_x);
        work.dx.neg_mut();
        self.g.add_transpose_mul(1.0, &work.rows_a, &mut work.dx);
        work.reduced.solve(work.dx.as_mut_slice());
        work.rows_a.copy_from(&work.residual_z);
        self.g.mul_into(1.0, &work.dx, 1.0, &mut work.rows_a);
        scaling.apply_inverse(blocks, &work.rows_a, &mut work.dz_scaled);
        work.dz_scaled += &work.t;
        scaling.apply_inverse(blocks, &work.dz_scaled, &mut work.dz);
        work.ds_scaled.copy_from(&work.t);
        work.ds_scaled -= &work.dz_scaled;
        scaling.apply(blocks, &work.ds_scaled, &mut work.ds);
    }

    /// Mehrotra's target: `lambda o t = -lambda o lambda - (W^-1 ds) o (W dz) + sigma mu e`
    /// with the predictor's direction.
    fn corrector_target(&mut self, sigma_mu: f64) {
        let (blocks, work) = (&self.blocks, &mut self.work);
        blocks.map2(
            &work.ds_scaled,
            &work.dz_scaled,
            &mut work.rows_a,
            cones::product,
        );
        work.rows_a.neg_mut();
        for (cone, _, range) in blocks.iter() {
            cones::add_identity(cone, &mut work.rows_a.as_mut_slice()[range], sigma_mu);
        }
        blocks.map2(&work.lambda, &work.rows_a, &mut work.t, cones::divide);
        work.t -= &work.lambda;
    }

    /// The longest step (up to `limit`) along the direction that keeps `s` and `z` in `K`.
    fn step_to_boundary(&self, limit: f64) -> f64 {
        let work = &self.work;
        self.blocks.iter().fold(limit, |step, (cone, _, range)| {
            let s = cones::step_length(
                cone,
                &work.s.as_slice()[range.clone()],
                &work.ds.as_slice()[range.clone()],
                step,
            );
            cones::step_length(
                cone,
                &work.z.as_slice()[range.clone()],
                &work.dz.as_slice()[range],
                s,
            )
        })
    }
}

impl Work {
    fn new(cols: usize, rows: usize) -> Self {
        let (c, r) = (|| DVector::zeros(cols), || DVector::zeros(rows));
        Self {
            x: c(),
            s: r(),
            z: r(),
            residual_x: c(),
            residual_z: r(),
            scaled_residual_z: r(),
            lambda: r(),
            reduced: Cholesky::zeros(cols),
            dx: c(),
            ds: r(),
            dz: r(),
            ds_scaled: r(),
            dz_scaled: r(),
            t: r(),
            rows_a: r(),
            rows_b: r(),
            cols: c(),
        }
    }
}

#[cfg(test)]
mod tests;
