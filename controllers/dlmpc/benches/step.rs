//! Per-step cost of the Chapter 5 DLMPC (SCP with Clarabel subproblems, ESO and auxiliary law
//! included), on the setups the coordinator serves for `scenarios/ch5-test2-dlmpc-eso.toml`:
//! AUV 1's first step from its initial state, the other AUVs' initial broadcasts as neighbour
//! trajectories (the controller is rebuilt outside the timed part for every sample).
//!
//! `cargo bench -p dlmpc --bench step`

use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use kind::{Controller, NeighbourInfo, StepContext};
use msgs::coordinator_to_all::AgentSetup;
use nalgebra::DVector;

fn setups() -> Vec<AgentSetup> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ch5-test2-dlmpc-eso.toml");
    let scenario = scenario::load(&path, &kinds::REGISTRY).expect("the ch5 scenario loads");
    let run = msgs::RunId::new("bench").expect("valid run id");
    coordinator::serve::agent_setups(&scenario, &run).expect("setups")
}

fn build(setup: &AgentSetup) -> Box<dyn Controller> {
    agent::build_controller(setup, &kinds::REGISTRY).expect("builds")
}

fn bench(c: &mut Criterion) {
    let setups = setups();
    let own = &setups[0];
    let state = DVector::from_column_slice(&own.initial_state);
    let probe = build(own);
    let broadcasts: Vec<(u16, Vec<DVector<f64>>)> = own
        .neighbours
        .iter()
        .map(|n| {
            let initial = DVector::from_column_slice(&n.initial_state);
            (n.id.get(), probe.initial_broadcast(&initial))
        })
        .collect();
    let neighbours: Vec<NeighbourInfo<'_>> = broadcasts
        .iter()
        .map(|(id, states)| NeighbourInfo {
            id: *id,
            weight: 1.0,
            sent_tick: 0,
            states,
        })
        .collect();
    c.bench_function("ch5 DLMPC step, AUV 1 at t = 0", |b| {
        b.iter_batched(
            || build(own),
            |mut dlmpc| {
                let outcome = dlmpc
                    .step(&StepContext {
                        tick: 0,
                        state: &state,
                        neighbours: &neighbours,
                        deadline: None,
                    })
                    .expect("steps");
                assert!(outcome.status.is_usable());
            },
            BatchSize::PerIteration,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
