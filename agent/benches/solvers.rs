//! One Chapter 4 control step, and the same step's polytopic version solved by Clarabel and by
//! OSQP at equal accuracy. Representative state: thesis Example 1 (five agents, delays in
//! [1, 3]) run in-process to tick 10, agent 1.
//!
//! `cargo bench -p agent --bench solvers`

//! Every case is measured twice: wall time (group `ch4_wall`) and the thread's CPU time (group
//! `ch4_cpu`), because the machine's two cores are shared.

mod support;

use std::hint::black_box;

use agent::controller::{Controller, Formulation};
use clarabel::solver::DefaultSettings;
use criterion::measurement::{Measurement, WallTime};
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use support::cpu_time::ThreadCpuTime;

fn wall(c: &mut Criterion<WallTime>) {
    chapter_4_step(c, "ch4_wall");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    chapter_4_step(c, "ch4_cpu");
}

/// `RobustConsensus::step` as the agent runs it (Clarabel's default tolerances, 1e-8), roll-out
/// included, in the given layout. Repeated at the same tick: the tube centre is the plan of the
/// previous call, shifted by 0.
fn step_case<M: Measurement>(group: &mut BenchmarkGroup<'_, M>, name: &str, f: Formulation) {
    let mut fleet = support::fleet_at(support::REPRESENTATIVE_TICK, f);
    fleet.with_next_context(0, |controller, ctx| {
        group.bench_function(name, |b| {
            b.iter(|| black_box(controller.step(ctx).expect("step")))
        });
    });
}

/// Clarabel settings tried on both layouts (presolve and zero dropping off, as the controller
/// builds its solver); the first are Clarabel's defaults.
fn settings_variants() -> Vec<(&'static str, DefaultSettings<f64>)> {
    let controller = DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        ..DefaultSettings::default()
    };
    vec![
        ("1e-8", controller.clone()),
        ("1e-6", support::clarabel_settings()),
        (
            "1e-8_no_refinement",
            DefaultSettings {
                iterative_refinement_enable: false,
                ..controller.clone()
            },
        ),
        (
            "1e-8_refine_1e-9",
            DefaultSettings {
                iterative_refinement_reltol: 1e-9,
                iterative_refinement_abstol: 1e-9,
                ..controller.clone()
            },
        ),
        (
            "1e-8_no_equilibration",
            DefaultSettings {
                equilibrate_enable: false,
                ..controller
            },
        ),
    ]
}

fn chapter_4_step<M: Measurement>(c: &mut Criterion<M>, group_name: &str) {
    let mut group = c.benchmark_group(group_name);
    step_case(&mut group, "robust_consensus_step", Formulation::Condensed);
    // The layout the controller used before (states as variables, dynamics as equalities).
    step_case(
        &mut group,
        "robust_consensus_step_sparse",
        Formulation::Sparse,
    );

    for (layout, formulation) in [
        ("condensed", Formulation::Condensed),
        ("sparse", Formulation::Sparse),
    ] {
        let mut fleet = support::fleet_at(support::REPRESENTATIVE_TICK, formulation);
        let program = support::conic_program(&mut fleet, 0);
        for (variant, settings) in settings_variants() {
            let name = format!("{layout}_clarabel_{variant}");
            let mut solver = support::clarabel_with(&program, settings);
            support::clarabel_solve(&mut solver).expect("solved");
            eprintln!("{name}: {} iterations", solver.info.iterations);
            group.bench_function(name, |b| {
                b.iter(|| black_box(support::clarabel_solve(&mut solver).expect("solved")))
            });
        }
    }

    // The solver comparisons below use the sparse program (section 1 of BENCHMARKS.md).
    let mut fleet = support::fleet_at(support::REPRESENTATIVE_TICK, Formulation::Sparse);
    let conic = support::conic_program(&mut fleet, 0);
    let mut solver = support::clarabel(&conic);
    support::clarabel_solve(&mut solver).expect("solved");
    eprintln!(
        "conic_clarabel_1e-6 (sparse): {} iterations",
        solver.info.iterations
    );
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
    let mut previous_fleet =
        support::fleet_at(support::REPRESENTATIVE_TICK - 1, Formulation::Sparse);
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

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
