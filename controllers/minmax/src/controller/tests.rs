//! The Chapter 3 controller in an in-process closed loop of the thesis's five agents (Section
//! 3.5): the plant is the same `crate::model::Oscillator` with the actual signals of note 1, each
//! agent computes only at its own triggering instants, and a broadcast sent at `t` is usable
//! from `t + 1` (note 12: one step means no delay).

use crate::model::Oscillator;
use nalgebra::{DMatrix, DVector};

use super::{MinMax, MinMaxParams, TriggerCost};
use kind::controller::{Controller, NeighbourInfo, StepContext};

const TICKS: u64 = 50;

pub fn thesis_params(max_interval: usize, coupled: bool) -> MinMaxParams {
    MinMaxParams {
        model: Oscillator::thesis(),
        horizon: 5,
        max_interval,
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
        coupled,
        max_scp_iterations: 10,
        trigger_cost: TriggerCost::WorstCase,
    }
}

/// `N_1 = {2}, N_2 = {1, 5}, N_3 = {2, 4}, N_4 = {3}, N_5 = {2}` (0-based here).
const NEIGHBOURS: [&[usize]; 5] = [&[1], &[0, 4], &[1, 3], &[2], &[1]];
const INITIAL: [[f64; 2]; 5] = [
    [1.5, 0.7],
    [-0.5, -1.1],
    [-2.0, 0.5],
    [0.7, -1.0],
    [1.95, 0.0],
];

#[derive(Debug, Default)]
struct Outcome {
    performance_index: f64,
    average_sampling_time_s: f64,
    max_abs_input: f64,
    max_abs_position_after_start: f64,
    fallbacks: usize,
    consistency_active: usize,
    final_norm: f64,
    /// Median wall time of a trigger, microseconds (diagnostic only, never asserted).
    median_trigger_us: u64,
}

fn actual_disturbance(time_s: f64) -> [f64; 2] {
    use std::f64::consts::PI;
    [
        0.15 * (time_s / (3.0 * PI)).cos(),
        0.1 * (time_s / (4.0 * PI)).sin(),
    ]
}

fn closed_loop(max_interval: usize, coupled: bool) -> Outcome {
    closed_loop_with(&thesis_params(max_interval, coupled))
}

fn closed_loop_with(params: &MinMaxParams) -> Outcome {
    let model = Oscillator::thesis();
    let mut agents: Vec<MinMax> = (0..5)
        .map(|_| MinMax::new(params).expect("valid"))
        .collect();
    let mut states = INITIAL;
    // Latest broadcast usable by receivers: (sent tick, states), and what was sent this tick.
    let zero = agents[0].initial_broadcast(&DVector::zeros(2));
    let mut delivered: Vec<(u64, Vec<DVector<f64>>)> = vec![(0, zero); 5];
    let mut plans: Vec<(u64, Vec<f64>)> = vec![(0, vec![]); 5];
    let mut next_trigger = [0u64; 5];
    let mut triggers = [0usize; 5];
    let mut out = Outcome::default();
    let mut trigger_us = Vec::new();
    let q = 0.6;
    let qij = 0.5;
    for tick in 0..TICKS {
        let mut sent = Vec::new();
        let mut inputs = [0.0; 5];
        for i in 0..5 {
            if tick >= next_trigger[i] {
                let views: Vec<NeighbourInfo<'_>> = NEIGHBOURS[i]
                    .iter()
                    .map(|&j| NeighbourInfo {
                        id: j as u16 + 1,
                        weight: 1.0,
                        sent_tick: delivered[j].0,
                        states: &delivered[j].1,
                    })
                    .collect();
                let state = DVector::from_row_slice(&states[i]);
                let step = agents[i]
                    .step(&StepContext {
                        tick,
                        state: &state,
                        neighbours: &views,
                        deadline: None,
                    })
                    .expect("step");
                out.fallbacks += usize::from(step.fallback.is_some());
                out.consistency_active += usize::from(step.consistency_active);
                trigger_us.push(step.solve_time_us);
                triggers[i] += 1;
                next_trigger[i] = tick + step.hold_ticks;
                plans[i] = (tick, step.inputs.iter().map(|u| u[0]).collect());
                if !step.broadcast.is_empty() {
                    sent.push((i, step.broadcast));
                }
            }
            let (from, plan) = &plans[i];
            inputs[i] = plan.get((tick - from) as usize).copied().unwrap_or(0.0);
        }
        for i in 0..5 {
            let x = states[i];
            let coupling: f64 = NEIGHBOURS[i]
                .iter()
                .map(|&j| qij * ((x[0] - states[j][0]).powi(2) + (x[1] - states[j][1]).powi(2)))
                .sum();
            out.performance_index +=
                (q * (x[0] * x[0] + x[1] * x[1]) + coupling + inputs[i].powi(2)) / 5.0;
            out.max_abs_input = out.max_abs_input.max(inputs[i].abs());
        }
        let d = actual_disturbance(tick as f64 * 0.3);
        for i in 0..5 {
            states[i] = model.step(states[i], inputs[i], d);
            out.max_abs_position_after_start =
                out.max_abs_position_after_start.max(states[i][0].abs());
        }
        for (i, broadcast) in sent {
            delivered[i] = (tick, broadcast);
        }
    }
    out.average_sampling_time_s = triggers
        .iter()
        .map(|&s| TICKS as f64 * 0.3 / s as f64)
        .sum::<f64>()
        / 5.0;
    trigger_us.sort_unstable();
    out.median_trigger_us = trigger_us[trigger_us.len() / 2];
    out.final_norm = states.iter().map(|x| x[0].hypot(x[1])).fold(0.0, f64::max);
    out
}

#[test]
fn periodic_self_triggered_and_decentralised_fleets_stabilise() {
    let periodic = closed_loop(1, true);
    let triggered = closed_loop(4, true);
    let decentralised = closed_loop(1, false);
    eprintln!("P-DMPC {periodic:?}\nST-DMPC {triggered:?}\nP-DeMPC {decentralised:?}");
    for run in [&periodic, &triggered, &decentralised] {
        assert!(run.max_abs_input <= 4.0 + 1e-6);
        assert!(run.max_abs_position_after_start <= 1.95 + 1e-6);
        assert!(run.final_norm < 0.2, "not stabilised: {run:?}");
    }
    assert!((periodic.average_sampling_time_s - 0.3).abs() < 1e-12);
    // Self-triggering computes and talks less often at about the same performance. With the
    // printed parameters our T_bar is well below the thesis's 0.63 s (see docs/ch3.md): near
    // the origin the worst case over the vertices of D_i makes open-loop stretches costlier than
    // the 1 / h_bar discount saves, so H* = 1 there.
    assert!(triggered.average_sampling_time_s > 0.3);
    assert!(triggered.performance_index <= 1.05 * periodic.performance_index);
    assert!(periodic.performance_index < decentralised.performance_index);
}

#[test]
fn bad_parameters_are_refused() {
    let mut params = thesis_params(4, true);
    params.h_bar = 1.0;
    assert!(MinMax::new(&params).is_err());
    let mut params = thesis_params(6, true);
    params.max_interval = 6;
    assert!(MinMax::new(&params).is_err());
    let mut params = thesis_params(4, true);
    params.terminal_weight_p = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
    assert!(MinMax::new(&params).is_err());
}

/// The printed `Delta = 3.58` never binds (our states stay within about 2 of their previous
/// predictions); a tighter bound does, and the fleet still stabilises. Where the shifted
/// reference's zero tail makes the problem infeasible, the candidate (3.13) is applied.
#[test]
fn a_tight_consistency_bound_binds_and_the_fleet_still_stabilises() {
    let mut params = thesis_params(4, true);
    params.consistency_bound = 0.4;
    let run = closed_loop_with(&params);
    eprintln!("Delta = 0.4: {run:?}");
    assert!(run.consistency_active > 0);
    assert!(run.final_norm < 0.2);
    assert!(run.max_abs_input <= 4.0 + 1e-6);
}

/// Comparing nominal costs instead of `V^H` (an exploration, not the printed scheduler) lets
/// agents hold their plans for `H_bar` ticks almost always, at the periodic cost.
#[test]
fn the_nominal_trigger_cost_stretches_the_intervals() {
    let mut params = thesis_params(4, true);
    params.trigger_cost = TriggerCost::Nominal;
    let nominal = closed_loop_with(&params);
    let periodic = closed_loop(1, true);
    eprintln!("nominal trigger: {nominal:?}");
    assert!(nominal.average_sampling_time_s >= 1.8 * 0.3);
    assert!(nominal.performance_index <= 1.05 * periodic.performance_index);
    assert!(nominal.final_norm < 0.2);
}

/// A trigger whose budget is spent starts no SCP iteration: it applies the candidate (3.13),
/// the terminal controller before any plan and the shifted policy after one, for one tick, at
/// once and as a budget miss; a budget the trigger keeps changes nothing.
#[test]
fn a_trigger_out_of_budget_returns_the_candidate_in_time() {
    use kind::controller::{Fallback, SolveStatus};
    use std::time::{Duration, Instant};
    let params = thesis_params(4, false);
    let state = DVector::from_row_slice(&INITIAL[0]);
    let step = |agent: &mut MinMax, tick: u64, budget: Option<Duration>| {
        let started = Instant::now();
        let outcome = agent
            .step(&StepContext {
                tick,
                state: &state,
                neighbours: &[],
                deadline: budget.map(|b| started + b),
            })
            .expect("steps");
        (outcome, started.elapsed())
    };
    let budget = Duration::from_micros(1);
    let margin = Duration::from_millis(20);
    let mut fresh = MinMax::new(&params).expect("builds");
    let (cut, took) = step(&mut fresh, 0, Some(budget));
    assert_eq!(cut.status, SolveStatus::MaxTime);
    assert_eq!(cut.fallback, Some(Fallback::PredesignedSaturated));
    assert!(cut.budget_missed && took < budget + margin, "{took:?}");
    assert_eq!(cut.hold_ticks, 1);
    assert!(cut.inputs.iter().all(|u| u[0].abs() <= params.u_max));
    let mut agent = MinMax::new(&params).expect("builds");
    let (free, _) = step(&mut MinMax::new(&params).expect("builds"), 0, None);
    let (kept, _) = step(&mut agent, 0, Some(Duration::from_secs(60)));
    assert!(
        !kept.budget_missed && kept.fallback.is_none(),
        "{:?}",
        kept.status
    );
    assert_eq!(
        (&kept.inputs, kept.hold_ticks),
        (&free.inputs, free.hold_ticks)
    );
    let (shifted, took) = step(&mut agent, kept.hold_ticks, Some(budget));
    assert_eq!(shifted.fallback, Some(Fallback::ShiftedCandidate));
    assert!(shifted.budget_missed && took < budget + margin, "{took:?}");
}
