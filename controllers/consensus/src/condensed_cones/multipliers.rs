//! The condensed (4.16) over the bounds and a few of its cones, by a search for the cones'
//! multipliers: what [`super::super::terminal_multiplier`] does for the terminal cone alone,
//! for the steps whose optimum touches tube cones as well (about one in seven of the 100-agent
//! fleet's condensed steps, HISTORY.md 1.8). Its answer satisfies the KKT conditions of the
//! program over the bounds and those cones; when it ends without one, the caller solves the
//! interior-point programs instead.
//!
//! For multipliers `mu_j >= 0` of the squared cones `||e_j + T_j d||^2 <= r_j^2`, the box QP
//!
//! `d(mu) = argmin over the box of  d' (M + sum mu_j T_j'T_j) d + 2 sum mu_j (T_j'e_j)' d`
//!
//! minimises the Lagrangian over the box. The dual function
//! `q(mu) = d' M d + sum mu_j (rho_j^2 - r_j^2)` (`rho_j = ||e_j + T_j d(mu)||`) is concave, and
//! `d(mu)` at its maximiser over `mu >= 0` is the optimum: each cone is on its radius with a
//! positive multiplier or inside it with a zero one. The maximiser is found by Newton's method
//! on `psi_j = 1 / rho_j - 1 / r_j = 0` (the form in which one cone's equation is close to
//! linear, as in the terminal search) over the cones that have a positive multiplier and the
//! one missed most, projected on `mu >= 0`; a step is kept only if it does not lower `q`, else
//! it is halved. The Jacobian comes from the box QP's factor: on its active set
//! `d'(mu_k) = -H_FF^-1 [T_k'(e_k + T_k d)]_F`.

use nalgebra::{DMatrix, DVector};

use super::super::box_qp::BoxQp;
use super::super::cholesky::Cholesky;
use super::super::terminal_multiplier::SearchFailed;
use super::{included_cones, Layout};

/// `rho_j` within this of `r_j` (relative to `max(1, r_j)`) counts as on the cone: well inside
/// the interior-point method's feasibility tolerance (1e-8), as in the terminal search.
const RADIUS_TOLERANCE: f64 = 1e-10;
/// Box QPs before giving up (the caller then solves the programs).
const MAX_EVALUATIONS: usize = 40;
/// Halvings of a Newton step that lowers the dual function before giving up.
const MAX_HALVINGS: usize = 8;
/// A multiplier beyond this times its cone's scale `tr(M) / tr(T_j'T_j)` means the cones are
/// out of reach within the box (or nearly so).
const LARGEST_MULTIPLIER: f64 = 1e12;

/// One cone of the layout: its fixed data and this solve's values.
#[derive(Debug, Clone)]
struct ConeTerm {
    /// `T_j`.
    map: DMatrix<f64>,
    /// `T_j'T_j`.
    gram: DMatrix<f64>,
    /// `tr(M) / tr(T_j'T_j)`.
    scale: f64,
    /// `e_j`, `r_j` and `T_j'e_j` of this solve.
    offset: DVector<f64>,
    radius: f64,
    linear: DVector<f64>,
    multiplier: f64,
    /// The multiplier before the step being tried.
    base: f64,
    /// `e_j + T_j d` and its norm `rho_j`.
    value: DVector<f64>,
    rho: f64,
    /// `d'(mu_j)`.
    direction: DVector<f64>,
}

impl ConeTerm {
    /// The cone's part of the KKT conditions: on the cone with a positive multiplier, or in it
    /// with a zero one.
    fn is_on_or_in(&self) -> bool {
        let tolerance = RADIUS_TOLERANCE * self.radius.max(1.0);
        if self.multiplier > 0.0 {
            (self.rho - self.radius).abs() <= tolerance
        } else {
            self.rho <= self.radius + tolerance
        }
    }

    /// How far `d` misses the cone, relative to its radius.
    fn miss(&self) -> f64 {
        self.rho / self.radius - 1.0
    }
}

/// The search's fixed data and buffers, for every cone of a [`Layout`].
#[derive(Debug, Clone)]
pub(crate) struct ConeMultipliers {
    hessian: DMatrix<f64>,
    layout: Layout,
    cones: Vec<ConeTerm>,
    box_qp: BoxQp,
    /// The cones in the Newton system, its matrix (see [`Self::newton_step`]) and its step.
    working: Vec<usize>,
    system: Cholesky,
    step: Vec<f64>,
    /// `M d`.
    scratch: DVector<f64>,
    /// `T_j d'(mu_k)`.
    scratch_cone: DVector<f64>,
}

impl ConeMultipliers {
    /// `hessian`: `M`; `g` and `layout`: the condensed program's `G` (`s = h - G d`), whose
    /// cone `j`'s rows below its `t` row are `-T_j`.
    pub fn new(hessian: &DMatrix<f64>, g: &DMatrix<f64>, layout: Layout) -> Self {
        let (dim, n) = (hessian.nrows(), layout.cone_dim - 1);
        let cones = (0..layout.cones)
            .map(|j| {
                let map = -g.rows(layout.cone_start(j) + 1, n);
                let gram = map.transpose() * &map;
                ConeTerm {
                    scale: hessian.trace() / gram.trace().max(f64::MIN_POSITIVE),
                    map,
                    gram,
                    offset: DVector::zeros(n),
                    radius: 0.0,
                    linear: DVector::zeros(dim),
                    multiplier: 0.0,
                    base: 0.0,
                    value: DVector::zeros(n),
                    rho: 0.0,
                    direction: DVector::zeros(dim),
                }
            })
            .collect();
        Self {
            hessian: hessian.clone(),
            layout,
            cones,
            box_qp: BoxQp::new(hessian.clone()),
            working: Vec::with_capacity(layout.cones),
            system: Cholesky::zeros(layout.cones),
            step: vec![0.0; layout.cones],
            scratch: DVector::zeros(dim),
            scratch_cone: DVector::zeros(n),
        }
    }

    /// A new problem: `start`'s box, point and active set (the terminal search's last box
    /// QP, whose minimiser is this search's first), the cones' offsets and radii from `h`
    /// (cone `j`'s `t` row holds `r_j`, the rows below it `e_j`), every multiplier zero.
    pub fn begin(&mut self, start: &BoxQp, h: &DVector<f64>) {
        self.box_qp.lower.copy_from(&start.lower);
        self.box_qp.upper.copy_from(&start.upper);
        self.box_qp.start_from(start);
        let n = self.layout.cone_dim - 1;
        for (j, cone) in self.cones.iter_mut().enumerate() {
            let start = self.layout.cone_start(j);
            cone.radius = h[start];
            cone.offset.copy_from(&h.rows(start + 1, n));
            cone.linear.gemv_tr(1.0, &cone.map, &cone.offset, 0.0);
            cone.multiplier = 0.0;
        }
    }

    /// Starts cone `cone`'s multiplier at `multiplier` (another search's answer).
    pub fn start_at(&mut self, cone: usize, multiplier: f64) {
        self.cones[cone].multiplier = multiplier.max(0.0);
    }

    /// Searches from the current multipliers over the cones `included` (the others keep
    /// theirs, zero after [`Self::begin`]); returns the box QPs solved. The minimiser is
    /// [`Self::solution`]; the cones not included are for the caller to check.
    pub fn solve(&mut self, included: &[bool]) -> Result<usize, SearchFailed> {
        if included_cones(included).any(|j| self.cones[j].radius <= 0.0) {
            return Err(SearchFailed::Unbounded);
        }
        let mut dual = self.evaluate(included)?;
        let mut evaluations = 1;
        loop {
            if included_cones(included).all(|j| self.cones[j].is_on_or_in()) {
                return Ok(evaluations);
            }
            self.newton_step(included)?;
            dual = self.step_along(included, dual, &mut evaluations)?;
        }
    }

    /// Moves the working cones' multipliers along [`Self::newton_step`]'s `step`, halving it
    /// until the dual function does not fall; returns its new value.
    fn step_along(
        &mut self,
        included: &[bool],
        dual: f64,
        evaluations: &mut usize,
    ) -> Result<f64, SearchFailed> {
        for &j in &self.working {
            self.cones[j].base = self.cones[j].multiplier;
        }
        let mut fraction = 1.0;
        for _ in 0..=MAX_HALVINGS {
            for &j in &self.working {
                let cone = &mut self.cones[j];
                let moved = (cone.base + fraction * self.step[j]).max(0.0);
                if moved > LARGEST_MULTIPLIER * cone.scale {
                    return Err(SearchFailed::Unbounded);
                }
                cone.multiplier = moved;
            }
            if *evaluations == MAX_EVALUATIONS {
                return Err(SearchFailed::Evaluations);
            }
            *evaluations += 1;
            let trial = self.evaluate(included)?;
            // The dual function is flat to rounding near its maximiser.
            if trial >= dual - 1e-12 * (1.0 + dual.abs()) {
                return Ok(trial);
            }
            fraction *= 0.5;
        }
        Err(SearchFailed::Stalled)
    }

    /// The last solve's minimiser.
    pub fn solution(&self) -> &DVector<f64> {
        self.box_qp.solution()
    }

    /// `d(mu)` from the last one's active set, the cones' values; returns `q(mu)`.
    fn evaluate(&mut self, included: &[bool]) -> Result<f64, SearchFailed> {
        let box_qp = &mut self.box_qp;
        box_qp.hessian.copy_from(&self.hessian);
        box_qp.linear.fill(0.0);
        for j in included_cones(included) {
            let cone = &self.cones[j];
            if cone.multiplier > 0.0 {
                let entries = box_qp.hessian.as_mut_slice().iter_mut();
                for (entry, gram) in entries.zip(cone.gram.as_slice()) {
                    *entry += cone.multiplier * gram;
                }
                box_qp.linear.axpy(cone.multiplier, &cone.linear, 1.0);
            }
        }
        if !box_qp.solve() {
            return Err(SearchFailed::BoxQp);
        }
        let d = box_qp.solution();
        self.scratch.gemv(1.0, &self.hessian, d, 0.0);
        let mut dual = d.dot(&self.scratch);
        for j in included_cones(included) {
            let cone = &mut self.cones[j];
            cone.value.copy_from(&cone.offset);
            cone.value.gemv(1.0, &cone.map, d, 1.0);
            cone.rho = cone.value.norm();
            dual += cone.multiplier * (cone.rho * cone.rho - cone.radius * cone.radius);
        }
        Ok(dual)
    }

    /// Newton's step on `psi` over the working cones into `step` (indexed by cone).
    fn newton_step(&mut self, included: &[bool]) -> Result<(), SearchFailed> {
        self.working.clear();
        let working = included_cones(included).filter(|&j| self.cones[j].multiplier > 0.0);
        self.working.extend(working);
        // Of the missed cones with a zero multiplier only the most missed joins (as in
        // Goldfarb and Idnani's dual method): the others are often met once it is, and each
        // cone in the system needs free variables to move it.
        let most_missed = included_cones(included)
            .filter(|&j| self.cones[j].multiplier == 0.0 && !self.cones[j].is_on_or_in())
            .max_by(|&i, &k| self.cones[i].miss().total_cmp(&self.cones[k].miss()));
        if let Some(j) = most_missed {
            let at = self.working.partition_point(|&w| w < j);
            self.working.insert(at, j);
        }
        for &k in &self.working {
            let cone = &mut self.cones[k];
            cone.direction.gemv_tr(1.0, &cone.map, &cone.value, 0.0);
            self.box_qp.minimiser_derivative(&mut cone.direction);
        }
        let size = self.working.len();
        // psi_j's slope in mu_k is -(1 / rho_j^3) (e_j + T_j d)' T_j d'(mu_k)
        // = (1 / rho_j^3) w_j' H_FF^-1 w_k (w_k = [T_k'(e_k + T_k d)]_F): J = D P with
        // D = diag(1 / rho_j^3) and P = W' H_FF^-1 W symmetric positive semidefinite (minus
        // half the dual function's Hessian). So J step = -psi is P step = -rho^3 psi, solved
        // by P's Cholesky factor; a singular P fails.
        self.system.resize(size);
        let system = self.system.matrix_mut();
        for (row, &j) in self.working.iter().enumerate() {
            let cone = &self.cones[j];
            for (column, &k) in self.working.iter().enumerate() {
                self.scratch_cone
                    .gemv(1.0, &cone.map, &self.cones[k].direction, 0.0);
                system[row + size * column] = -cone.value.dot(&self.scratch_cone);
            }
            let rho_cubed = cone.rho * cone.rho * cone.rho;
            self.step[row] = -rho_cubed * (1.0 / cone.rho - 1.0 / cone.radius);
        }
        if !self.system.factor() {
            return Err(SearchFailed::Stalled);
        }
        self.system.solve(&mut self.step[..size]);
        // From the working cones' order to the cones' indices (highest first: `j >= row`).
        for row in (0..size).rev() {
            self.step[self.working[row]] = self.step[row];
        }
        Ok(())
    }
}
