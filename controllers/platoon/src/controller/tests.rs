//! Numerics of the platoon controller: the reference, the linearisation, the subproblem, the
//! candidate, and a closed loop of the thesis's seven vessels run in-process (no IPC) against
//! a fine RK4 integration of (6.2) with the ancillary law and the disturbances of Table 6.3.

use std::f64::consts::PI;

use crate::params::{AncillaryGains, NominalStart, PlatoonWeights};
use crate::profile::SpeedProfile;
use crate::setup::{PlatoonMember, TubePlatoonSetup};
use crate::surge::SurgeParams;
use nalgebra::DVector;

use super::nominal::{Member, Reference};
use super::{TubePlatoon, TubePlatoonParams};
use kind::controller::SolveStatus;
use kind::{Controller, NeighbourInfo, StepContext};

const MASS: [f64; 7] = [17.0, 20.0, 15.0, 15.6, 16.3, 14.3, 17.6];
const LINEAR: [f64; 7] = [-0.72, -0.8, -1.3, -1.7, -1.35, -1.0, -1.2];
const QUADRATIC: [f64; 7] = [-2.05, -2.0, -1.6, -2.3, -1.8, -1.3, -1.3];
const BOUND: [f64; 7] = [20.67, 22.16, 21.32, 22.93, 26.24, 26.02, 21.38];
const KP: [f64; 7] = [6.0, 7.0, 9.0, 4.0, 9.0, 10.0, 8.0];
const KD: [f64; 7] = [6.0, 8.0, 6.0, 4.0, 8.0, 8.0, 7.0];
const AMPLITUDE: [f64; 7] = [4.5, 5.0, 5.5, 5.3, 6.1, 5.89, 6.0];
const FREQUENCY: [f64; 7] = [0.5, 0.7, 0.8, 0.75, 0.9, 0.8, 0.65];
const PHASE: [f64; 7] = [0.5, 0.0, 1.0 / 3.0, -0.25, 0.2, 2.0 / 3.0, -1.0 / 6.0];
const TUBE_X: f64 = 0.15;

fn profile() -> SpeedProfile {
    crate::profile::thesis_profile()
}

fn surge(i: usize) -> SurgeParams {
    SurgeParams {
        mass_x: MASS[i],
        linear_drag: LINEAR[i],
        quadratic_drag: QUADRATIC[i],
    }
}

fn platoon_member(i: usize, robust: bool) -> PlatoonMember {
    PlatoonMember {
        index: i as u32,
        surge: surge(i),
        nominal_input_bound: if robust { BOUND[i] } else { 40.0 },
        tube_position_bound: if robust { TUBE_X } else { 0.0 },
    }
}

pub(super) fn thesis_setup(i: usize, robust: bool) -> TubePlatoonSetup {
    TubePlatoonSetup {
        own: platoon_member(i, robust),
        predecessor: (i > 0).then(|| platoon_member(i - 1, robust)),
        ancillary: robust.then(|| AncillaryGains {
            k_p: KP[i],
            k_d: KD[i],
            nominal_input_bound: BOUND[i],
            tube_position_bound: TUBE_X,
        }),
        nominal_start: NominalStart::Propagated,
        reference_speed: profile(),
        spacing_m: 2.5,
        safe_distance_m: 0.5,
        horizon: 5,
        terminal_level: 0.2,
        assumed_bound: 0.5,
        weights: PlatoonWeights {
            q: [1e3, 1e2],
            q_pred: [1e3, 1e2],
            p: [1e4, 1e3],
            p_pred: [1e4, 1e3],
            h: [1e2, 10.0],
            f: [1e2, 1e2],
            r: 1e-4,
            r_pred: 1e-4,
        },
        terminal_gain: [10.0, 20.0],
        scp_max_iterations: 8,
        scp_tolerance: 1e-4,
        plan_points: 11,
    }
}

fn reference() -> Reference {
    Reference {
        speed: profile(),
        spacing_m: 2.5,
        period_s: 0.1,
        substeps: 10,
    }
}

#[test]
fn linearisation_matches_the_map() {
    let r = reference();
    let m = Member {
        index: 0,
        surge: surge(0),
        input_bound: 40.0,
        tube_position_bound: 0.0,
    };
    let (q, u) = ([0.3, 1.2], 9.0);
    let lin = r.linearise(&m, q, u);
    let moved = r.step(&m, [q[0] + 0.2, q[1] + 0.01], u + 0.5);
    let predicted = [
        lin.value[0] + 0.2 + lin.psi_mu * 0.01 + lin.psi_u * 0.5,
        lin.value[1] + lin.phi_mu * 0.01 + lin.phi_u * 0.5,
    ];
    assert!(
        (moved[0] - predicted[0]).abs() < 1e-5,
        "{moved:?} {predicted:?}"
    );
    assert!(
        (moved[1] - predicted[1]).abs() < 1e-5,
        "{moved:?} {predicted:?}"
    );
    // d mu+ / d u is about T / M for a short period.
    assert!((lin.phi_u - 0.1 / 17.0).abs() < 2e-4, "{}", lin.phi_u);
    // The value is the map's own, and the derivatives those of the discrete map (central
    // differences of it, accurate to about 1e-10 with this step).
    assert_eq!(lin.value, r.step(&m, q, u));
    let d = 1e-6;
    let central = |dq: [f64; 2], du: f64| {
        let plus = r.step(&m, [q[0] + dq[0], q[1] + dq[1]], u + du);
        let minus = r.step(&m, [q[0] - dq[0], q[1] - dq[1]], u - du);
        [
            (plus[0] - minus[0]) / (2.0 * d),
            (plus[1] - minus[1]) / (2.0 * d),
        ]
    };
    let by_speed = central([0.0, d], 0.0);
    let by_input = central([0.0, 0.0], d);
    for (exact, differenced) in [
        (lin.psi_mu, by_speed[0]),
        (lin.phi_mu, by_speed[1]),
        (lin.psi_u, by_input[0]),
        (lin.phi_u, by_input[1]),
    ] {
        assert!(
            (exact - differenced).abs() < 1e-8,
            "{exact} vs {differenced}"
        );
    }
}

#[test]
fn feedforward_keeps_the_reference_exactly_in_a_cruise() {
    let r = reference();
    let m = Member {
        index: 3,
        surge: surge(3),
        input_bound: 40.0,
        tube_position_bound: 0.0,
    };
    let mut errors = vec![[0.0, 0.0]; 6];
    let inputs: Vec<f64> = (0..5).map(|j| r.feedforward(&m, j as f64 * 0.1)).collect();
    r.roll_out(&m, 0.0, [0.0, 0.0], &inputs, &mut errors);
    assert!(
        errors
            .iter()
            .all(|z| z[0].abs() < 1e-12 && z[1].abs() < 1e-12),
        "{errors:?}"
    );
}

/// One vessel's true state, integrated finely with the ancillary law of its last plan.
struct Truth {
    q: [f64; 2],
}

fn simulate(robust: bool, ticks: u64) -> Stats {
    let mut controllers: Vec<TubePlatoon> = (0..7)
        .map(|i| {
            TubePlatoon::new(&TubePlatoonParams {
                setup: thesis_setup(i, robust),
                sampling_period_s: 0.1,
            })
            .expect("builds")
        })
        .collect();
    let mut truth: Vec<Truth> = (0..7)
        .map(|i| Truth {
            q: [-2.5 * i as f64, 1.0],
        })
        .collect();
    let mut broadcasts: Vec<(u64, Vec<DVector<f64>>)> = controllers
        .iter()
        .map(|c| (0, c.initial_broadcast(&DVector::zeros(2))))
        .collect();
    let mut stats = Stats::default();
    for tick in 0..ticks {
        let t = tick as f64 * 0.1;
        let mut next_broadcasts = broadcasts.clone();
        for i in 0..7 {
            let state = DVector::from_column_slice(&truth[i].q);
            let neighbours: Vec<NeighbourInfo<'_>> = if i == 0 {
                vec![]
            } else {
                vec![NeighbourInfo {
                    id: i as u16,
                    weight: 1.0,
                    sent_tick: broadcasts[i - 1].0,
                    states: &broadcasts[i - 1].1,
                }]
            };
            let ctx = StepContext {
                tick,
                state: &state,
                neighbours: &neighbours,
                deadline: None,
            };
            let outcome = controllers[i].step(&ctx).expect("steps");
            if !outcome.status.is_usable() {
                stats.fallbacks += 1;
            }
            assert_ne!(outcome.status, SolveStatus::Skipped);
            let plan = outcome.ancillary.expect("plan");
            let u_bar = outcome.inputs[0][0];
            let bound = if robust { BOUND[i] } else { 40.0 };
            let nominal_max = outcome
                .inputs
                .iter()
                .map(|u| u[0].abs())
                .fold(0.0, f64::max);
            assert!(
                nominal_max <= bound,
                "ASV {i} tick {tick}: nominal {nominal_max} > {bound}"
            );
            let s = surge(i);
            let substeps = 100;
            let h = 0.1 / substeps as f64;
            for k in 0..substeps {
                let time = t + k as f64 * h;
                let nominal = {
                    let pos = k as f64 / substeps as f64 * 10.0;
                    let a = pos.floor() as usize;
                    let f = pos - a as f64;
                    let (p, q) = (&plan.nominal_states[a], &plan.nominal_states[a + 1]);
                    [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])]
                };
                let q = truth[i].q;
                let e = [q[0] - nominal[0], q[1] - nominal[1]];
                let feedback = -(plan.gain[0][0] * e[0] + plan.gain[0][1] * e[1]);
                let u = u_bar + feedback;
                stats.max_input = stats.max_input.max(u.abs());
                stats.max_feedback = stats.max_feedback.max(feedback.abs());
                stats.max_tube_x = stats.max_tube_x.max(e[0].abs());
                stats.max_tube_v = stats.max_tube_v.max(e[1].abs());
                let w = AMPLITUDE[i] * (FREQUENCY[i] * PI * time + PHASE[i] * PI).sin();
                let accel = s.acceleration(q[1], u + w);
                truth[i].q = [q[0] + h * q[1], q[1] + h * accel];
            }
            next_broadcasts[i] = (tick, outcome.broadcast);
        }
        for i in 1..7 {
            let margin = truth[i - 1].q[0] - truth[i].q[0] - 0.5;
            stats.min_margin = stats.min_margin.min(margin);
        }
        broadcasts = next_broadcasts;
    }
    stats.final_nominal = broadcasts
        .iter()
        .map(|(_, b)| b[0][0].hypot(b[0][1]))
        .fold(0.0, f64::max);
    stats
}

#[derive(Debug)]
struct Stats {
    max_input: f64,
    max_feedback: f64,
    max_tube_x: f64,
    max_tube_v: f64,
    min_margin: f64,
    final_nominal: f64,
    fallbacks: usize,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            max_input: 0.0,
            max_feedback: 0.0,
            max_tube_x: 0.0,
            max_tube_v: 0.0,
            min_margin: f64::INFINITY,
            final_nominal: 0.0,
            fallbacks: 0,
        }
    }
}

#[test]
fn thesis_platoon_closed_loop_in_process() {
    let robust = simulate(true, 60);
    let nominal = simulate(false, 60);
    eprintln!("robust:  {robust:?}\nnominal: {nominal:?}");
    assert!(robust.max_input <= 40.0, "{robust:?}");
    assert!(robust.min_margin >= 0.0, "{robust:?}");
    assert!(robust.max_tube_x <= TUBE_X, "{robust:?}");
    assert!(robust.final_nominal < 0.2, "{robust:?}");
    assert!(nominal.max_tube_x > robust.max_tube_x, "{nominal:?}");
}

/// A predecessor far behind its place makes (6.11j)/(6.11k) infeasible: the step must come back
/// with a named failure, the documented fallback, and a usable plan, not an error.
#[test]
fn an_infeasible_first_step_falls_back_to_the_terminal_law() {
    let mut follower = TubePlatoon::new(&TubePlatoonParams {
        setup: thesis_setup(1, true),
        sampling_period_s: 0.1,
    })
    .expect("builds");
    // The predecessor's broadcast says it is 1.5 m behind its desired position.
    let broadcast: Vec<DVector<f64>> = (0..6)
        .map(|_| DVector::from_vec(vec![-1.5, 0.0, 2.77]))
        .collect();
    let neighbours = [NeighbourInfo {
        id: 1,
        weight: 1.0,
        sent_tick: 0,
        states: &broadcast,
    }];
    let state = DVector::from_vec(vec![-2.5, 1.0]);
    let outcome = follower
        .step(&StepContext {
            tick: 0,
            state: &state,
            neighbours: &neighbours,
            deadline: None,
        })
        .expect("a failed solve is an outcome, not an error");
    assert!(!outcome.status.is_usable(), "{:?}", outcome.status);
    assert_eq!(
        outcome.fallback,
        Some(kind::controller::Fallback::PredesignedSaturated)
    );
    assert_eq!(outcome.inputs.len(), 5);
    assert!(outcome.inputs.iter().all(|u| u[0].abs() <= BOUND[1]));
    assert!(outcome.ancillary.is_some());
}

/// The subproblem's bounds hold in a solved step and the broadcast has the right shape.
#[test]
fn a_solved_step_respects_the_tightened_bound_and_broadcasts_three_values() {
    let mut lead = TubePlatoon::new(&TubePlatoonParams {
        setup: thesis_setup(0, true),
        sampling_period_s: 0.1,
    })
    .expect("builds");
    assert_eq!(lead.broadcast_dim(2), 3);
    // Start in the acceleration phase (t = 1.6 s): the lead needs more than its 20.67 N.
    let tick = 16;
    let state = DVector::from_vec(vec![1.6, 1.0]);
    let outcome = lead
        .step(&StepContext {
            tick,
            state: &state,
            neighbours: &[],
            deadline: None,
        })
        .expect("steps");
    assert_eq!(outcome.status, SolveStatus::Solved);
    assert!(outcome.inputs.iter().all(|u| u[0].abs() <= BOUND[0] + 1e-9));
    assert!(
        outcome.inputs.iter().any(|u| u[0] > BOUND[0] - 1e-3),
        "the bound binds"
    );
    assert_eq!(outcome.broadcast.len(), 6);
    assert!(outcome.broadcast.iter().all(|row| row.len() == 3));
}

/// Propagated (tube MPC): the plan restarts from the previous plan's `z_bar(1)`, whatever the
/// measurement; measured: from the measurement.
#[test]
fn the_nominal_start_follows_the_chosen_mode() {
    let state = DVector::from_vec(vec![0.0, 1.0]);
    let off_plan = DVector::from_vec(vec![0.13, 1.05]);
    for mode in [NominalStart::Propagated, NominalStart::Measured] {
        let mut setup = thesis_setup(0, true);
        setup.nominal_start = mode;
        let mut lead = TubePlatoon::new(&TubePlatoonParams {
            setup,
            sampling_period_s: 0.1,
        })
        .expect("builds");
        let step = |lead: &mut TubePlatoon, tick: u64, state: &DVector<f64>| {
            lead.step(&StepContext {
                tick,
                state,
                neighbours: &[],
                deadline: None,
            })
            .expect("steps")
        };
        let first = step(&mut lead, 0, &state);
        let second = step(&mut lead, 1, &off_plan);
        let start = [second.broadcast[0][0], second.broadcast[0][1]];
        let expected = match mode {
            NominalStart::Propagated => [first.broadcast[1][0], first.broadcast[1][1]],
            // x_des(0.1) = 0.1 m, mu_0 = 1 m/s.
            NominalStart::Measured => [0.13 - 0.1, 0.05],
        };
        assert!(
            (start[0] - expected[0]).abs() < 1e-12 && (start[1] - expected[1]).abs() < 1e-12,
            "{mode:?}: {start:?} vs {expected:?}"
        );
    }
}

const ASSUMED_BOUND_TIGHT: f64 = 0.02;

/// Row generation (qp.rs) against the program with every row, step by step on the same
/// contexts: each subproblem's optimum is unique, so the plans agree to what the SCP itself
/// resolves (it stops when no input moves by more than 1e-4 N); both paths (the relaxation
/// decides, every row needed) are taken.
#[test]
fn row_generation_gives_the_full_programs_plans() {
    let make = |generation: bool| -> Vec<TubePlatoon> {
        (0..7)
            .map(|i| {
                // A tighter (6.11d) than the thesis's, so that its cones bind at some steps.
                let setup = TubePlatoonSetup {
                    assumed_bound: ASSUMED_BOUND_TIGHT,
                    ..thesis_setup(i, true)
                };
                let mut c = TubePlatoon::new(&TubePlatoonParams {
                    setup,
                    sampling_period_s: 0.1,
                })
                .expect("builds");
                c.set_row_generation(generation);
                c
            })
            .collect()
    };
    let (mut generated, mut full) = (make(true), make(false));
    let mut truth: Vec<[f64; 2]> = (0..7).map(|i| [-2.5 * i as f64, 1.0]).collect();
    let mut broadcasts: Vec<(u64, Vec<DVector<f64>>)> = generated
        .iter()
        .map(|c| (0, c.initial_broadcast(&DVector::zeros(2))))
        .collect();
    let mut largest_gap: f64 = 0.0;
    for tick in 0..40 {
        let mut next = broadcasts.clone();
        for i in 0..7 {
            let state = DVector::from_column_slice(&truth[i]);
            let neighbours: Vec<NeighbourInfo<'_>> = (i > 0)
                .then(|| NeighbourInfo {
                    id: i as u16,
                    weight: 1.0,
                    sent_tick: broadcasts[i - 1].0,
                    states: &broadcasts[i - 1].1,
                })
                .into_iter()
                .collect();
            let ctx = StepContext {
                tick,
                state: &state,
                neighbours: &neighbours,
                deadline: None,
            };
            let a = generated[i].step(&ctx).expect("steps");
            let b = full[i].step(&ctx).expect("steps");
            assert_eq!(a.status, b.status, "ASV {i} tick {tick}");
            for (x, y) in a.inputs.iter().zip(&b.inputs) {
                largest_gap = largest_gap.max((x[0] - y[0]).abs());
            }
            let u = a.inputs[0][0];
            let s = surge(i);
            for _ in 0..10 {
                let q = truth[i];
                truth[i] = [q[0] + 0.01 * q[1], q[1] + 0.01 * s.acceleration(q[1], u)];
            }
            next[i] = (tick, a.broadcast);
        }
        broadcasts = next;
    }
    assert!(largest_gap <= 1e-4, "inputs differ by {largest_gap} N");
    let counts = generated
        .iter()
        .map(TubePlatoon::row_generation_counts)
        .fold([0, 0], |acc, c| [acc[0] + c[0], acc[1] + c[1]]);
    assert!(counts[0] > 0 && counts[1] > 0, "paths taken: {counts:?}");
    eprintln!(
        "relaxation decided {} solves, every row needed for {}; inputs within {largest_gap:.1e} N",
        counts[0], counts[1]
    );
}

/// A step whose budget is spent starts no SCP iteration: it returns the candidate (6.16), the
/// terminal law before any plan and the shifted plan after one, at once, as a budget miss.
#[test]
fn a_step_out_of_budget_returns_the_candidate_in_time() {
    use kind::controller::Fallback;
    use std::time::{Duration, Instant};
    let mut lead = TubePlatoon::new(&TubePlatoonParams {
        setup: thesis_setup(0, true),
        sampling_period_s: 0.1,
    })
    .expect("builds");
    let budget = Duration::from_micros(1);
    let mut step = |tick: u64, state: &DVector<f64>, budget: Option<Duration>| {
        let started = Instant::now();
        let outcome = lead
            .step(&StepContext {
                tick,
                state,
                neighbours: &[],
                deadline: budget.map(|b| started + b),
            })
            .expect("steps");
        (outcome, started.elapsed())
    };
    let state = DVector::from_vec(vec![1.6, 1.0]);
    let (first, took) = step(16, &state, Some(budget));
    assert_eq!(first.status, SolveStatus::MaxTime);
    assert_eq!(first.fallback, Some(Fallback::PredesignedSaturated));
    assert!(
        first.budget_missed && took < budget + Duration::from_millis(20),
        "{took:?}"
    );
    assert!(first.inputs.iter().all(|u| u[0].abs() <= BOUND[0] + 1e-9));
    let (solved, _) = step(16, &state, Some(Duration::from_secs(60)));
    assert_eq!(
        (solved.status, solved.budget_missed),
        (SolveStatus::Solved, false)
    );
    let next = DVector::from_vec(vec![1.7, 1.0]);
    let (shifted, took) = step(17, &next, Some(budget));
    assert_eq!(shifted.fallback, Some(Fallback::ShiftedCandidate));
    assert!(
        shifted.budget_missed && took < budget + Duration::from_millis(20),
        "{took:?}"
    );
    assert_eq!(shifted.inputs[0], solved.inputs[1]);
    assert!(shifted.ancillary.is_some());
}
