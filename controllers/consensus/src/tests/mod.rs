//! Closed-loop checks of thesis Examples 1 and 2 (Section 4.6) without processes.
//!
//! Each example runs with a fixed delay of one tick (every agent sees its neighbours'
//! broadcasts of `t - 1`, as the multi-process runtime does with `tau = 1`, note 12) and with
//! random delays in `[1, tau_max]` from a seeded stream per link. Thresholds were chosen from
//! the observed runs with a margin of at least ~10x (numbers in the comments; run with
//! `-- --nocapture` to print them).

mod api;
pub(super) mod examples;
mod fleet;
mod law_shortcut;

use examples::{example_1, example_2, Example};
use fleet::{simulate, Delays, RunSummary};

use super::Fallback;

const TICKS: u64 = 150;
/// Slack on the input bound for floating-point round-off.
const BOUND_TOLERANCE: f64 = 1e-7;
const SEED: u64 = 2022;

struct Runs {
    proposed: RunSummary,
    predesigned: RunSummary,
    bounded: RunSummary,
}

fn run_all(name: &str, example: &Example, delays: Delays) -> Runs {
    let run = |label: &str, params| {
        let summary = simulate(example, &params, delays, TICKS);
        eprintln!(
            "{}",
            summary.describe(&format!("{name} {delays:?} {label}"))
        );
        summary
    };
    Runs {
        proposed: run("proposed", example.robust(example.tau_max as usize)),
        predesigned: run("predesigned", example.predesigned()),
        bounded: run("bounded", example.bounded()),
    }
}

fn d_end(summary: &RunSummary) -> f64 {
    summary.disagreement.last().copied().unwrap_or(f64::NAN)
}

fn fallbacks(summary: &RunSummary) -> usize {
    summary.fallbacks.values().sum()
}

/// Example 1 (observed with both delay models): D(0) = 3.064; proposed D(80) ~ 1.0e-3,
/// D(150) ~ 6e-7, no fallback; bounded D(80) ~ 4.1e-2, D(150) ~ 3.7e-3; predesigned
/// max |u| ~ 2.36 and D(150) ~ 5e-7.
fn check_example_1(example: &Example, runs: &Runs) {
    let d0 = runs.proposed.disagreement[0];
    let u_bound = example.u_max + BOUND_TOLERANCE;

    assert!(runs.proposed.max_abs_input <= u_bound);
    assert!(runs.proposed.disagreement[80] < 1e-2 * d0);
    assert!(d_end(&runs.proposed) < 1e-5 * d0);
    assert!(
        fallbacks(&runs.proposed) <= 5,
        "{:?}",
        runs.proposed.fallbacks
    );
    // The thesis's claim of Figure 4.8: faster than the bounded protocol of [169].
    assert!(runs.proposed.disagreement[80] < 0.2 * runs.bounded.disagreement[80]);

    assert!(runs.bounded.max_abs_input <= u_bound);
    assert!(d_end(&runs.bounded) < 1e-2 * d0);

    assert!(
        runs.predesigned.max_abs_input > 1.0,
        "predesigned must violate |u| <= 0.3"
    );
    assert!(d_end(&runs.predesigned) < 1e-4 * d0);
}

#[test]
fn example_1_delay_1() {
    let example = example_1();
    check_example_1(&example, &run_all("ex1", &example, Delays::Fixed(1)));
}

#[test]
fn example_1_random_delays() {
    let example = example_1();
    let delays = Delays::Random {
        max: example.tau_max,
        seed: SEED,
    };
    check_example_1(&example, &run_all("ex1", &example, delays));
}

/// Example 2 (observed with both delay models): D(0) = 0.4205; proposed D(80) ~ 4.3e-4,
/// D(150) ~ 6e-6..9e-6, infeasible at ticks 0-2 only (the printed terminal set is not reachable
/// at t = 0 for agents 1-3), `AlmostSolved` from t ~ 120 as the common mode grows.
fn check_example_2(example: &Example, runs: &Runs) {
    let d0 = runs.proposed.disagreement[0];
    let u_bound = example.u_max + BOUND_TOLERANCE;

    assert!(runs.proposed.max_abs_input <= u_bound);
    assert!(runs.proposed.disagreement[100] < 1e-2 * d0);
    assert!(d_end(&runs.proposed) < 1e-3 * d0);
    let late_fallbacks = runs
        .proposed
        .not_solved_steps
        .iter()
        .filter(|(tick, _, status)| (10..120).contains(tick) && !status.is_usable())
        .count();
    assert_eq!(late_fallbacks, 0, "{:?}", runs.proposed.not_solved_steps);
    assert!(
        fallbacks(&runs.proposed) <= 12,
        "{:?}",
        runs.proposed.fallbacks
    );
    let first_step_fallback = runs.proposed.fallbacks.get(&Fallback::PredesignedSaturated);
    assert!(first_step_fallback.copied().unwrap_or(0) <= example.fleet_size());

    assert!(runs.bounded.max_abs_input <= u_bound);
    assert!(
        runs.predesigned.max_abs_input > example.u_max,
        "predesigned must violate the bound"
    );
}

#[test]
fn example_2_delay_1() {
    let example = example_2();
    let runs = run_all("ex2", &example, Delays::Fixed(1));
    check_example_2(&example, &runs);
    // With tau = 1 the predesigned protocol still converges, slowly (D(150) ~ 1.8e-2).
    assert!(d_end(&runs.predesigned) < runs.predesigned.disagreement[0]);
}

#[test]
fn example_2_random_delays() {
    let example = example_2();
    let delays = Delays::Random {
        max: example.tau_max,
        seed: SEED,
    };
    let runs = run_all("ex2", &example, delays);
    check_example_2(&example, &runs);
}

/// The thesis's claim for Example 2 (Figure 4.9): with time-varying delays the predesigned
/// protocol of [68] does not reach consensus. Observed D(150) / D(0) ~ 2 for seed 2022.
#[test]
fn example_2_predesigned_diverges_with_random_delays() {
    let example = example_2();
    for seed in [SEED, 7, 99] {
        let delays = Delays::Random {
            max: example.tau_max,
            seed,
        };
        let summary = simulate(&example, &example.predesigned(), delays, TICKS);
        eprintln!(
            "{}",
            summary.describe(&format!("ex2 {delays:?} predesigned"))
        );
        assert!(
            d_end(&summary) > 0.5 * summary.disagreement[0],
            "seed {seed}: D(end) = {}",
            d_end(&summary)
        );
    }
}
