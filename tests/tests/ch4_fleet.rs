//! Chapter 4 end to end, each run a fleet of real processes (coordinator, plant, one agent per
//! vessel) over iceoryx2. Cost: about ten fleet runs of 4-5 agents and 100-120 ticks, each well
//! under a second of wall time on two cores once the binaries are built (the first test builds
//! them in release mode).

use std::path::Path;

use fleet_tests::{
    assert_no_leftovers, check, read_summary, run_completed, scenario, unique_prefix, Scratch,
};
use serde_json::Value;

/// Consensus: `D(T) / D(0) <= 1e-3`. The thesis proves only robust agreement (4.9) up to a
/// neighbourhood set by the estimation-error tube; three orders of magnitude below the start is
/// well inside it for both examples and far above numerical noise.
const CONSENSUS_RATIO: f64 = 1e-3;
/// Interior-point solutions sit at the bound up to the solver's tolerance.
const BOUND_TOLERANCE: f64 = 1e-6;

fn ratio(summary: &Value) -> f64 {
    summary["controller"]["metrics"]["disagreement_ratio_final"]
        .as_f64()
        .expect("ratio is a number")
}

fn input_ratio(summary: &Value) -> f64 {
    summary["constraints"]["max_input_ratio"]
        .as_f64()
        .expect("ratio is a number")
}

fn settling(summary: &Value, level: &str) -> Option<u64> {
    summary["controller"]["metrics"]["disagreement_settling_tick"][level].as_u64()
}

#[test]
fn example_1_proposed_reaches_consensus_within_the_bound_faster_than_bounded() {
    let prefix = unique_prefix("ex1");
    let scratch = Scratch::new("ex1");
    let (proposed, out) = run_completed("ch4-ex1-proposed", &prefix, &scratch);
    let (predesigned, _) = run_completed("ch4-ex1-predesigned", &prefix, &scratch);
    let (bounded, _) = run_completed("ch4-ex1-bounded", &prefix, &scratch);

    assert!(
        ratio(&proposed) <= CONSENSUS_RATIO,
        "proposed D(T)/D(0) = {}",
        ratio(&proposed)
    );
    assert!(
        input_ratio(&proposed) <= 1.0 + BOUND_TOLERANCE,
        "proposed exceeds the bound: {}",
        input_ratio(&proposed)
    );
    assert!(
        input_ratio(&predesigned) > 1.5,
        "predesigned should exceed the bound: {}",
        input_ratio(&predesigned)
    );
    assert!(input_ratio(&bounded) <= 1.0 + BOUND_TOLERANCE);
    // Figure 4.8: the proposed protocol's D(t) falls faster than the bounded protocol's.
    let (proposed_tick, bounded_tick) = (settling(&proposed, "1e-2"), settling(&bounded, "1e-2"));
    println!("D < 1e-2 D(0) at tick: proposed {proposed_tick:?}, bounded {bounded_tick:?}, predesigned {:?}", settling(&predesigned, "1e-2"));
    assert!(proposed_tick.is_some(), "proposed never below 1e-2 D(0)");
    assert!(
        bounded_tick.is_none_or(|b| proposed_tick < Some(b)),
        "proposed {proposed_tick:?} not faster than bounded {bounded_tick:?}"
    );

    // Each agent ran as its own OS process.
    let pids: std::collections::BTreeSet<u64> = proposed["agents"]
        .as_array()
        .expect("agents")
        .iter()
        .filter_map(|a| a["pid"].as_u64())
        .collect();
    assert_eq!(pids.len(), 5, "distinct agent pids: {pids:?}");
    assert!(!pids.contains(&u64::from(std::process::id())));
    assert!(Path::new(&out.join("figures/states.png")).exists());
    assert_no_leftovers(&prefix);
}

#[test]
fn example_2_proposed_reaches_consensus_and_predesigned_does_not() {
    let prefix = unique_prefix("ex2");
    let scratch = Scratch::new("ex2");
    let (proposed, _) = run_completed("ch4-ex2-proposed", &prefix, &scratch);
    let (predesigned, _) = run_completed("ch4-ex2-predesigned", &prefix, &scratch);
    assert!(
        ratio(&proposed) <= CONSENSUS_RATIO,
        "proposed D(T)/D(0) = {}",
        ratio(&proposed)
    );
    assert!(
        input_ratio(&proposed) <= 1.0 + BOUND_TOLERANCE,
        "proposed exceeds the bound: {}",
        input_ratio(&proposed)
    );
    assert!(
        input_ratio(&predesigned) > 1.0 + BOUND_TOLERANCE,
        "predesigned within the bound: {}",
        input_ratio(&predesigned)
    );
    assert!(
        ratio(&predesigned) > 0.1,
        "predesigned reached consensus: D(T)/D(0) = {}",
        ratio(&predesigned)
    );
    assert_no_leftovers(&prefix);
}

#[test]
fn same_scenario_and_seed_give_identical_results_and_concurrent_fleets_do_not_cross_talk() {
    let prefix = unique_prefix("determinism");
    let scratch = Scratch::new("determinism");
    let (first, first_out) = run_completed("ch4-ex1-proposed", &prefix, &scratch);

    // Two fleets at once, in the same iceoryx2 domain: their run ids keep them apart.
    let second_out = scratch.path.join("second");
    let other_out = scratch.path.join("other");
    let spawn = |name: &str, out: &Path| {
        fleet_tests::ChildGuard::spawn({
            let mut command = fleet_tests::fleet(&prefix);
            command.arg("run").arg(scenario(name)).arg("--out").arg(out);
            command
        })
    };
    let mut second = spawn("ch4-ex1-proposed", &second_out);
    let mut other = spawn("ch4-ex2-proposed", &other_out);
    let limit = std::time::Duration::from_secs(120);
    assert!(
        second.wait_for(limit).is_some_and(|s| s.success()),
        "{}",
        fleet_tests::logs(&second_out)
    );
    assert!(
        other.wait_for(limit).is_some_and(|s| s.success()),
        "{}",
        fleet_tests::logs(&other_out)
    );

    let read = |out: &Path| std::fs::read(out.join("trajectories.csv")).expect("trajectories.csv");
    assert!(
        read(&first_out) == read(&second_out),
        "trajectories.csv differ between two runs of one seed"
    );
    assert_eq!(
        first["controller"]["metrics"],
        read_summary(&second_out)["controller"]["metrics"]
    );
    let (solo_other, _) = run_completed("ch4-ex2-proposed", &prefix, &scratch);
    assert!(
        read(&other_out) == read(&scratch.path.join("ch4-ex2-proposed")),
        "concurrent ex2 differs from a solo run"
    );
    assert_eq!(
        solo_other["controller"]["metrics"],
        read_summary(&other_out)["controller"]["metrics"]
    );
    assert_no_leftovers(&prefix);
}

#[test]
fn another_seed_gives_other_delays() {
    let prefix = unique_prefix("seed");
    let scratch = Scratch::new("seed");
    let out = scratch.path.join("seed7");
    let output = fleet_tests::fleet(&prefix)
        .args(["run"])
        .arg(scenario("ch4-ex1-proposed"))
        .args(["--seed", "7", "--out"])
        .arg(&out)
        .output()
        .expect("fleet runs");
    check!(output.status.success(), &out, output, "seeded run failed");
    let (default_seed, default_out) = run_completed("ch4-ex1-proposed", &prefix, &scratch);
    assert_eq!(read_summary(&out)["seed"], 7);
    assert_ne!(default_seed["seed"], 7);
    let read = |p: &Path| std::fs::read(p.join("trajectories.csv")).expect("csv");
    assert!(
        read(&out) != read(&default_out),
        "a different seed should draw different delays"
    );
    assert_no_leftovers(&prefix);
}
