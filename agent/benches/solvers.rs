//! One Chapter 4 control step, and the same step's polytopic version solved by Clarabel and by
//! OSQP at equal accuracy. Representative state: thesis Example 1 (five agents, delays in
//! [1, 3]) run in-process to tick 10, agent 1.
//!
//! `cargo bench -p agent --bench solvers`

mod support;

use std::hint::black_box;

use agent::controller::Controller;
use criterion::{criterion_group, criterion_main, Criterion};

fn chapter_4_step(c: &mut Criterion) {
    let mut fleet = support::fleet_at(support::REPRESENTATIVE_TICK);
    let mut group = c.benchmark_group("ch4");
    // The step as the agent runs it (Clarabel's default tolerances, 1e-8), roll-out included.
    // Repeated at the same tick: the tube centre is the plan of the previous call, shifted by 0.
    fleet.with_next_context(0, |controller, ctx| {
        group.bench_function("robust_consensus_step", |b| {
            b.iter(|| black_box(controller.step(ctx).expect("step")))
        });
    });

    let conic = support::conic_program(&mut fleet, 0);
    let mut solver = support::clarabel(&conic);
    group.bench_function("conic_clarabel_1e-6", |b| {
        b.iter(|| black_box(support::clarabel_solve(&mut solver).expect("solved")))
    });

    let polytopic = conic.polytopic_inner().expect("polytopic");
    let mut solver = support::clarabel(&polytopic.to_conic());
    group.bench_function("polytopic_clarabel_1e-6", |b| {
        b.iter(|| black_box(support::clarabel_solve(&mut solver).expect("solved")))
    });

    let mut cold = support::osqp(&polytopic, &support::osqp_settings(false));
    group.bench_function("polytopic_osqp_1e-6_cold", |b| {
        b.iter(|| black_box(support::osqp_solve(&mut cold).expect("solved")))
    });

    // Warm start as a receding-horizon loop would use it: from the previous tick's solution.
    let mut previous_fleet = support::fleet_at(support::REPRESENTATIVE_TICK - 1);
    let previous = support::conic_program(&mut previous_fleet, 0)
        .polytopic_inner()
        .expect("polytopic");
    let mut warm = support::osqp(&previous, &support::osqp_settings(true));
    let (x, y, _) = support::osqp_solve(&mut warm).expect("previous tick solved");
    let mut warm = support::osqp(&polytopic, &support::osqp_settings(true));
    group.bench_function("polytopic_osqp_1e-6_warm", |b| {
        b.iter(|| {
            warm.warm_start(&x, &y);
            black_box(support::osqp_solve(&mut warm).expect("solved"))
        })
    });
    group.finish();
}

criterion_group!(benches, chapter_4_step);
criterion_main!(benches);
