//! One Chapter 3 trigger (Algorithm 1 steps 5-11, every candidate `H` it tries) of agent 1 of
//! `scenarios/ch3-st-dmpc.toml` (thesis Section 3.5), neighbours at their initial broadcast.
//! Two representative states:
//! - `start`: `x = [1.5, 0.7]` at `t_0` (neighbours assumed zero, no consistency constraint);
//!   the first candidate `H = H_bar` is accepted, so the trigger is two SCP runs;
//! - `near_origin`: `x = [0.05, -0.005]` after an earlier trigger, where no `H > 1` beats
//!   `V^1` and the trigger runs all `1 + (H_bar - 1)` SCPs: the worst case.
//!
//! Run: `cargo bench -p minmax --bench trigger`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use kind::{Controller, StepContext};
use nalgebra::DVector;

/// Agent 1 of `scenarios/ch3-st-dmpc.toml`, as the coordinator serves it.
fn controller() -> Box<dyn Controller> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ch3-st-dmpc.toml");
    let scenario = scenario::load(&path, &kinds::REGISTRY).expect("the ch3 scenario loads");
    let run = msgs::RunId::new("bench").expect("valid run id");
    let setups = coordinator::serve::agent_setups(&scenario, &run).expect("setups");
    agent::build_controller(&setups[0], &kinds::REGISTRY).expect("builds")
}

fn step(controller: &mut dyn Controller, tick: u64, state: [f64; 2]) -> u64 {
    let state = DVector::from_row_slice(&state);
    let outcome = controller
        .step(&StepContext {
            tick,
            state: &state,
            neighbours: &[],
            deadline: None,
        })
        .expect("step");
    outcome.hold_ticks
}

fn trigger(c: &mut Criterion) {
    let mut group = c.benchmark_group("ch3_trigger");
    group.bench_function("start", |b| {
        b.iter_batched(
            controller,
            |mut controller| step(controller.as_mut(), 0, [1.5, 0.7]),
            BatchSize::SmallInput,
        );
    });
    group.bench_function("near_origin", |b| {
        b.iter_batched(
            || {
                let mut controller = controller();
                step(controller.as_mut(), 0, [0.06, -0.004]);
                controller
            },
            |mut controller| step(controller.as_mut(), 1, [0.05, -0.005]),
            BatchSize::SmallInput,
        );
    });
    group.finish();
}

criterion_group!(benches, trigger);
criterion_main!(benches);
