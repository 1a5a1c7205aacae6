//! One Chapter 3 trigger (Algorithm 1 steps 5-11, every candidate `H` it tries) on the thesis's
//! agent 1 of Section 3.5. Two representative states:
//! - `start`: `x = [1.5, 0.7]` at `t_0` (neighbours assumed zero, no consistency constraint);
//!   the first candidate `H = H_bar` is accepted, so the trigger is two SCP runs;
//! - `near_origin`: `x = [0.05, -0.005]` after an earlier trigger, where no `H > 1` beats
//!   `V^1` and the trigger runs all `1 + (H_bar - 1)` SCPs: the worst case.
//!
//! Run: `cargo bench -p agent --bench ch3_trigger`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use models::Oscillator;
use nalgebra::{DMatrix, DVector};

use agent::controller::{
    build, Controller, ControllerParams, MinMaxParams, StepContext, TriggerCost,
};

fn thesis_params() -> MinMaxParams {
    MinMaxParams {
        model: Oscillator::thesis(),
        horizon: 5,
        max_interval: 4,
        state_weight_q: DMatrix::from_diagonal_element(2, 2, 0.6),
        coupling_weight_q: DMatrix::from_diagonal_element(2, 2, 0.5),
        input_weight_r: DMatrix::from_element(1, 1, 1.0),
        terminal_weight_p: DMatrix::from_row_slice(2, 2, &[8.05, 2.90, 2.90, 3.48]),
        terminal_level: 6.0f64.sqrt(),
        terminal_gain: DMatrix::from_row_slice(1, 2, &[-0.87, -1.04]),
        h_bar: 1.1,
        consistency_bound: 3.58,
        u_max: 4.0,
        position_max: 1.95,
        w_bound: 0.1,
        v_bound: 0.15,
        max_delay_ticks: 1,
        coupled: true,
        max_scp_iterations: 10,
        trigger_cost: TriggerCost::WorstCase,
    }
}

fn controller() -> Box<dyn Controller> {
    build(&ControllerParams::MinMax(thesis_params())).expect("thesis parameters are valid")
}

fn step(controller: &mut dyn Controller, tick: u64, state: [f64; 2]) -> u64 {
    let state = DVector::from_row_slice(&state);
    let outcome = controller
        .step(&StepContext {
            tick,
            state: &state,
            neighbours: &[],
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
