//! A dense box-constrained QP, `min d' H d + 2 g' d  s.t.  lower <= d <= upper` with `H`
//! positive definite, by the primal active-set method for bounds (Nocedal & Wright, *Numerical
//! Optimization*, 2nd ed., Algorithm 16.3 specialised to bounds): each iteration minimises over
//! the free variables with the others at their bounds, steps as far as the box allows, and
//! frees the bound with the most negative multiplier at a stationary point. It ends in finitely
//! many iterations at the exact minimiser (up to rounding), and it can start from the active
//! set and point of a previous solve (a search over a sequence of related problems). It is
//! written here because no permissively licensed crate offers a dense one (`quadprog` is
//! GPL-2.0).

use nalgebra::{DMatrix, DVector};

use crate::cholesky::Cholesky;

/// Bounded iterations (each frees or fixes one variable): beyond them the solve fails.
const ITERATIONS_PER_VARIABLE: usize = 4;

/// Where a variable of the box QP is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// The problem's data, its iterate and its buffers.
#[derive(Debug, Clone)]
pub struct BoxQp {
    /// `H`; only read, so the caller may rewrite it between solves.
    pub hessian: DMatrix<f64>,
    /// `g`.
    pub linear: DVector<f64>,
    pub lower: DVector<f64>,
    pub upper: DVector<f64>,
    d: DVector<f64>,
    bounds: Vec<Bound>,
    /// The free variables' system `H_FF`, factorised in place.
    system: Cholesky,
    /// The free variables, and their part of a right-hand side.
    free: Vec<usize>,
    free_rhs: Vec<f64>,
    target: DVector<f64>,
    gradient: DVector<f64>,
}

impl BoxQp {
    /// A problem in `dim` variables with `H = hessian`, `g = 0` and unbounded boxes.
    pub fn new(hessian: DMatrix<f64>) -> Self {
        let dim = hessian.nrows();
        let zeros = || DVector::zeros(dim);
        Self {
            hessian,
            linear: zeros(),
            lower: DVector::from_element(dim, f64::NEG_INFINITY),
            upper: DVector::from_element(dim, f64::INFINITY),
            d: zeros(),
            bounds: vec![Bound::Free; dim],
            system: Cholesky::zeros(dim),
            free: Vec::with_capacity(dim),
            free_rhs: vec![0.0; dim],
            target: zeros(),
            gradient: zeros(),
        }
    }

    /// Starts from the point of the box nearest to `d = 0`.
    pub fn start_nearest_zero(&mut self) {
        for i in 0..self.d.len() {
            (self.d[i], self.bounds[i]) = if self.lower[i] > 0.0 {
                (self.lower[i], Bound::Lower)
            } else if self.upper[i] < 0.0 {
                (self.upper[i], Bound::Upper)
            } else {
                (0.0, Bound::Free)
            };
        }
    }

    /// Starts from `other`'s point and active set (a problem of the same variables; the last
    /// solve of one close to this): each variable at this box's bound where `other`'s is at
    /// its own, and clamped into this box where it is free.
    pub fn start_from(&mut self, other: &BoxQp) {
        self.bounds.copy_from_slice(&other.bounds);
        for i in 0..self.d.len() {
            self.d[i] = match self.bounds[i] {
                Bound::Lower => self.lower[i],
                Bound::Upper => self.upper[i],
                // Not `clamp`, which panics on a box with `lower > upper`.
                Bound::Free => other.d[i].max(self.lower[i]).min(self.upper[i]),
            };
        }
    }

    /// Iterates from the current point and active set (the start's, or the last solve's for
    /// the same box) to the minimiser; `false` if the iterations did not end or a system could
    /// not be factorised.
    pub fn solve(&mut self) -> bool {
        for _ in 0..ITERATIONS_PER_VARIABLE * self.d.len() {
            match self.iterate() {
                Some(true) => return true,
                Some(false) => continue,
                None => return false,
            }
        }
        false
    }

    /// The current point: after a successful [`Self::solve`], the minimiser.
    pub fn solution(&self) -> &DVector<f64> {
        &self.d
    }

    /// After a successful [`Self::solve`]: `v` becomes `-H_FF^-1 v_F` on the free variables
    /// and 0 on the fixed ones, the derivative of the minimiser when `g` moves by `v` and the
    /// active set stays.
    pub fn minimiser_derivative(&mut self, v: &mut DVector<f64>) {
        for (rhs, &i) in self.free_rhs.iter_mut().zip(&self.free) {
            *rhs = -v[i];
        }
        self.system.solve(&mut self.free_rhs[..self.free.len()]);
        v.fill(0.0);
        for (&i, value) in self.free.iter().zip(&self.free_rhs) {
            v[i] = *value;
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
    /// `H_FF t_F = -g_F - H_FW d_W`, solved over the free variables alone (a smaller system with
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
        for (rhs, &i) in self.free_rhs.iter_mut().zip(&self.free) {
            *rhs = -self.linear[i];
            for j in (0..dim).filter(|&j| self.bounds[j] != Bound::Free) {
                *rhs -= hessian[j * dim + i] * self.d[j];
            }
        }
        // H is positive definite, and so is every principal submatrix; a failure here is
        // rounding in a badly conditioned H.
        if !self.system.factor() {
            return None;
        }
        self.system.solve(&mut self.free_rhs[..free_count]);
        self.target.copy_from(&self.d);
        for (&i, t) in self.free.iter().zip(&self.free_rhs) {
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
        self.gradient.copy_from(&self.linear);
        self.gradient.gemv(1.0, &self.hessian, &self.d, 1.0);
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
