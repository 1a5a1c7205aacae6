//! Sequential convex programming for one triggering interval `H`.
//!
//! Each iteration linearises the model and the policy around the current plan's exact
//! rollouts, solves the convex subproblem inside a trust region on the decision variables, and
//! accepts the proposal only if the exact evaluation improves the merit
//! `max_sigma J_sigma + PENALTY * violation`. The trust region follows the usual ratio test:
//! it halves when the actual improvement is less than a quarter of the predicted one (or there
//! is none) and doubles, up to its first size, when the model predicted well. The loop stops
//! after a bounded number of iterations, when the trust region is negligible, when an accepted
//! step no longer changes the merit, or when the linearised model predicted the accepted plan's
//! exact cost: linearising again there would give the same subproblem. With a compute budget
//! it also stops at the step's deadline, with the best plan found so far.

use super::plan::{Context, Evaluation, Plan, Stage};
use super::program::{Linearisation, TrustRegion};
use super::scenarios::ScenarioPrograms;
use kind::controller::{ControllerError, SolveStatus};

/// Exact-penalty weight on constraint violation in the merit.
const PENALTY: f64 = 1e3;
/// A plan whose exact rollouts violate the constraints by less than this (in the constraints'
/// own units, summed) counts as feasible: interior-point solutions sit at bounds up to the
/// solver's tolerance, and the linearisation error of a converged step is of that order.
pub const FEASIBILITY_TOLERANCE: f64 = 1e-4;
/// Relative merit change (or prediction error) below which an accepted step ends the loop.
const CONVERGED: f64 = 1e-4;
/// Ratio of actual to predicted improvement below which the trust region shrinks...
const POOR_PREDICTION: f64 = 0.25;
/// ...and above which it grows again.
const GOOD_PREDICTION: f64 = 0.75;
/// Smallest trust region, relative to the first, worth another subproblem.
const SMALLEST_TRUST: f64 = 1e-3;

/// Result of one SCP run.
#[derive(Debug, Clone)]
pub struct ScpResult {
    /// Status of the last subproblem the solver solved (or of the first failure when none was).
    pub status: SolveStatus,
    /// Whether the returned plan's exact rollouts satisfy every constraint in every scenario.
    pub feasible: bool,
    /// Whether the step's deadline (`Context::deadline`) stopped the iterations: the plan is
    /// then the best one found so far.
    pub timed_out: bool,
}

/// Reusable buffers.
#[derive(Debug, Clone, Default)]
pub struct ScpWork {
    pub evaluation: Evaluation,
    candidate: Plan,
    candidate_eval: Evaluation,
}

/// Violation within [`FEASIBILITY_TOLERANCE`] is not penalised: such a plan counts as feasible,
/// and penalising it made the SCP reject converged steps for their solver-tolerance-sized
/// linearisation error and shrink the trust region until it vanished (three extra subproblems
/// at the bench's start state).
fn merit(evaluation: &Evaluation) -> f64 {
    evaluation.worst_cost + PENALTY * (evaluation.violation - FEASIBILITY_TOLERANCE).max(0.0)
}

/// Improves `plan` (warm start in, best plan found out); `work.evaluation` ends up holding the
/// exact evaluation of the returned plan.
pub fn optimise(
    program: &mut ScenarioPrograms,
    stage: &Stage,
    ctx: &Context,
    plan: &mut Plan,
    first_trust: TrustRegion,
    max_iterations: usize,
    work: &mut ScpWork,
) -> Result<ScpResult, ControllerError> {
    stage.evaluate(plan, ctx, &mut work.evaluation);
    work.candidate.clone_from(plan);
    let mut trust = first_trust;
    let mut scale = 1.0;
    let mut last_status = SolveStatus::NotSolved;
    let mut solved_any = false;
    let mut iterations = 0;
    let mut timed_out = false;
    while iterations < max_iterations && scale >= SMALLEST_TRUST {
        if kind::controller::expired(ctx.deadline) {
            timed_out = true;
            break;
        }
        iterations += 1;
        let lin = Linearisation {
            plan,
            evaluation: &work.evaluation,
            ctx,
            trust,
        };
        let status = program.solve(stage, &lin, &mut work.candidate)?;
        if status == SolveStatus::MaxTime {
            timed_out = true;
            if !solved_any {
                last_status = status;
            }
            break;
        }
        if !status.is_usable() {
            // A linearisation can be infeasible where the true problem is not (or the solver
            // stalls): try a smaller step before giving up.
            if !solved_any {
                last_status = status;
            }
            scale *= 0.5;
            trust = first_trust.scaled(scale);
            continue;
        }
        solved_any = true;
        last_status = status;
        stage.evaluate(&work.candidate, ctx, &mut work.candidate_eval);
        let (old, new) = (merit(&work.evaluation), merit(&work.candidate_eval));
        let predicted = program.predicted_cost();
        let ratio = if old > predicted {
            (old - new) / (old - predicted)
        } else {
            0.0
        };
        if new < old {
            std::mem::swap(plan, &mut work.candidate);
            std::mem::swap(&mut work.evaluation, &mut work.candidate_eval);
            work.candidate.clone_from(plan);
            let tolerance = CONVERGED * new.abs().max(1.0);
            if old - new <= tolerance || (new - predicted).abs() <= tolerance {
                break;
            }
        }
        if ratio < POOR_PREDICTION {
            scale *= 0.5;
        } else if ratio > GOOD_PREDICTION {
            scale = (scale * 2.0).min(1.0);
        }
        trust = first_trust.scaled(scale);
    }
    tracing::trace!(
        interval = plan.interval,
        iterations,
        trust_scale = scale,
        merit = merit(&work.evaluation),
        violation = work.evaluation.violation,
        "scp finished"
    );
    Ok(ScpResult {
        status: last_status,
        feasible: solved_any && work.evaluation.violation <= FEASIBILITY_TOLERANCE,
        timed_out,
    })
}
