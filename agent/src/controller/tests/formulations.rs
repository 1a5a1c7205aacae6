//! The condensed conic program (the controller's) against the sparse one (the reference): both
//! are problem (4.16), so on the same data they must give the same plan. Every agent of
//! Examples 1 and 2 runs both formulations side by side on the same contexts (the condensed
//! one's plan is applied), through the transient where the input bound, the tube and (Example 2,
//! ticks 0-2) infeasibility occur.

use std::sync::{Arc, Mutex};

use nalgebra::DVector;

use super::super::{
    Controller, ControllerError, ControllerParams, Formulation, RobustConsensus, StepContext,
    StepOutcome,
};
use super::examples::{example_1, example_2, Example};
use super::fleet::{simulate_controllers, Delays};

/// Largest allowed difference of the broadcasts (inf-norm) and costs (relative to
/// `1 + |cost|`). Both formulations are solved to Clarabel's default tolerances (1e-8 on gap and
/// residuals); observed: states 4.4e-6, costs 7.7e-7.
const TOLERANCE: f64 = 1e-5;
/// The same for the inputs: near the optimum the cost is flat in some input directions (the
/// bound and tube active), so the inputs are fixed less tightly by the solver's tolerance than
/// the cost; observed 1.25e-5 (Example 1, `u_max = 0.3`).
const INPUT_TOLERANCE: f64 = 5e-5;
const TICKS: u64 = 60;

#[derive(Debug, Default)]
struct Differences {
    steps: usize,
    input: f64,
    broadcast: f64,
    cost: f64,
    /// `(tick, sparse status, condensed status)` where the two disagree.
    status_mismatches: Vec<(u64, String, String)>,
}

/// Steps both formulations on every context; returns the condensed one's outcome.
struct Paired {
    sparse: RobustConsensus,
    condensed: RobustConsensus,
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
        self.condensed.initial_broadcast(initial_state)
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let sparse = self.sparse.step(ctx)?;
        let condensed = self.condensed.step(ctx)?;
        let mut d = self.differences.lock().expect("not poisoned");
        d.steps += 1;
        d.input = d
            .input
            .max(largest_difference(&sparse.inputs, &condensed.inputs));
        let broadcast = largest_difference(&sparse.broadcast, &condensed.broadcast);
        d.broadcast = d.broadcast.max(broadcast);
        let cost = (sparse.cost - condensed.cost).abs() / (1.0 + sparse.cost.abs());
        d.cost = d.cost.max(cost);
        if sparse.status != condensed.status || sparse.fallback != condensed.fallback {
            let describe = |o: &StepOutcome| format!("{:?}/{:?}", o.status, o.fallback);
            d.status_mismatches
                .push((ctx.tick, describe(&sparse), describe(&condensed)));
        }
        Ok(condensed)
    }

    fn name(&self) -> &'static str {
        "paired_formulations"
    }
}

fn compare(name: &str, example: &Example, delays: Delays) -> Differences {
    let ControllerParams::RobustConsensus(params) = example.robust(example.tau_max as usize) else {
        unreachable!("Example::robust builds robust consensus parameters")
    };
    let differences = Arc::new(Mutex::new(Differences::default()));
    let controllers = (0..example.fleet_size())
        .map(|_| {
            let build = |f| RobustConsensus::with_formulation(&params, f).expect("valid");
            Box::new(Paired {
                sparse: build(Formulation::Sparse),
                condensed: build(Formulation::Condensed),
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
        "{name} {delays:?}: {} steps, max |du| {:.2e}, max |dx| {:.2e}, max cost diff {:.2e}, \
         statuses {:?}, fallbacks {:?}",
        d.steps, d.input, d.broadcast, d.cost, summary.statuses, summary.fallbacks
    );
    d
}

fn check(d: &Differences, expected_steps: usize) {
    assert_eq!(d.steps, expected_steps);
    assert!(d.status_mismatches.is_empty(), "{:?}", d.status_mismatches);
    assert!(d.input <= INPUT_TOLERANCE, "inputs differ by {:e}", d.input);
    assert!(
        d.broadcast <= TOLERANCE,
        "broadcasts differ by {:e}",
        d.broadcast
    );
    assert!(d.cost <= TOLERANCE, "costs differ by {:e}", d.cost);
}

#[test]
fn condensed_and_sparse_formulations_agree_on_example_1() {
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
fn condensed_and_sparse_formulations_agree_on_example_2() {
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
