//! Contract of the robust controller as the runtime sees it (shapes, errors, weight handling).

use nalgebra::{DMatrix, DVector};

use super::super::{
    build, ConsensusParams, ControllerError, NeighbourInfo, StepContext, StepOutcome,
};
use super::examples::example_1;

/// Agent 1 of Example 1 at tick 0, neighbours seeded with their initial broadcasts.
fn first_step(params: &ConsensusParams, weight: f64) -> Result<StepOutcome, ControllerError> {
    let example = example_1();
    let mut controller = build(params)?;
    let seeds: Vec<Vec<DVector<f64>>> = example.neighbours[0]
        .iter()
        .map(|&j| controller.initial_broadcast(&example.initial_states[j]))
        .collect();
    let neighbours: Vec<NeighbourInfo<'_>> = example.neighbours[0]
        .iter()
        .zip(&seeds)
        .map(|(&j, states)| NeighbourInfo {
            id: j as u16,
            weight,
            sent_tick: 0,
            states,
        })
        .collect();
    let ctx = StepContext {
        tick: 0,
        state: &example.initial_states[0],
        neighbours: &neighbours,
        deadline: None,
    };
    controller.step(&ctx)
}

#[test]
fn outcome_has_the_documented_shapes() {
    let example = example_1();
    let extension = 3;
    let params = example.robust(extension);
    let controller = build(&params).unwrap();
    assert_eq!(controller.name(), "robust_consensus");
    let seed = controller.initial_broadcast(&example.initial_states[0]);
    assert_eq!(seed.len(), example.horizon + 1 + extension);
    assert_eq!(seed[1], &example.a * &example.initial_states[0]);

    let outcome = first_step(&params, example.weight).unwrap();
    assert!(outcome.status.is_usable(), "{:?}", outcome.status);
    assert_eq!(outcome.fallback, None);
    assert_eq!(outcome.inputs.len(), example.horizon);
    assert_eq!(outcome.broadcast.len(), example.horizon + 1 + extension);
    assert_eq!(outcome.broadcast[0], example.initial_states[0]);
    let x1 = &example.a * &example.initial_states[0] + &example.b * &outcome.inputs[0];
    assert!((&outcome.broadcast[1] - x1).amax() < 1e-12);
    assert!(outcome.inputs.iter().all(|u| u.amax() <= example.u_max));
    assert!(outcome.cost.is_finite() && outcome.cost >= 0.0);
}

/// Halving every `a_ij` while doubling `K` and halving `epsilon^2` gives the same problem, so
/// the outcome must not change: this exercises the in-place re-targeting of the constraint
/// matrix to a weight sum other than the nominal 1.
#[test]
fn rescaled_weights_give_the_same_plan() {
    let example = example_1();
    let nominal = first_step(&example.robust(3), 0.5).unwrap();
    let mut scaled = example.clone();
    scaled.gain_k = &example.gain_k * 2.0;
    scaled.epsilon_squared = example.epsilon_squared / 2.0;
    let rescaled = first_step(&scaled.robust(3), 0.25).unwrap();
    assert_eq!(nominal.status, rescaled.status);
    // Equal up to the interior-point tolerance (the two solvers were equilibrated on different
    // initial values); a stale constraint matrix would differ at the 1e-1 level.
    for (u, v) in nominal.inputs.iter().zip(&rescaled.inputs) {
        assert!((u - v).amax() < 1e-4, "{u} vs {v}");
    }
    assert!((nominal.cost - rescaled.cost).abs() < 1e-5 * (1.0 + nominal.cost));
}

#[test]
fn data_and_parameter_errors_are_reported() {
    let example = example_1();
    let params = example.robust(0);
    assert!(matches!(
        first_step(&params, 0.0),
        Err(ControllerError::NonPositiveWeightSum(_))
    ));
    assert!(matches!(
        first_step(&params, f64::NAN),
        Err(ControllerError::NonFinite { .. })
    ));

    let mut controller = build(&params).unwrap();
    let wrong = DVector::zeros(3);
    let ctx = StepContext {
        tick: 0,
        state: &wrong,
        neighbours: &[],
        deadline: None,
    };
    assert!(matches!(
        controller.step(&ctx),
        Err(ControllerError::DimensionMismatch { .. })
    ));
    let nan = DVector::from_element(5, f64::NAN);
    let ctx = StepContext {
        tick: 0,
        state: &nan,
        neighbours: &[],
        deadline: None,
    };
    assert!(matches!(
        controller.step(&ctx),
        Err(ControllerError::NonFinite { .. })
    ));

    let mut indefinite = example.clone();
    indefinite.terminal_weight_s = -DMatrix::<f64>::identity(5, 5);
    assert!(matches!(
        build(&indefinite.robust(0)),
        Err(ControllerError::InvalidParameter {
            name: "terminal_weight_s",
            ..
        })
    ));
    let mut misshaped = example;
    misshaped.gain_k = DMatrix::zeros(5, 2);
    assert!(matches!(
        build(&misshaped.robust(0)),
        Err(ControllerError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        build(&misshaped.predesigned()),
        Err(ControllerError::DimensionMismatch { .. })
    ));
}

/// A step whose budget is spent returns the documented fallback at once, and Clarabel gets the
/// time that is left: the first step the predesigned law (no plan yet), a later one the shifted
/// solution (4.19); both count as budget misses.
#[test]
fn a_step_out_of_budget_returns_the_fallback_in_time() {
    use super::super::{Controller, Fallback, RobustConsensus, SolveOptions, SolveStatus};
    use std::time::{Duration, Instant};
    let example = example_1();
    let super::super::ConsensusParams::RobustConsensus(params) = example.robust(3) else {
        unreachable!("Example::robust builds robust consensus parameters")
    };
    // Without the law's shortcut every step reaches the condensed problem or Clarabel.
    let options = SolveOptions {
        law_shortcut: false,
        ..SolveOptions::default()
    };
    let seeding = RobustConsensus::with_options(&params, options.clone()).expect("builds");
    let seeds: Vec<Vec<DVector<f64>>> = example.neighbours[0]
        .iter()
        .map(|&j| seeding.initial_broadcast(&example.initial_states[j]))
        .collect();
    let neighbours: Vec<NeighbourInfo<'_>> = example.neighbours[0]
        .iter()
        .zip(&seeds)
        .map(|(&j, states)| NeighbourInfo {
            id: j as u16,
            weight: example.weight,
            sent_tick: 0,
            states,
        })
        .collect();
    let budget = Duration::from_micros(1);
    let margin = Duration::from_millis(20);
    let step = |controller: &mut RobustConsensus, tick: u64, budget: Option<Duration>| {
        let started = Instant::now();
        let outcome = controller
            .step(&StepContext {
                tick,
                state: &example.initial_states[0],
                neighbours: &neighbours,
                deadline: budget.map(|b| started + b),
            })
            .expect("steps");
        (outcome, started.elapsed())
    };
    let mut fresh = RobustConsensus::with_options(&params, options.clone()).expect("builds");
    let (first, took) = step(&mut fresh, 0, Some(budget));
    assert_eq!(first.status, SolveStatus::MaxTime);
    assert_eq!(first.fallback, Some(Fallback::PredesignedSaturated));
    assert!(first.budget_missed && took < budget + margin, "{took:?}");
    // A generous budget changes nothing.
    let mut controller = RobustConsensus::with_options(&params, options).expect("builds");
    let (solved, _) = step(&mut controller, 0, Some(Duration::from_secs(60)));
    assert!(
        solved.status.is_usable() && !solved.budget_missed,
        "{:?}",
        solved.status
    );
    let (shifted, took) = step(&mut controller, 1, Some(budget));
    assert_eq!(shifted.status, SolveStatus::MaxTime);
    assert_eq!(shifted.fallback, Some(Fallback::ShiftedCandidate));
    assert!(shifted.budget_missed && took < budget + margin, "{took:?}");
    assert!(shifted.inputs.iter().all(|u| u.amax() <= example.u_max));
}
