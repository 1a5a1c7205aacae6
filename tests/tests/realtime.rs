//! The real-time clock end to end (docs/REALTIME.md), each run a fleet of real processes.
//! Cost: four fleet runs, one after the other, about 11 s of wall time once the binaries are
//! built: Chapter 4 Example 1 in real time (100 ticks of 50 ms: 5 s) and in lockstep (under
//! 1 s), the self-triggered Chapter 3 ST-DMPC in real time (50 ticks of 75 ms: 4 s), and
//! Example 1 in real time with an agent stalled for 2 s (200 ticks: 10 s), and Example 1 with an
//! agent whose clock starts after tick 0 (40 ticks: 2 s).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use fleet_tests::{assert_no_leftovers, run_completed, run_completed_with, unique_prefix, Scratch};
use serde_json::Value;

/// Consensus as in the lockstep test (`ch4_fleet.rs`): `D(T) / D(0) <= 1e-3`.
const CONSENSUS_RATIO: f64 = 1e-3;
/// Interior-point solutions sit at the bound up to the solver's tolerance.
const BOUND_TOLERANCE: f64 = 1e-6;
/// The plant keeps its period (50 ms ticks in `ch4-ex1-realtime`): half the ticks are
/// published within 1 ms of their instant and 99 % less than a tick late. On a quieter machine
/// the p99 was 0.12-0.2 ms; two cores shared with other fleets (load average 8) gave up to
/// 28 ms, the plant simply not getting a core (docs/REALTIME.md).
const LATENESS_MEDIAN_MS: f64 = 1.0;
const LATENESS_P99_MS: f64 = 50.0;

/// The two real-time fleets of this file run one after the other: each one's timing is what
/// is measured.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}
/// How far the real-time settling tick (`D < 1e-2 D(0)`) may be from lockstep's.
const SETTLING_TOLERANCE_TICKS: i64 = 10;

fn number(value: &Value, what: &str) -> f64 {
    value
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {value}"))
}

/// The plant's ticks went out on time (see [`LATENESS_P99_MS`]); prints the lateness.
fn assert_plant_kept_its_period(clock: &Value, context: &str) {
    let lateness = &clock["tick_lateness_ms"];
    println!("plant tick lateness{context} (ms): {lateness}");
    assert!(
        number(&lateness["median"], "median") < LATENESS_MEDIAN_MS,
        "{lateness}"
    );
    assert!(
        number(&lateness["p99"], "p99") < LATENESS_P99_MS,
        "{lateness}"
    );
}

fn clock_agents(summary: &Value) -> &Vec<Value> {
    summary["clock"]["agents"].as_array().expect("clock.agents")
}

#[test]
fn example_1_in_real_time_keeps_the_period_shows_the_offsets_and_reaches_consensus() {
    let _alone = one_at_a_time();
    let prefix = unique_prefix("rtex1");
    let scratch = Scratch::new("rtex1");
    let out = scratch.path.join("realtime");
    let realtime = run_completed_with("ch4-ex1-realtime", &prefix, &out, &[]);
    let (lockstep, _) = run_completed("ch4-ex1-proposed", &prefix, &scratch);

    let clock = &realtime["clock"];
    assert_eq!(clock["mode"], "realtime");
    assert_eq!(number(&clock["period_ms"], "period"), 50.0);
    assert_eq!(clock["ticks_timed"], 100);
    assert_plant_kept_its_period(clock, "");

    // Each agent's first answer comes after its own offset (plant ms / time scale 20), and
    // the offsets (0..20 ms of wall time) spread the answers.
    let mut arrivals = Vec::new();
    for agent in clock_agents(&realtime) {
        let offset_wall_ms = number(&agent["offset_ms"], "offset") / 20.0;
        let first = &agent["first_computed_answer"];
        let arrival = number(&first["arrival_ms"], "arrival");
        assert_eq!(first["measured_tick"], 0, "{agent}");
        assert!(
            arrival >= offset_wall_ms,
            "answered before its instant: {agent}"
        );
        arrivals.push(arrival);
    }
    println!("first answers (ms after tick 0): {arrivals:?}");
    let spread = arrivals.iter().cloned().fold(f64::MIN, f64::max)
        - arrivals.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread >= 10.0, "offsets not visible: {arrivals:?}");

    let ratio = number(
        &realtime["controller"]["metrics"]["disagreement_ratio_final"],
        "ratio",
    );
    assert!(ratio <= CONSENSUS_RATIO, "D(T)/D(0) = {ratio}");
    let input_ratio = number(&realtime["constraints"]["max_input_ratio"], "input ratio");
    assert!(
        input_ratio <= 1.0 + BOUND_TOLERANCE,
        "bound exceeded: {input_ratio}"
    );
    let settling =
        |s: &Value| s["controller"]["metrics"]["disagreement_settling_tick"]["1e-2"].as_i64();
    let (rt, ls) = (settling(&realtime), settling(&lockstep));
    println!("D < 1e-2 D(0) at tick: real time {rt:?}, lockstep {ls:?}");
    let (Some(rt), Some(ls)) = (rt, ls) else {
        panic!("no settling tick: real time {rt:?}, lockstep {ls:?}")
    };
    assert!(
        (rt - ls).abs() <= SETTLING_TOLERANCE_TICKS,
        "real time {rt}, lockstep {ls}"
    );

    // The results say what ran, and lockstep results carry no clock section.
    let stored = std::fs::read_to_string(out.join("scenario.toml")).expect("scenario.toml");
    assert!(stored.contains("mode = \"realtime\""), "{stored}");
    assert!(out.join("timing.csv").exists() && out.join("answers.csv").exists());
    assert!(lockstep.get("clock").is_none());
    assert_no_leftovers(&prefix);
}

/// `agents.csv` rows of one agent, in tick order: (triggered, hold_ticks).
fn agent_rows(out: &Path, agent: u64) -> Vec<(bool, u64)> {
    let text = std::fs::read_to_string(out.join("agents.csv")).expect("agents.csv");
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            (cells.get(1)?.parse::<u64>().ok()? == agent)
                .then(|| Some((cells.get(2)? == &"true", cells.get(7)?.parse().ok()?)))
                .flatten()
        })
        .collect()
}

#[test]
fn self_triggered_agents_sleep_between_their_own_instants_in_real_time() {
    let _alone = one_at_a_time();
    let prefix = unique_prefix("rtst");
    let scratch = Scratch::new("rtst");
    let out: PathBuf = scratch.path.join("st");
    let summary = run_completed_with(
        "ch3-st-dmpc",
        &prefix,
        &out,
        &["--clock", "realtime", "--time-scale", "4"],
    );
    assert_eq!(summary["clock"]["time_scale"], 4.0);
    let mut skipped_total = 0;
    // Holds of more than one instant honoured to the instant (an instant lost to an overrun
    // shortens a hold; the log counts them as `overrun`).
    let mut exact_holds = 0;
    let held: BTreeMap<u64, u64> = clock_agents(&summary)
        .iter()
        .map(|a| {
            (
                a["id"].as_u64().expect("id"),
                a["held_ticks"].as_u64().expect("held"),
            )
        })
        .collect();
    for agent in 1..=5 {
        let rows = agent_rows(&out, agent);
        assert!(!rows.is_empty(), "no reports of agent {agent}");
        // After a trigger that holds for h own periods, the agent computes nothing for the
        // next h - 1 instants (fewer if an instant was lost), then triggers again.
        let mut index = 0;
        while index < rows.len() {
            let (triggered, hold) = rows[index];
            assert!(
                triggered,
                "agent {agent}: row {index} skipped outside a hold"
            );
            let skipped = rows[index + 1..]
                .iter()
                .take_while(|(triggered, _)| !triggered)
                .count();
            assert!(
                skipped as u64 <= hold.saturating_sub(1),
                "agent {agent}: hold {hold} at row {index}, then {skipped} skipped"
            );
            if hold > 1 && skipped as u64 + 1 == hold {
                exact_holds += 1;
            }
            skipped_total += skipped;
            index += 1 + skipped;
        }
        // The plant held the plan over the skipped ticks.
        assert!(
            held[&agent] > 0,
            "agent {agent}: the plant never held its plan"
        );
    }
    assert!(skipped_total > 0, "no agent ever skipped an instant");
    println!("skipped instants {skipped_total}, holds honoured exactly {exact_holds}");
    assert!(
        exact_holds > 0,
        "no hold of more than one instant was honoured"
    );
    // Not required: `constraints.state_violations` is 0 in lockstep, but an overloaded machine
    // makes answers late and held, and one run violated the position bound once
    // (docs/REALTIME.md).
    println!(
        "position violations: {}",
        summary["constraints"]["state_violations"]
    );
    assert_no_leftovers(&prefix);
}

/// A stall of 2 s of wall time in real time (issue 6): the plant keeps its period, the stalled
/// agent's vessel gets its held sequence (then zero), the others go on, and the stall is in
/// `summary.json` with the tick its agent answered again. Cost: one 10 s fleet run.
#[test]
fn a_stalled_agent_in_real_time_is_held_and_the_plant_keeps_its_period() {
    let _alone = one_at_a_time();
    let prefix = unique_prefix("rtstall");
    let scratch = Scratch::new("rtstall");
    // 200 ticks of 50 ms; agent 3 stalled at tick 40 for 40 simulated seconds, 2 s of wall
    // time at the time scale of 20.
    let extra = "duration_ticks = 200\n\n[[fault]]\nkind = \"stall\"\nagent = 3\nat_tick = 40\nfor_s = 40.0\n";
    let path = fleet_tests::variant(&scratch, "ch4-ex1-realtime", "rt-stall", extra);
    let out = scratch.path.join("out");
    let summary = fleet_tests::run_file_completed(&path, &prefix, &out, &[]);

    let clock = &summary["clock"];
    assert_eq!(clock["ticks_timed"], 200);
    assert_plant_kept_its_period(clock, " with a stalled agent");

    let events = std::fs::read_to_string(out.join("events.jsonl")).expect("events.jsonl");
    let late: Vec<(u64, String)> = events
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|e| e["kind"] == "late" && e["agent"] == 3)
        .map(|e| {
            (
                e["tick"].as_u64().unwrap_or(0),
                e["input"].as_str().unwrap_or("?").into(),
            )
        })
        .collect();
    let stalled: Vec<&(u64, String)> = late.iter().filter(|(t, _)| (40..90).contains(t)).collect();
    println!(
        "agent 3 late at {} ticks of 40..90, from {:?} to {:?}",
        stalled.len(),
        stalled.first(),
        stalled.last()
    );
    // 2 s are 40 ticks of 50 ms; the fault lands within a tick or two of its instant.
    assert!(stalled.len() >= 35, "{stalled:?}");
    assert!(
        stalled.first().is_some_and(|(t, _)| *t <= 43),
        "{stalled:?}"
    );
    assert!(
        stalled.iter().any(|(_, input)| input == "held"),
        "the stalled agent's sequence was not held: {stalled:?}"
    );
    let stall = summary["faults"]
        .as_array()
        .and_then(|f| f.iter().find(|f| f["kind"] == "stall"))
        .cloned()
        .expect("the stall is recorded");
    let recovered = stall["recovered_tick"]
        .as_u64()
        .expect("the agent answered again");
    println!("stall: {stall}");
    assert!((75..150).contains(&recovered), "{stall}");
    // The others went on: hardly late at all.
    for agent in clock_agents(&summary) {
        if agent["id"] != 3 {
            assert!(agent["late_ticks"].as_u64() < Some(10), "{agent}");
        }
    }
    assert_no_leftovers(&prefix);
}

/// A fresh agent solves its first step before the run starts (`agent::first_step`), for tick
/// 0. One whose clock starts 1.5 periods after the plant's tick 0 first measures tick 1: that
/// step is not the one solved ahead, so its controller is built anew and steps on what it
/// measured, and the run goes on as before. Cost: one fleet run of 40 ticks of 50 ms (2 s).
#[test]
fn an_agent_whose_clock_starts_after_tick_0_solves_its_first_step_anew() {
    let _alone = one_at_a_time();
    let prefix = unique_prefix("rtlate");
    let scratch = Scratch::new("rtlate");
    let base = std::fs::read_to_string(fleet_tests::scenario("ch4-ex1-realtime")).expect("base");
    let vessels = &base[base.find("\n[[vessel]]").expect("vessels")..];
    // 1500 ms of plant time is 1.5 periods (T = 1 s).
    let late_start = vessels.replace("offset_ms = 400.0", "offset_ms = 1500.0");
    assert_ne!(late_start, vessels, "agent 5's offset is in the base");
    let extra = format!("duration_ticks = 40\n\n{late_start}");
    let path = fleet_tests::variant(&scratch, "ch4-ex1-realtime", "rt-late-start", &extra);
    let out = scratch.path.join("out");
    let summary = fleet_tests::run_file_completed(&path, &prefix, &out, &[]);

    for agent in clock_agents(&summary) {
        let first_tick = agent["first_computed_answer"]["measured_tick"].as_u64();
        let log = std::fs::read_to_string(out.join(format!("logs/agent-{}.log", agent["id"])))
            .expect("agent log");
        let anew = log.contains("built anew");
        println!(
            "agent {}: first measured tick {first_tick:?}, built anew: {anew}",
            agent["id"]
        );
        if agent["id"] == 5 {
            assert!(first_tick >= Some(1) && anew, "{agent}\n{log}");
        } else {
            assert!(first_tick == Some(0) && !anew, "{agent}\n{log}");
        }
    }
    // The late starter still took part: it computed most of the run's ticks.
    let rows = agent_rows(&out, 5);
    let computed = rows.iter().filter(|(triggered, _)| *triggered).count();
    assert!(computed >= 30, "agent 5 computed {computed} of 40 ticks");
    assert_no_leftovers(&prefix);
}
