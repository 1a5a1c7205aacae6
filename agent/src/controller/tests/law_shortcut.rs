//! The controller with its shortcut (`c = 0` taken without a solve when it is feasible, hence
//! optimal) against the same controller always calling Clarabel (the reference the Chapter 4
//! results were first produced with): on the same data they must give the same plan. Every
//! agent of Examples 1 and 2 runs both side by side on the same contexts (the controller's plan
//! is applied), through the transient where the input bound, the tube and (Example 2, ticks
//! 0-2) infeasibility occur, and on into consensus where the shortcut applies.

use std::sync::{Arc, Mutex};

use nalgebra::DVector;

use super::super::{
    Controller, ControllerError, ControllerParams, RobustConsensus, SolveOptions, StepContext,
    StepOutcome,
};
use super::examples::{example_1, example_2, Example};
use super::fleet::{simulate_controllers, Delays};

/// Largest allowed difference of the inputs and broadcasts (inf-norm) and of the costs
/// (relative to `1 + |cost|`): where the shortcut applies, the reference's interior-point
/// solution approximates `c = 0` to its tolerances (1e-8 on gap and residuals). Observed values
/// are printed with `-- --nocapture`.
const TOLERANCE: f64 = 1e-6;
const TICKS: u64 = 100;

#[derive(Debug, Default)]
struct Differences {
    steps: usize,
    /// Steps the controller answered with `c = 0` (cost exactly 0) without a solve.
    shortcuts: usize,
    input: f64,
    broadcast: f64,
    cost: f64,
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
        let tuned = self.tuned.step(ctx)?;
        let mut d = self.differences.lock().expect("not poisoned");
        d.steps += 1;
        d.shortcuts += usize::from(tuned.cost == 0.0 && tuned.fallback.is_none());
        d.input = d
            .input
            .max(largest_difference(&reference.inputs, &tuned.inputs));
        let broadcast = largest_difference(&reference.broadcast, &tuned.broadcast);
        d.broadcast = d.broadcast.max(broadcast);
        let cost = (reference.cost - tuned.cost).abs() / (1.0 + reference.cost.abs());
        d.cost = d.cost.max(cost);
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
    let ControllerParams::RobustConsensus(params) = example.robust(example.tau_max as usize) else {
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
        "{name} {delays:?}: {} steps ({} without a solve), max |du| {:.2e}, max |dx| {:.2e}, max cost diff {:.2e}, \
         statuses {:?}, fallbacks {:?}",
        d.steps, d.shortcuts, d.input, d.broadcast, d.cost, summary.statuses, summary.fallbacks
    );
    d
}

fn check(d: &Differences, expected_steps: usize) {
    assert_eq!(d.steps, expected_steps);
    assert!(d.shortcuts > 0, "the shortcut was never taken");
    assert!(d.status_mismatches.is_empty(), "{:?}", d.status_mismatches);
    assert!(d.input <= TOLERANCE, "inputs differ by {:e}", d.input);
    assert!(
        d.broadcast <= TOLERANCE,
        "broadcasts differ by {:e}",
        d.broadcast
    );
    assert!(d.cost <= TOLERANCE, "costs differ by {:e}", d.cost);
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
    }
}
