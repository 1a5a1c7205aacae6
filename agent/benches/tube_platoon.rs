//! Per-step cost of the Chapter 6 platoon controller (SCP with Clarabel subproblems), on the
//! setups the coordinator serves for `scenarios/ch6-platoon.toml`:
//! - a follower's step at the start of the acceleration phase (t = 1.6 s), its solver already
//!   built (the controller is rebuilt outside the timed part for every sample);
//! - the lead's step in a cruise.
//!
//! `cargo bench -p agent --bench tube_platoon`

use std::path::Path;

use agent::controller::{self, Controller, NeighbourInfo, StepContext};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nalgebra::DVector;

fn controllers() -> Vec<Box<dyn Controller>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/ch6-platoon.toml");
    let scenario = scenario::load(&path).expect("the ch6 scenario loads");
    let run = msgs::RunId::new("bench").expect("valid run id");
    coordinator::serve::agent_setups(&scenario, &run)
        .expect("setups")
        .iter()
        .map(|setup| controller::build(&agent::controller_params(setup)).expect("builds"))
        .collect()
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
