//! Mapping of Clarabel's termination status onto [`SolveStatus`].

use clarabel::solver::SolverStatus;

use msgs::agent_to_coordinator::SolveStatus;

/// Exhaustive on purpose (no wildcard): a new Clarabel status must be classified here.
pub fn from_clarabel(status: SolverStatus) -> SolveStatus {
    {
        match status {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                SolveStatus::PrimalInfeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                SolveStatus::DualInfeasible
            }
            SolverStatus::MaxIterations => SolveStatus::MaxIterations,
            SolverStatus::MaxTime => SolveStatus::MaxTime,
            SolverStatus::NumericalError => SolveStatus::NumericalError,
            SolverStatus::InsufficientProgress => SolveStatus::InsufficientProgress,
            // Neither happens in practice (the solver has run and no callback is installed);
            // both mean "stopped without a verdict on the problem".
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => SolveStatus::NotSolved,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_clarabel_status_is_classified() {
        let expected = [
            (SolverStatus::Unsolved, SolveStatus::NotSolved),
            (SolverStatus::Solved, SolveStatus::Solved),
            (
                SolverStatus::PrimalInfeasible,
                SolveStatus::PrimalInfeasible,
            ),
            (SolverStatus::DualInfeasible, SolveStatus::DualInfeasible),
            (SolverStatus::AlmostSolved, SolveStatus::AlmostSolved),
            (
                SolverStatus::AlmostPrimalInfeasible,
                SolveStatus::PrimalInfeasible,
            ),
            (
                SolverStatus::AlmostDualInfeasible,
                SolveStatus::DualInfeasible,
            ),
            (SolverStatus::MaxIterations, SolveStatus::MaxIterations),
            (SolverStatus::MaxTime, SolveStatus::MaxTime),
            (SolverStatus::NumericalError, SolveStatus::NumericalError),
            (
                SolverStatus::InsufficientProgress,
                SolveStatus::InsufficientProgress,
            ),
            (SolverStatus::CallbackTerminated, SolveStatus::NotSolved),
        ];
        for (clarabel_status, ours) in expected {
            assert_eq!(from_clarabel(clarabel_status), ours, "{clarabel_status:?}");
        }
        // Only the two "solution found" statuses are used as solutions.
        let usable: Vec<_> = expected
            .iter()
            .filter(|(_, ours)| ours.is_usable())
            .map(|(c, _)| *c)
            .collect();
        assert_eq!(usable, [SolverStatus::Solved, SolverStatus::AlmostSolved]);
    }
}
