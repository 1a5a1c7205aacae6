//! The condensed (4.16) with the terminal cone as its only cone, by a search for the cone's
//! multiplier. Of the 100-agent fleet's condensed steps, about four in five have the terminal
//! cone alone active at the optimum (HISTORY.md, 1.6); for them this replaces an
//! interior-point method by a few box QPs.
//!
//! `min d' M d  s.t.  lower <= d <= upper,  ||e + T d|| <= r` (`T = L^T S_N`). For a multiplier
//! `mu >= 0` of the squared cone, the box QP
//!
//! `d(mu) = argmin over the box of  d' (M + mu T'T) d + 2 mu (T'e)' d`
//!
//! minimises the Lagrangian over the box, and `rho(mu) = ||e + T d(mu)||` does not increase with
//! `mu`. If `rho(0) <= r`, `d(0)` is the answer; otherwise `d(mu*)` with `rho(mu*) = r` is: it
//! minimises the Lagrangian over the box, lies on the cone and `mu* >= 0`, the KKT conditions
//! of the convex problem. `mu*` is found by Newton's method on `psi(mu) = 1 / rho - 1 / r`,
//! which is close to linear in `mu` (as in Moré and Sorensen's trust-region solver), kept
//! inside the bracket of the `mu` tried so far by bisection. Each box QP starts from the
//! previous one's active set and point ([`super::box_qp`]), so it takes a step or two.

use nalgebra::{DMatrix, DVector};

use super::box_qp::BoxQp;

/// `rho` within this of `r` (relative to `max(1, r)`) ends the search: well inside the
/// interior-point method's feasibility tolerance (1e-8).
const RADIUS_TOLERANCE: f64 = 1e-10;
/// Box QPs before giving up (the caller then solves the program).
const MAX_EVALUATIONS: usize = 40;
/// A multiplier beyond this times its natural scale `tr(M) / tr(T'T)` means the cone is out
/// of reach within the box (or nearly so): the caller decides.
const LARGEST_MULTIPLIER: f64 = 1e12;

/// Why the search ended without an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SearchFailed {
    /// A box QP did not end (or its system could not be factorised).
    BoxQp,
    /// `MAX_EVALUATIONS` box QPs without reaching the cone's radius.
    Evaluations,
    /// The multiplier grew beyond [`LARGEST_MULTIPLIER`] times its scale (or a radius is not
    /// positive).
    Unbounded,
    /// Several cones' search: no step along Newton's direction (or none at all) keeps the
    /// dual function from falling.
    Stalled,
}

/// The search's fixed data and buffers.
#[derive(Debug, Clone)]
pub(crate) struct TerminalMultiplier {
    hessian: DMatrix<f64>,
    terminal_map: DMatrix<f64>,
    terminal_gram: DMatrix<f64>,
    /// `tr(M) / tr(T'T)`.
    scale: f64,
    box_qp: BoxQp,
    /// `T'e` of the current solve.
    terminal_linear: DVector<f64>,
    /// `e + T d`.
    value: DVector<f64>,
    /// `T'(e + T d)`, then the minimiser's derivative in `mu`.
    slope: DVector<f64>,
    /// `T` times that derivative.
    value_slope: DVector<f64>,
    /// The last solve's multiplier.
    multiplier: f64,
}

impl TerminalMultiplier {
    /// `hessian`: `M`; `terminal_map`: `T`.
    pub fn new(hessian: &DMatrix<f64>, terminal_map: DMatrix<f64>) -> Self {
        let terminal_gram = terminal_map.transpose() * &terminal_map;
        let scale = hessian.trace() / terminal_gram.trace().max(f64::MIN_POSITIVE);
        let (dim, n) = (hessian.nrows(), terminal_map.nrows());
        Self {
            hessian: hessian.clone(),
            terminal_gram,
            terminal_map,
            scale,
            box_qp: BoxQp::new(hessian.clone()),
            terminal_linear: DVector::zeros(dim),
            value: DVector::zeros(n),
            slope: DVector::zeros(dim),
            value_slope: DVector::zeros(n),
            multiplier: 0.0,
        }
    }

    /// Solves for the box `lower <= d <= upper` and the cone `||e + T d|| <= r`; returns the
    /// box QPs solved. The minimiser is [`Self::solution`]. The first box QP (`mu = 0`) starts
    /// from `start`'s point and active set if given (a box QP of the same variables).
    pub fn solve(
        &mut self,
        bounds: (&DVector<f64>, &DVector<f64>),
        e: &DVector<f64>,
        r: f64,
        start: Option<&BoxQp>,
    ) -> Result<usize, SearchFailed> {
        self.box_qp.lower.copy_from(bounds.0);
        self.box_qp.upper.copy_from(bounds.1);
        self.terminal_linear
            .gemv_tr(1.0, &self.terminal_map, e, 0.0);
        match start {
            Some(start) => self.box_qp.start_from(start),
            None => self.box_qp.start_nearest_zero(),
        }
        self.multiplier = 0.0;
        let mut rho = self.evaluate(0.0, e)?;
        let tolerance = RADIUS_TOLERANCE * r.max(1.0);
        if rho <= r + tolerance {
            return Ok(1);
        }
        let (mut low, mut high, mut mu) = (0.0_f64, f64::INFINITY, 0.0_f64);
        for evaluations in 2..=MAX_EVALUATIONS {
            mu = self.next_multiplier(mu, rho, r, (low, high));
            if mu > LARGEST_MULTIPLIER * self.scale {
                return Err(SearchFailed::Unbounded);
            }
            rho = self.evaluate(mu, e)?;
            self.multiplier = mu;
            if (rho - r).abs() <= tolerance {
                return Ok(evaluations);
            }
            if rho > r {
                low = mu;
            } else {
                high = mu;
            }
        }
        Err(SearchFailed::Evaluations)
    }

    /// The last solve's minimiser.
    pub fn solution(&self) -> &DVector<f64> {
        self.box_qp.solution()
    }

    /// The box QP of the last solve, at its minimiser.
    pub fn box_qp(&self) -> &BoxQp {
        &self.box_qp
    }

    /// The last solve's multiplier `mu`.
    pub fn multiplier(&self) -> f64 {
        self.multiplier
    }

    /// `d(mu)` from the last one's active set; returns `rho(mu)`.
    fn evaluate(&mut self, mu: f64, e: &DVector<f64>) -> Result<f64, SearchFailed> {
        let box_qp = &mut self.box_qp;
        let entries = box_qp.hessian.as_mut_slice().iter_mut();
        for ((h, m), t) in entries
            .zip(self.hessian.as_slice())
            .zip(self.terminal_gram.as_slice())
        {
            *h = m + mu * t;
        }
        box_qp.linear.copy_from(&self.terminal_linear);
        box_qp.linear *= mu;
        if !box_qp.solve() {
            return Err(SearchFailed::BoxQp);
        }
        self.value.copy_from(e);
        self.value
            .gemv(1.0, &self.terminal_map, box_qp.solution(), 1.0);
        Ok(self.value.norm())
    }

    /// Newton's step on `psi` from `mu` (where `rho` was just evaluated), or the bracket's
    /// middle when that step leaves it (or doubling while there is no upper end).
    fn next_multiplier(&mut self, mu: f64, rho: f64, r: f64, (low, high): (f64, f64)) -> f64 {
        // d'(mu) = -H_FF^-1 [T'(e + T d) + ...]_F: differentiating (M + mu T'T) d + mu T'e = 0
        // on the active set gives (M + mu T'T) d' = -T'(e + T d).
        self.slope
            .gemv_tr(1.0, &self.terminal_map, &self.value, 0.0);
        self.box_qp.minimiser_derivative(&mut self.slope);
        self.value_slope
            .gemv(1.0, &self.terminal_map, &self.slope, 0.0);
        let rho_slope = self.value.dot(&self.value_slope) / rho;
        let psi = 1.0 / rho - 1.0 / r;
        let psi_slope = -rho_slope / (rho * rho);
        let newton = mu - psi / psi_slope;
        if newton > low && newton < high {
            newton
        } else if high.is_finite() {
            0.5 * (low + high)
        } else {
            (2.0 * mu).max(self.scale)
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::super::cone_qp::{Cone, ConeQp, Tolerances};
    use super::{SearchFailed, TerminalMultiplier};

    const DIM: usize = 8;
    const CONE: usize = 3;

    struct Problem {
        hessian: DMatrix<f64>,
        map: DMatrix<f64>,
        e: DVector<f64>,
        lower: DVector<f64>,
        upper: DVector<f64>,
    }

    fn random_problem(rng: &mut ChaCha8Rng) -> Problem {
        let mut uniform = |r, c| DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
        let root = uniform(DIM, DIM);
        let hessian = root.transpose() * &root + DMatrix::identity(DIM, DIM) * 0.1;
        let map = uniform(CONE, DIM);
        let e = uniform(CONE, 1).column(0) * 3.0;
        let offset = uniform(DIM, 1).column(0) * 0.5;
        Problem {
            hessian,
            map,
            e,
            lower: offset.add_scalar(-1.0),
            upper: offset.add_scalar(1.0),
        }
    }

    /// The same problem by the interior-point method: `min 1/2 d' (2 M) d` over the box and
    /// the cone.
    fn by_interior_point(problem: &Problem, r: f64) -> DVector<f64> {
        let rows = 2 * DIM + CONE + 1;
        let mut g = DMatrix::zeros(rows, DIM);
        let mut h = DVector::zeros(rows);
        for i in 0..DIM {
            (g[(i, i)], h[i]) = (1.0, problem.upper[i]);
            (g[(DIM + i, i)], h[DIM + i]) = (-1.0, -problem.lower[i]);
        }
        h[2 * DIM] = r;
        g.rows_mut(2 * DIM + 1, CONE).copy_from(&(-&problem.map));
        h.rows_mut(2 * DIM + 1, CONE).copy_from(&problem.e);
        let cones = vec![
            Cone::Nonnegative { dim: 2 * DIM },
            Cone::SecondOrder { dim: CONE + 1 },
        ];
        let mut solver = ConeQp::new(&problem.hessian * 2.0, g, cones, Tolerances::default());
        solver
            .solve(&DVector::zeros(DIM), &h)
            .expect("the interior-point method solves it");
        solver.solution().clone_owned()
    }

    #[test]
    fn the_search_reaches_the_cone_programs_optimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut binding, mut largest_cost_difference) = (0, 0.0_f64);
        for _ in 0..40 {
            let problem = random_problem(&mut rng);
            let mut search = TerminalMultiplier::new(&problem.hessian, problem.map.clone());
            let bounds = (&problem.lower, &problem.upper);
            // The box minimiser's distance, then radii below it (the cone binds) and above.
            assert_eq!(search.solve(bounds, &problem.e, 1e9, None), Ok(1));
            let free_radius = (&problem.e + &problem.map * search.solution()).norm();
            for fraction in [0.3, 0.7, 0.95, 1.5] {
                let r = fraction * free_radius;
                let Ok(evaluations) = search.solve(bounds, &problem.e, r, None) else {
                    // Out of reach within the box: the interior-point method decides.
                    continue;
                };
                let d = search.solution().clone_owned();
                let rho = (&problem.e + &problem.map * &d).norm();
                assert!(
                    rho <= r + 1e-10 * r.max(1.0),
                    "on or in the cone: {rho} > {r}"
                );
                assert!((0..DIM).all(|i| d[i] >= problem.lower[i] && d[i] <= problem.upper[i]));
                binding += usize::from(evaluations > 1);
                let expected = by_interior_point(&problem, r);
                let cost = |d: &DVector<f64>| d.dot(&(&problem.hessian * d));
                let difference = (cost(&d) - cost(&expected)).abs() / (1.0 + cost(&expected));
                largest_cost_difference = largest_cost_difference.max(difference);
            }
        }
        eprintln!("{binding} searches with the cone binding, largest cost difference {largest_cost_difference:.1e}");
        assert!(binding > 40, "the cone binds in most cases");
        // Observed 3.4e-9 (114 binding searches): the interior-point method stops at a 1e-8 gap.
        assert!(largest_cost_difference <= 1e-7);
    }

    #[test]
    fn a_cone_out_of_reach_is_not_reported_solved() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut problem = random_problem(&mut rng);
        // `e + T d` cannot come within 1e-3 of zero inside the box.
        problem.e *= 1e3;
        let mut search = TerminalMultiplier::new(&problem.hessian, problem.map.clone());
        let outcome = search.solve((&problem.lower, &problem.upper), &problem.e, 1e-3, None);
        assert!(
            matches!(
                outcome,
                Err(SearchFailed::Unbounded | SearchFailed::Evaluations)
            ),
            "{outcome:?}"
        );
    }
}
