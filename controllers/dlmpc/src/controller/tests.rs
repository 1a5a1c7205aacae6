//! Closed-loop checks of the Chapter 5 numerics, in one process: three AUVs, each with its own
//! controller, neighbours' broadcasts of the previous tick, the true model with the current
//! (5.31). The end-to-end tests run the same scenarios as real processes.

use crate::auv::{ocean_current_5_31, AuvParams, Integrator};
use crate::setup::{AssumedTrajectory, DlmpcMode, DlmpcSetup, FormationOffset, SineReference};
use msgs::VesselId;
use nalgebra::DVector;

use super::{Dlmpc, DlmpcParams};
use kind::controller::{Controller, Fallback, NeighbourInfo, SolveStatus, StepContext};

pub(crate) fn thesis_setup(mode: DlmpcMode, use_observer: bool, collision: bool) -> DlmpcSetup {
    let offset = |id: u64, offset| FormationOffset {
        vessel: VesselId::new(id).expect("valid id"),
        offset,
    };
    DlmpcSetup {
        model: AuvParams::FALCON,
        model_substeps: 5,
        model_integrator: Integrator::Rk4,
        mode,
        use_observer,
        collision_avoidance: collision,
        horizon: 6,
        tau_max: 1000.0,
        reference: SineReference {
            speed: 0.5,
            amplitude: 1.0,
            omega: 0.5,
            phase: std::f64::consts::FRAC_PI_2,
        },
        formation: vec![
            offset(1, [0.0, 1.0]),
            offset(2, [0.0, -1.0]),
            offset(3, [-1.0, 0.0]),
        ],
        weight_formation: [1e4, 1e4, 1e3, 10.0, 10.0, 10.0],
        weight_tracking: [1e4, 1e4, 1e3, 1e2, 1e2, 1e2],
        weight_input: [1e-3; 3],
        weight_formation_terminal: [1e4, 1e4, 1e3, 10.0, 10.0, 10.0],
        weight_tracking_terminal: [1e4, 1e4, 1e3, 1e2, 1e2, 1e2],
        collision_at_terminal: true,
        assumed_trajectory: AssumedTrajectory::Shifted,
        collision_gamma: 1e4,
        collision_smoothness: 8.0,
        safety_radius: 0.25,
        gain_kp: [1.0; 3],
        gain_kd: [1.0; 3],
        gain_lambda: [1.0; 3],
        observer_gains: [5.0, 6.0, 8.0],
        observer_substeps: 10,
        scp_max_iterations: 8,
        broadcast_extension: 1,
    }
}

pub(crate) struct Run {
    /// `states[k][i]`
    pub states: Vec<Vec<[f64; 6]>>,
    pub inputs: Vec<Vec<[f64; 3]>>,
    pub lyapunov: Vec<Vec<f64>>,
    pub min_distance_23: f64,
    pub fallbacks: usize,
    pub constraint_violations: usize,
}

const NEIGHBOURS: [&[u16]; 3] = [&[3], &[3], &[1, 2]];

pub(crate) fn simulate(
    setup: &DlmpcSetup,
    initial: [[f64; 6]; 3],
    current: bool,
    ticks: u64,
) -> Run {
    let dt = 0.1;
    let mut controllers: Vec<Dlmpc> = (1..=3u16)
        .map(|agent| {
            Dlmpc::new(&DlmpcParams {
                setup: setup.clone(),
                agent,
                sampling_period_s: dt,
            })
            .expect("builds")
        })
        .collect();
    let mut broadcasts: Vec<(u64, Vec<DVector<f64>>)> = initial
        .iter()
        .map(|x| {
            (
                0,
                controllers[0].initial_broadcast(&DVector::from_column_slice(x)),
            )
        })
        .collect();
    let mut x = initial;
    let mut run = Run {
        states: vec![],
        inputs: vec![],
        lyapunov: vec![],
        min_distance_23: f64::INFINITY,
        fallbacks: 0,
        constraint_violations: 0,
    };
    for tick in 0..ticks {
        let mut next_broadcasts = broadcasts.clone();
        let mut inputs = vec![];
        let mut lyapunov = vec![];
        for (i, controller) in controllers.iter_mut().enumerate() {
            let views: Vec<NeighbourInfo<'_>> = NEIGHBOURS[i]
                .iter()
                .map(|&j| NeighbourInfo {
                    id: j,
                    weight: 1.0,
                    sent_tick: broadcasts[j as usize - 1].0,
                    states: &broadcasts[j as usize - 1].1,
                })
                .collect();
            let state = DVector::from_column_slice(&x[i]);
            let outcome = controller
                .step(&StepContext {
                    tick,
                    state: &state,
                    neighbours: &views,
                    deadline: None,
                })
                .expect("step");
            run.fallbacks += usize::from(outcome.fallback.is_some());
            let d = controller.last_diagnostics().expect("diagnostics");
            if d.lyapunov_rate_applied
                > d.lyapunov_rate_auxiliary + 1e-6 * d.lyapunov_rate_auxiliary.abs().max(1.0)
            {
                run.constraint_violations += 1;
            }
            lyapunov.push(d.lyapunov);
            inputs.push(std::array::from_fn(|k| outcome.inputs[0][k]));
            next_broadcasts[i] = (tick, outcome.broadcast);
        }
        broadcasts = next_broadcasts;
        run.states.push(x.to_vec());
        run.inputs.push(inputs.clone());
        run.lyapunov.push(lyapunov);
        let d23 = ((x[1][0] - x[2][0]).powi(2) + (x[1][1] - x[2][1]).powi(2)).sqrt();
        run.min_distance_23 = run.min_distance_23.min(d23);
        let t = tick as f64 * dt;
        for i in 0..3 {
            x[i] = AuvParams::FALCON.integrate(&x[i], &inputs[i], t, dt, 10, |tt, xx| {
                if current {
                    ocean_current_5_31(tt, xx)
                } else {
                    [0.0; 3]
                }
            });
        }
    }
    run
}

pub(crate) fn mse(setup: &DlmpcSetup, run: &Run) -> [f64; 3] {
    let mut sums = [0.0; 3];
    let mut count = 0.0;
    for (k, xs) in run.states.iter().enumerate() {
        let t = k as f64 * 0.1;
        for (i, x) in xs.iter().enumerate() {
            let p = crate::setup::reference_at(&setup.reference, t, setup.formation[i].offset);
            sums[0] += (x[0] - p.eta[0]).powi(2);
            sums[1] += (x[1] - p.eta[1]).powi(2);
            let e = crate::auv::wrap_angle(x[2] - p.eta[2]);
            sums[2] += e * e;
            count += 1.0;
        }
    }
    sums.map(|s| s / count)
}

const TEST2: [[f64; 6]; 3] = [
    [0.0, 2.0, std::f64::consts::FRAC_PI_2, 0.5, 0.0, 0.0],
    [-0.5, -0.5, 3.0 * std::f64::consts::FRAC_PI_4, 0.5, 0.0, 0.0],
    [-1.5, 1.1, -std::f64::consts::FRAC_PI_2, 0.5, 0.0, 0.0],
];

#[test]
fn dlmpc_with_eso_tracks_better_than_the_auxiliary_law_and_keeps_its_constraints() {
    let mpc_setup = thesis_setup(DlmpcMode::Mpc, true, true);
    let aux_setup = thesis_setup(DlmpcMode::Auxiliary, true, true);
    let mpc = simulate(&mpc_setup, TEST2, true, 150);
    let aux = simulate(&aux_setup, TEST2, true, 150);
    let (m, a) = (mse(&mpc_setup, &mpc), mse(&aux_setup, &aux));
    eprintln!("mse dlmpc {m:?} aux {a:?} fallbacks {}", mpc.fallbacks);
    assert!(m.iter().zip(&a).all(|(m, a)| m < a), "{m:?} vs {a:?}");
    assert_eq!(mpc.constraint_violations, 0);
    let max_input = mpc
        .inputs
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(max_input <= 1000.0);
}

const TEST1: [[f64; 6]; 3] = [
    [0.0, 2.0, std::f64::consts::FRAC_PI_2, 0.4, 0.0, 0.0],
    [-0.5, -0.5, 3.0 * std::f64::consts::FRAC_PI_4, 0.4, 0.0, 0.0],
    [-0.1, 0.1, -std::f64::consts::FRAC_PI_2, 0.4, 0.0, 0.0],
];

#[test]
fn collision_cost_keeps_auvs_2_and_3_apart_and_the_current_without_eso_costs_accuracy() {
    let with_ca = simulate(&thesis_setup(DlmpcMode::Mpc, true, true), TEST1, true, 30);
    assert!(
        with_ca.min_distance_23 >= 0.5,
        "{}",
        with_ca.min_distance_23
    );
    let eso = thesis_setup(DlmpcMode::Auxiliary, true, true);
    let no_eso = thesis_setup(DlmpcMode::Auxiliary, false, true);
    let (a, b) = (
        mse(&eso, &simulate(&eso, TEST2, true, 150)),
        mse(&no_eso, &simulate(&no_eso, TEST2, true, 150)),
    );
    assert!(a[0] < b[0] && a[1] < b[1], "{a:?} vs {b:?}");
}

/// AUV 3 starts heading into AUV 2. Without the collision cost they come closer than 2R; the
/// printed `Gamma = 1e4` keeps them slightly farther apart, and a stronger `Gamma` (1e6) keeps
/// them beyond 2R: the convexified cost acts in the right direction, and its strength is a
/// matter of tuning against `Q_i = 1e4` (docs/ch5.md).
#[test]
fn collision_cost_pushes_crossing_auvs_apart() {
    let init = [
        TEST1[0],
        TEST1[1],
        [0.3, -0.5, std::f64::consts::PI, 0.4, 0.0, 0.0],
    ];
    let without = simulate(&thesis_setup(DlmpcMode::Mpc, true, false), init, false, 40);
    let printed = simulate(&thesis_setup(DlmpcMode::Mpc, true, true), init, false, 40);
    let mut strong_setup = thesis_setup(DlmpcMode::Mpc, true, true);
    strong_setup.collision_gamma = 1e6;
    let strong = simulate(&strong_setup, init, false, 40);
    assert!(without.min_distance_23 < 0.5, "{}", without.min_distance_23);
    assert!(printed.min_distance_23 > without.min_distance_23);
    assert!(strong.min_distance_23 >= 0.5, "{}", strong.min_distance_23);
    assert_eq!(strong.constraint_violations, 0);
}

/// No NaN leaves the controller: a non-finite measurement gives a zero input and `diverged`.
#[test]
fn non_finite_measurement_gives_zero_input_and_diverged() {
    let setup = thesis_setup(DlmpcMode::Mpc, true, true);
    let mut controller = Dlmpc::new(&DlmpcParams {
        setup,
        agent: 1,
        sampling_period_s: 0.1,
    })
    .expect("builds");
    let state = DVector::from_vec(vec![f64::NAN, 2.0, 0.0, 0.4, 0.0, 0.0]);
    let outcome = controller
        .step(&StepContext {
            tick: 3,
            state: &state,
            neighbours: &[],
            deadline: None,
        })
        .expect("a result, not an error");
    assert!(outcome.inputs.iter().flatten().all(|u| *u == 0.0));
    assert!(outcome.broadcast.iter().flatten().all(|x| x.is_finite()));
    assert!(controller.last_diagnostics().expect("diagnostics").diverged);
}

/// A step whose budget is spent stops its SCP before the first subproblem and returns the
/// candidate, the saturated auxiliary law first, as the documented fallback, at once; a budget
/// the step keeps changes nothing.
#[test]
fn a_step_out_of_budget_returns_the_auxiliary_law_in_time() {
    use std::time::{Duration, Instant};
    let controller = |mode| {
        Dlmpc::new(&DlmpcParams {
            setup: thesis_setup(mode, true, true),
            agent: 1,
            sampling_period_s: 0.1,
        })
        .expect("builds")
    };
    let state = DVector::from_vec(vec![0.5, 2.0, 0.0, 0.4, 0.0, 0.0]);
    let step = |controller: &mut Dlmpc, budget: Option<Duration>| {
        let started = Instant::now();
        let outcome = controller
            .step(&StepContext {
                tick: 3,
                state: &state,
                neighbours: &[],
                deadline: budget.map(|b| started + b),
            })
            .expect("steps");
        (outcome, started.elapsed())
    };
    let budget = Duration::from_micros(1);
    let (cut, took) = step(&mut controller(DlmpcMode::Mpc), Some(budget));
    assert_eq!(cut.status, SolveStatus::MaxTime);
    assert_eq!(cut.fallback, Some(Fallback::AuxiliaryLaw));
    assert!(cut.budget_missed);
    assert!(took < budget + Duration::from_millis(20), "{took:?}");
    let (law, _) = step(&mut controller(DlmpcMode::Auxiliary), None);
    assert_eq!(cut.inputs[0], law.inputs[0]);
    let (free, _) = step(&mut controller(DlmpcMode::Mpc), None);
    let (kept, _) = step(
        &mut controller(DlmpcMode::Mpc),
        Some(Duration::from_secs(60)),
    );
    assert!(
        !kept.budget_missed && kept.fallback.is_none(),
        "{:?}",
        kept.status
    );
    assert_eq!((kept.inputs, kept.status), (free.inputs, free.status));
}
