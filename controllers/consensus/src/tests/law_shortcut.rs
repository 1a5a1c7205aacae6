//! The controller with its shortcuts (`c = 0` taken without a solve when it is feasible, hence
//! optimal; the cone-free relaxation's optimum when it lies in the cones, hence optimal too;
//! infeasibility proven when the terminal set is out of reach within the input bound)
//! against the same controller always calling Clarabel (the reference the Chapter 4 results
//! were first produced with): on the same data they must give the same plan. Every
//! agent of Examples 1 and 2 runs both side by side on the same contexts (the controller's plan
//! is applied), through the transient where the input bound, the tube and (Example 2, ticks
//! 0-2) infeasibility occur, and on into consensus where the shortcut applies.

use std::sync::{Arc, Mutex};

use nalgebra::DVector;

use super::super::{
    ConsensusParams, Controller, ControllerError, RobustConsensus, SolveOptions, StepContext,
    StepOutcome,
};
use super::examples::{example_1, example_2, Example};
use super::fleet::{simulate_controllers, Delays};

/// Largest allowed difference of the inputs and broadcasts (inf-norm) and of the costs
/// (relative to `1 + |cost|`): the shortcuts are exact, the reference's interior-point solution
/// approximates the optimum to its tolerances (1e-8 on gap and residuals). Along directions in
/// which the cost is flat its inputs may lie further off: 2.2e-6 measured against the exact
/// shortcuts (Example 1, tick 1, where the exact answer's cost is 5.7e-12 lower than
/// Clarabel's). The dense solver of the condensed problem is an interior-point method too, at
/// the same tolerances; against the reference its inputs differ by up to 1.3e-5 (Example 1,
/// tick 0). There Clarabel is the one off: its answer at 1e-8 lies 1.25e-5 from its own answer
/// at 1e-12, which still costs 1.7e-9 more than the dense solver's, while the dense solver's
/// answers at 1e-8 and 1e-11 agree to 1.4e-7. Observed values are printed with
/// `-- --nocapture`.
const TOLERANCE: f64 = 2e-5;
/// How much more the shortcut's plan may cost than the reference's (relative to
/// `1 + |cost|`): it is the exact optimum, so never more than rounding.
const COST_EXCESS: f64 = 1e-12;
const TICKS: u64 = 100;

#[derive(Debug, Default)]
struct Differences {
    steps: usize,
    /// Steps the controller answered with `c = 0` (cost exactly 0) without a solve.
    shortcuts: usize,
    /// Steps the controller answered with the relaxation's optimum.
    relaxations: u64,
    /// Steps the controller proved infeasible without a solver (terminal set out of reach).
    proven_infeasible: u64,
    /// Steps the dense solvers solved (condensed problem).
    condensed: u64,
    /// Of those, the ones the terminal multiplier's search answered alone.
    by_multiplier: u64,
    /// And those the several cones' search answered after it.
    by_multipliers: u64,
    /// Steps the controller still gave to Clarabel.
    solver_calls: u64,
    input: f64,
    broadcast: f64,
    cost: f64,
    /// Largest relative amount by which an exact shortcut's cost exceeds the reference's (the
    /// dense interior-point method is not exact, and is held to `TOLERANCE` only).
    cost_excess: f64,
    /// `(tick, reference status/fallback, controller status/fallback)` where the two disagree.
    status_mismatches: Vec<(u64, String, String)>,
}

/// Steps both controllers on every context; returns the tuned one's outcome.
struct Paired {
    reference: RobustConsensus,
    tuned: RobustConsensus,
    differences: Arc<Mutex<Differences>>,
}

fn largest_difference(a: &[DVector<f64>], b: &[DVector<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max)
}

impl Controller for Paired {
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        self.tuned.initial_broadcast(initial_state)
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let reference = self.reference.step(ctx)?;
        let before = self.tuned.solve_paths();
        let tuned = self.tuned.step(ctx)?;
        let after = self.tuned.solve_paths();
        let mut d = self.differences.lock().expect("not poisoned");
        d.steps += 1;
        d.relaxations += after.relaxation - before.relaxation;
        d.proven_infeasible += after.infeasible - before.infeasible;
        d.solver_calls += after.solver - before.solver;
        let by_condensed = after.condensed - before.condensed;
        d.condensed += by_condensed;
        d.by_multiplier += after.condensed_by_multiplier - before.condensed_by_multiplier;
        d.by_multipliers += after.condensed_by_multipliers - before.condensed_by_multipliers;
        d.shortcuts += usize::from(tuned.cost == 0.0 && tuned.fallback.is_none());
        d.input = d
            .input
            .max(largest_difference(&reference.inputs, &tuned.inputs));
        let broadcast = largest_difference(&reference.broadcast, &tuned.broadcast);
        d.broadcast = d.broadcast.max(broadcast);
        let cost = (reference.cost - tuned.cost).abs() / (1.0 + reference.cost.abs());
        d.cost = d.cost.max(cost);
        let excess = (tuned.cost - reference.cost) / (1.0 + reference.cost.abs());
        if by_condensed == 0 {
            d.cost_excess = d.cost_excess.max(excess);
        }
        if reference.status != tuned.status || reference.fallback != tuned.fallback {
            let describe = |o: &StepOutcome| format!("{:?}/{:?}", o.status, o.fallback);
            d.status_mismatches
                .push((ctx.tick, describe(&reference), describe(&tuned)));
        }
        Ok(tuned)
    }

    fn name(&self) -> &'static str {
        "paired_shortcut"
    }
}

fn compare(name: &str, example: &Example, delays: Delays) -> Differences {
    let ConsensusParams::RobustConsensus(params) = example.robust(example.tau_max as usize) else {
        unreachable!("Example::robust builds robust consensus parameters")
    };
    let differences = Arc::new(Mutex::new(Differences::default()));
    let always_solve = SolveOptions {
        law_shortcut: false,
        ..SolveOptions::default()
    };
    let controllers = (0..example.fleet_size())
        .map(|_| {
            Box::new(Paired {
                reference: RobustConsensus::with_options(&params, always_solve.clone())
                    .expect("valid"),
                tuned: RobustConsensus::new(&params).expect("valid"),
                differences: Arc::clone(&differences),
            }) as Box<dyn Controller>
        })
        .collect();
    let summary = simulate_controllers(example, controllers, delays, TICKS);
    let d = Arc::into_inner(differences)
        .expect("the controllers are dropped")
        .into_inner()
        .expect("not poisoned");
    eprintln!(
        "{name} {delays:?}: {} steps ({} with c = 0, {} by the relaxation, {} proven infeasible, {} by the dense solvers ({} by the terminal multiplier's search, {} by the several cones'), {} by Clarabel), max |du| {:.2e}, max |dx| {:.2e}, max cost diff {:.2e} (excess {:.2e}), \
         statuses {:?}, fallbacks {:?}",
        d.steps, d.shortcuts, d.relaxations, d.proven_infeasible, d.condensed, d.by_multiplier, d.by_multipliers, d.solver_calls, d.input, d.broadcast, d.cost, d.cost_excess, summary.statuses, summary.fallbacks
    );
    d
}

fn check(d: &Differences, expected_steps: usize) {
    assert_eq!(d.steps, expected_steps);
    assert!(d.shortcuts > 0, "the shortcut was never taken");
    assert!(d.relaxations > 0, "the relaxation was never taken");
    assert!(d.condensed > 0, "the dense solver never solved");
    assert!(d.status_mismatches.is_empty(), "{:?}", d.status_mismatches);
    assert!(d.input <= TOLERANCE, "inputs differ by {:e}", d.input);
    assert!(
        d.broadcast <= TOLERANCE,
        "broadcasts differ by {:e}",
        d.broadcast
    );
    assert!(d.cost <= TOLERANCE, "costs differ by {:e}", d.cost);
    assert!(
        d.cost_excess <= COST_EXCESS,
        "a shortcut's plan costs {:e} more than the solver's",
        d.cost_excess
    );
}

#[test]
fn the_shortcut_gives_the_solved_plans_of_example_1() {
    let example = example_1();
    for delays in [
        Delays::Fixed(1),
        Delays::Random {
            max: example.tau_max,
            seed: 5,
        },
    ] {
        let d = compare("ex1", &example, delays);
        check(&d, example.fleet_size() * TICKS as usize);
    }
}

#[test]
fn the_shortcut_gives_the_solved_plans_of_example_2() {
    let example = example_2();
    for delays in [
        Delays::Fixed(1),
        Delays::Random {
            max: example.tau_max,
            seed: 5,
        },
    ] {
        let d = compare("ex2", &example, delays);
        check(&d, example.fleet_size() * TICKS as usize);
        assert!(d.proven_infeasible > 0, "infeasibility was never proven");
    }
}
