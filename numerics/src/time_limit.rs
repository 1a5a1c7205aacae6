//! A step's compute budget as Clarabel's `time_limit`, on a solver built once.
//!
//! Clarabel 0.11 keeps its settings private but lets an existing solver take new ones
//! (`update_settings`, which refuses only changes to what its set-up depends on, such as
//! presolve or equilibration; `time_limit` is not one of them). A kind sets the limit from the
//! time left before each solve, so a step with a budget never rebuilds its solver.

use std::time::Duration;

use clarabel::solver::DefaultSolver;

/// Gives `solver` at most `remaining` for its next solves (`None`: no limit, Clarabel's
/// default). The settings are copied only when the limit changes, so a step without a budget
/// touches nothing. The error is Clarabel's refusal, worded (its type is not exported).
pub fn set(solver: &mut DefaultSolver<f64>, remaining: Option<Duration>) -> Result<(), String> {
    let limit = remaining.map_or(f64::INFINITY, |left| left.as_secs_f64());
    if solver.settings().time_limit == limit {
        return Ok(());
    }
    let mut settings = solver.settings().clone();
    settings.time_limit = limit;
    solver
        .update_settings(settings)
        .map_err(|e| format!("Clarabel refused the time limit: {e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettings, IPSolver, SolverStatus, SupportedConeT};

    /// `min 1/2 |x|^2 + q'x` over `x >= -1`, of size `n`.
    fn solver(n: usize) -> DefaultSolver<f64> {
        let p = CscMatrix::identity(n);
        let q = vec![1.0; n];
        let mut a = CscMatrix::identity(n);
        a.nzval.iter_mut().for_each(|v| *v = -1.0);
        let b = vec![1.0; n];
        let cones = [SupportedConeT::NonnegativeConeT(n)];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            ..DefaultSettings::default()
        };
        DefaultSolver::new(&p, &q, &a, &b, &cones, settings).expect("builds")
    }

    #[test]
    fn a_zero_limit_stops_the_solver_and_no_limit_lets_it_finish() {
        let mut solver = solver(50);
        set(&mut solver, Some(Duration::ZERO)).expect("time_limit is updatable");
        solver.solve();
        assert_eq!(solver.solution.status, SolverStatus::MaxTime);
        set(&mut solver, None).expect("and back");
        assert!(solver.settings().time_limit.is_infinite());
        solver.solve();
        assert_eq!(solver.solution.status, SolverStatus::Solved);
    }
}
