//! Per-step cost of the Chapter 6 platoon controller (SCP with Clarabel subproblems), on the
//! setups the coordinator serves for `scenarios/ch6-platoon.toml`:
//! - a follower's step at the start of the acceleration phase (t = 1.6 s), its solver already
//!   built (the controller is rebuilt outside the timed part for every sample);
//! - the lead's step in a cruise;
//! - mid-run: follower 3 at tick 17 (1.7 s, accelerating) after the platoon has run in-process
//!   to there, so its candidate is its previous plan shifted, as in a run (a fresh controller
//!   has no previous plan: the first case); each sample steps a duplicate of it from the same
//!   context (`TubePlatoon::duplicate`, made outside the timed part).
//!
//! `cargo bench -p platoon --bench tube_platoon`

use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use kind::{Controller, NeighbourInfo, StepContext};
use nalgebra::DVector;
use platoon::{PlatoonSection, TubePlatoon, TubePlatoonParams};

fn controllers() -> Vec<Box<dyn Controller>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ch6-platoon.toml");
    let scenario = scenario::load(&path, &kinds::REGISTRY).expect("the ch6 scenario loads");
    let run = msgs::RunId::new("bench").expect("valid run id");
    coordinator::serve::agent_setups(&scenario, &run)
        .expect("setups")
        .iter()
        .map(|setup| agent::build_controller(setup, &kinds::REGISTRY).expect("builds"))
        .collect()
}

/// The seven-vessel platoon as concrete controllers, run in-process for `ticks` ticks.
fn platoon_at(ticks: u64) -> inproc::InProcessFleet<TubePlatoon> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ch6-platoon.toml");
    let scenario = scenario::load(&path, &kinds::REGISTRY).expect("the ch6 scenario loads");
    let mut fleet =
        inproc::InProcessFleet::with_controllers(&scenario, &kinds::REGISTRY, |setup| {
            let section: PlatoonSection = kind::decode_params(&setup.controller.params)
                .map_err(|e| kind::ControllerError::invalid("controller", e))?;
            Ok(Box::new(TubePlatoon::new(&TubePlatoonParams {
                setup: platoon::setup::problem(&section, setup)?,
                sampling_period_s: setup.sampling_period_s,
            })?))
        })
        .expect("the platoon builds");
    for _ in 0..ticks {
        fleet.step().expect("tick");
    }
    fleet
}

fn step(c: &mut dyn Controller, tick: u64, state: &DVector<f64>, predecessor: &[DVector<f64>]) {
    let neighbours = [NeighbourInfo {
        id: 1,
        weight: 1.0,
        sent_tick: tick.saturating_sub(1),
        states: predecessor,
    }];
    let neighbours: &[NeighbourInfo<'_>] = if predecessor.is_empty() {
        &[]
    } else {
        &neighbours
    };
    let outcome = c
        .step(&StepContext {
            tick,
            state,
            neighbours,
            deadline: None,
        })
        .expect("steps");
    assert!(outcome.status.is_usable());
}

fn bench(c: &mut Criterion) {
    let lead_broadcast = controllers()[0].initial_broadcast(&DVector::zeros(2));
    let follower_state = DVector::from_vec(vec![1.6 - 2.5, 1.0]);
    c.bench_function("ch6 follower step, acceleration phase", |b| {
        b.iter_batched(
            || controllers().swap_remove(1),
            |mut follower| step(follower.as_mut(), 16, &follower_state, &lead_broadcast),
            BatchSize::PerIteration,
        )
    });
    let lead_state = DVector::from_vec(vec![0.5, 1.0]);
    c.bench_function("ch6 lead step, cruise", |b| {
        b.iter_batched(
            || controllers().swap_remove(0),
            |mut lead| step(lead.as_mut(), 5, &lead_state, &[]),
            BatchSize::PerIteration,
        )
    });
    let mut platoon = platoon_at(MID_RUN_TICK);
    platoon.with_next_context(MID_RUN_FOLLOWER, |follower, ctx| {
        c.bench_function("ch6 follower step, mid-run (tick 17)", |b| {
            b.iter_batched(
                || follower.duplicate().expect("duplicates"),
                |mut copy| {
                    let outcome = copy.step(ctx).expect("steps");
                    assert!(outcome.status.is_usable());
                },
                BatchSize::PerIteration,
            )
        });
    });
}

/// Tick and vessel index of the mid-run case: the acceleration phase, where the follower's SCP
/// takes three subproblems (a fresh follower at 1.6 s takes two).
const MID_RUN_TICK: u64 = 17;
const MID_RUN_FOLLOWER: usize = 3;

criterion_group!(benches, bench);
criterion_main!(benches);
