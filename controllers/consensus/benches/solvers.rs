//! One Chapter 4 control step, and the same step's polytopic version solved by Clarabel, by
//! OSQP and by the project's dense solver of the condensed program at equal accuracy.
//! Representative state: thesis Example 1 (five agents, delays in [1, 3]) run in-process to
//! tick 10, agent 1.
//!
//! `cargo bench -p consensus --bench solvers`

//! Every case is measured twice: wall time (group `ch4_wall`) and the thread's CPU time (group
//! `ch4_cpu`), because the machine's two cores are shared.

mod support;

use std::hint::black_box;

use clarabel::solver::DefaultSettings;
use consensus::{CondensedShape, Controller, SolveOptions};
use criterion::measurement::{Measurement, WallTime};
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use support::cpu_time::ThreadCpuTime;

fn wall(c: &mut Criterion<WallTime>) {
    chapter_4_step(c, "ch4_wall");
}

fn cpu(c: &mut Criterion<ThreadCpuTime>) {
    chapter_4_step(c, "ch4_cpu");
}

/// Where a step case is taken: Example 1 run in-process to `tick`, then `agent`'s step.
#[derive(Clone, Copy)]
struct At {
    tick: u64,
    agent: usize,
}

/// The representative state (module header), agent 1.
const REPRESENTATIVE: At = At {
    tick: support::REPRESENTATIVE_TICK,
    agent: 0,
};
/// A state where a cone is active at the optimum (tick 1, agent 5: the relaxation's minimiser
/// leaves a cone, so the optimum lies on one), the case Clarabel used to solve and the dense
/// solver now does.
const CONE_ACTIVE: At = At { tick: 1, agent: 4 };

/// How a step case is repeated.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Repeat {
    /// At the same tick, the tube centre being the plan of the previous call, shifted by 0 (as
    /// the cases were first measured).
    OnOwnPlan,
    /// From the same state each time: the controller's memory is put back before each step.
    FromSameState,
}

/// `RobustConsensus::step` of `at.agent` (neighbour sums, tube centre, `b`, solve, roll-out)
/// with `options`, repeated as `repeat` says.
fn step_case<M: Measurement>(
    group: &mut BenchmarkGroup<'_, M>,
    name: &str,
    (at, repeat): (At, Repeat),
    options: &SolveOptions,
) {
    let (agent, fleet) = (at.agent, support::example_1_fleet_with(options));
    let mut fleet = support::advance(fleet, at.tick);
    fleet.with_next_context(agent, |controller, ctx| {
        let memory = controller.memory();
        let before = controller.solve_paths();
        controller.step(ctx).expect("step");
        let after = controller.solve_paths();
        let path = match () {
            () if after.law > before.law => "c = 0 (law feasible)",
            () if after.relaxation > before.relaxation => "input relaxation",
            () if after.condensed_by_multiplier > before.condensed_by_multiplier => {
                "the terminal multiplier's search (condensed)"
            }
            () if after.condensed_by_multipliers > before.condensed_by_multipliers => {
                "the terminal and then several cones' multiplier searches (condensed)"
            }
            () if after.condensed > before.condensed => "the dense solver (condensed)",
            () => "Clarabel",
        };
        eprintln!("{name}: solved by {path}");
        group.bench_function(name, |b| {
            b.iter(|| {
                if repeat == Repeat::FromSameState {
                    controller.restore_memory(&memory);
                }
                black_box(controller.step(ctx).expect("step"))
            })
        });
    });
}

/// Clarabel settings tried on the step's conic program, all at the default tolerances 1e-8
/// (presolve and zero dropping off, as the controller builds its solver). Only those that leave
/// the plans unchanged (`agent/src/controller/tests/settings.rs`) can be used by the controller.
fn settings_variants() -> Vec<(&'static str, DefaultSettings<f64>)> {
    let defaults = DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        ..DefaultSettings::default()
    };
    let variant = |f: fn(&mut DefaultSettings<f64>)| {
        let mut settings = defaults.clone();
        f(&mut settings);
        settings
    };
    vec![
        ("1e-8", defaults.clone()),
        (
            "1e-8_refine_max_1",
            variant(|s| s.iterative_refinement_max_iter = 1),
        ),
        (
            "1e-8_refine_to_1e-10",
            variant(|s| {
                s.iterative_refinement_reltol = 1e-10;
                s.iterative_refinement_abstol = 1e-10;
            }),
        ),
        (
            "1e-8_no_refinement",
            variant(|s| s.iterative_refinement_enable = false),
        ),
        (
            "1e-8_no_equilibration",
            variant(|s| s.equilibrate_enable = false),
        ),
    ]
}

fn chapter_4_step<M: Measurement>(c: &mut Criterion<M>, group_name: &str) {
    let mut group = c.benchmark_group(group_name);
    // The step as the agent runs it; agent 1's input bound is active (the law alone breaks it)
    // and the cones are not, so the input relaxation answers; beside it the same step solved by
    // Clarabel (the controller before the relaxation).
    let controller = SolveOptions::default();
    step_case(
        &mut group,
        "robust_consensus_step",
        (REPRESENTATIVE, Repeat::OnOwnPlan),
        &controller,
    );
    let clarabel_only = SolveOptions {
        input_relaxation: false,
        condensed: false,
        ..controller.clone()
    };
    step_case(
        &mut group,
        "robust_consensus_step_clarabel",
        (REPRESENTATIVE, Repeat::OnOwnPlan),
        &clarabel_only,
    );
    // The same step with the relaxation off and the terminal multiplier's search off (whose
    // first box QP is the relaxation itself): the dense interior-point solver of the condensed
    // problem answers.
    let dense_only = SolveOptions {
        input_relaxation: false,
        terminal_multiplier: false,
        ..controller.clone()
    };
    step_case(
        &mut group,
        "robust_consensus_step_dense",
        (REPRESENTATIVE, Repeat::OnOwnPlan),
        &dense_only,
    );
    // A step with a cone active at the optimum: as the agent runs it (the terminal cone's
    // multiplier searched for, then the multipliers of it and the tube cone that answer
    // misses), with the dense solver after the terminal search, with it over the terminal
    // cone first, with it over every cone at once, and by Clarabel (the controller before the
    // dense solver).
    step_case(
        &mut group,
        "robust_consensus_step_cone_active",
        (CONE_ACTIVE, Repeat::FromSameState),
        &controller,
    );
    let terminal_search_only = SolveOptions {
        cone_multipliers: false,
        ..controller.clone()
    };
    step_case(
        &mut group,
        "robust_consensus_step_cone_active_terminal_search",
        (CONE_ACTIVE, Repeat::FromSameState),
        &terminal_search_only,
    );
    let interior_point = SolveOptions {
        terminal_multiplier: false,
        ..controller.clone()
    };
    step_case(
        &mut group,
        "robust_consensus_step_cone_active_interior_point",
        (CONE_ACTIVE, Repeat::FromSameState),
        &interior_point,
    );
    let all_cones = SolveOptions {
        cone_generation: false,
        ..controller.clone()
    };
    step_case(
        &mut group,
        "robust_consensus_step_cone_active_all_cones",
        (CONE_ACTIVE, Repeat::FromSameState),
        &all_cones,
    );
    let without_dense = SolveOptions {
        condensed: false,
        ..controller.clone()
    };
    step_case(
        &mut group,
        "robust_consensus_step_cone_active_clarabel",
        (CONE_ACTIVE, Repeat::FromSameState),
        &without_dense,
    );
    // Agent 2 at the same tick: the predesigned law is feasible, c = 0 is taken without a solve,
    // beside the same step always solving (the controller before the shortcut).
    let law_feasible = At {
        agent: 1,
        ..REPRESENTATIVE
    };
    step_case(
        &mut group,
        "robust_consensus_step_law_feasible",
        (law_feasible, Repeat::OnOwnPlan),
        &controller,
    );
    let always_solve = SolveOptions {
        law_shortcut: false,
        ..controller
    };
    step_case(
        &mut group,
        "robust_consensus_step_law_feasible_solved",
        (law_feasible, Repeat::OnOwnPlan),
        &always_solve,
    );

    let mut fleet = support::fleet_at(support::REPRESENTATIVE_TICK);
    let conic = support::conic_program(&mut fleet, 0);
    for (variant, settings) in settings_variants() {
        let name = format!("conic_clarabel_{variant}");
        let mut solver = support::clarabel_with(&conic, settings);
        support::clarabel_solve(&mut solver).expect("solved");
        eprintln!("{name}: {} iterations", solver.info.iterations);
        group.bench_function(name, |b| {
            b.iter(|| black_box(support::clarabel_solve(&mut solver).expect("solved")))
        });
    }

    let mut solver = support::clarabel(&conic);
    group.bench_function("conic_clarabel_1e-6", |b| {
        b.iter(|| black_box(support::clarabel_solve(&mut solver).expect("solved")))
    });

    // The same step condensed to its inputs, by the project's dense solver (the controller's
    // path for the steps the shortcuts leave), at the controller's tolerances.
    let mut dense = support::condensed_program(&mut fleet, 0, CondensedShape::Cones, 1e-8);
    eprintln!("conic_dense_1e-8: {:?} iterations", dense.solve());
    group.bench_function("conic_dense_1e-8", |b| {
        b.iter(|| black_box(dense.solve().expect("solved")))
    });

    let polytopic = conic.polytopic_inner().expect("polytopic");
    let mut dense = support::condensed_program(
        &mut fleet,
        0,
        CondensedShape::InnerBoxes,
        support::TOLERANCE,
    );
    eprintln!("polytopic_dense_1e-6: {:?} iterations", dense.solve());
    group.bench_function("polytopic_dense_1e-6", |b| {
        b.iter(|| black_box(dense.solve().expect("solved")))
    });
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

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
