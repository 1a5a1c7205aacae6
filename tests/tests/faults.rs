//! Scripted faults on real fleets: an agent killed and restarted (for every controller), link
//! faults, a stall, and what the fleet does when the plant or the coordinator dies. Cost: six
//! fleet runs of 3-7 agents and 50-150 ticks (about a second each once built), and two long
//! fleets killed after a few seconds.

use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};

use fleet_tests::{
    assert_no_leftovers, csv, fleet, read_summary, run_path_completed, start_long_fleet,
    unique_prefix, variant, Scratch,
};
use serde_json::Value;

const KILL_AT_20_RESTART_AT_40: &str = r#"
[[fault]]
kind = "kill"
agent = AGENT
at_tick = 20

[[fault]]
kind = "restart"
agent = AGENT
at_tick = 40
"#;

fn kill_and_restart(agent: u16) -> String {
    KILL_AT_20_RESTART_AT_40.replace("AGENT", &agent.to_string())
}

/// Ticks at which the plant had no answer from `agent` (events.jsonl), with the input source.
fn late_ticks(out: &Path, agent: u64) -> Vec<(u64, String)> {
    let text = std::fs::read_to_string(out.join("events.jsonl")).expect("events.jsonl");
    text.lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|e| e["kind"] == "late" && e["agent"] == agent)
        .map(|e| {
            (
                e["tick"].as_u64().expect("tick"),
                e["input"].as_str().unwrap_or("?").to_string(),
            )
        })
        .collect()
}

/// Ticks at which `agent` computed (agents.csv).
fn computed_ticks(out: &Path, agent: u16) -> BTreeSet<u64> {
    csv(&out.join("agents.csv"))
        .iter()
        .filter(|r| r["agent"] == agent.to_string() && r["triggered"] == "true")
        .map(|r| r["tick"].parse().expect("tick"))
        .collect()
}

/// Largest |u| any vessel but `except` got from the plant (trajectories.csv).
fn max_input_except(out: &Path, except: u16) -> f64 {
    csv(&out.join("trajectories.csv"))
        .iter()
        .filter(|r| r["vessel"] != except.to_string())
        .flat_map(|r| {
            r.iter()
                .filter(|(k, _)| k.starts_with('u'))
                .map(|(_, v)| v.parse::<f64>().expect("number").abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

fn fault(summary: &Value, kind: &str) -> Value {
    summary["faults"]
        .as_array()
        .and_then(|all| all.iter().find(|f| f["kind"] == kind))
        .cloned()
        .unwrap_or_else(|| panic!("no {kind} fault in {}", summary["faults"]))
}

/// The run completed, the fault pair is in `summary.json` with its ticks, the agent was down
/// exactly from 20 to 39 (its vessel on the fallback input), and it computed again by tick 42.
fn check_kill_and_restart(summary: &Value, out: &Path, agent: u16) {
    assert_eq!(summary["completed"], true, "{}", summary["end_reason"]);
    let kill = fault(summary, "kill");
    let restart = fault(summary, "restart");
    assert_eq!(
        (kill["tick"].as_u64(), kill["agent"].as_u64()),
        (Some(20), Some(agent.into()))
    );
    assert_eq!(restart["tick"].as_u64(), Some(40));
    let recovered = restart["recovered_tick"]
        .as_u64()
        .expect("the restart recovered");
    assert!(recovered <= 42, "recovered at {recovered}");
    let late: Vec<u64> = late_ticks(out, agent.into())
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(
        late,
        (20..40).collect::<Vec<_>>(),
        "late ticks of agent {agent}"
    );
    let computed = computed_ticks(out, agent);
    assert!(
        computed.range(40..=42).next().is_some(),
        "agent {agent} computed again at {:?}",
        computed.range(40..).take(3).collect::<Vec<_>>()
    );
    assert!(
        computed.range(20..40).next().is_none(),
        "a dead agent computed"
    );
    assert!(
        summary["events"]["dead_nodes"].as_u64() >= Some(1),
        "{}",
        summary["events"]
    );
}

#[test]
fn chapter_4_agent_killed_at_20_and_restarted_at_40_rejoins_and_the_fleet_agrees() {
    let prefix = unique_prefix("kill4");
    let scratch = Scratch::new("kill4");
    let path = variant(
        &scratch,
        "ch4-ex1-proposed",
        "ch4-kill",
        &kill_and_restart(3),
    );
    let (summary, out) = run_path_completed(&path, &prefix, scratch.path.join("out"));
    check_kill_and_restart(&summary, &out, 3);
    // The others keep their bound |u| <= 0.3 (up to the solver's tolerance) throughout.
    let others = max_input_except(&out, 3);
    assert!(
        others <= 0.3 + 1e-6,
        "another agent exceeded its bound: {others}"
    );
    let ratio = summary["controller"]["metrics"]["disagreement_ratio_final"]
        .as_f64()
        .expect("ratio");
    assert!(
        ratio <= 1e-3,
        "no consensus after the restart: D(T)/D(0) = {ratio}"
    );
    // Nobody else was ever late.
    for other in [1, 2, 4, 5] {
        assert!(late_ticks(&out, other).is_empty(), "agent {other} was late");
    }
    assert_no_leftovers(&prefix);
}

#[test]
fn every_controller_survives_a_kill_and_a_restart() {
    let prefix = unique_prefix("killall");
    let scratch = Scratch::new("killall");
    for base in ["ch3-st-dmpc", "ch5-test2-dlmpc-eso", "ch6-platoon"] {
        let path = variant(
            &scratch,
            base,
            &format!("{base}-kill"),
            &kill_and_restart(2),
        );
        let (summary, out) = run_path_completed(&path, &prefix, scratch.path.join(base));
        check_kill_and_restart(&summary, &out, 2);
    }
    assert_no_leftovers(&prefix);
}

#[test]
fn link_faults_and_a_stall_are_applied_recorded_and_recovered() {
    let prefix = unique_prefix("linkf");
    let scratch = Scratch::new("linkf");
    let faults = r#"
duration_ticks = 400

[clock]
tick_deadline_ms = 300

[[fault]]
kind = "delay"
agent = 2
at_tick = 10
for_s = 10.0
extra_delay_ticks = 3

[[fault]]
kind = "drop"
agent = 4
at_tick = 30
for_s = 5.0
fraction = 1.0

[[fault]]
kind = "stall"
agent = 5
at_tick = 60
for_s = 20.0
"#;
    let path = variant(&scratch, "ch4-ex1-proposed", "ch4-link", faults);
    let (summary, out) = run_path_completed(&path, &prefix, scratch.path.join("out"));
    let events = &summary["events"];
    // Agent 4 broadcasts once per tick: all five of ticks 30..35 are lost; agent 2's ten
    // broadcasts of ticks 10..20 are held back.
    assert_eq!(events["trajectories_dropped_by_fault"], 5, "{events}");
    assert_eq!(events["trajectories_delayed_by_fault"], 10, "{events}");
    assert_eq!(fault(&summary, "delay")["recovered_tick"], 20);
    assert_eq!(fault(&summary, "drop")["recovered_tick"], 35);
    // The stalled agent misses tick 60's deadline; its vessel gets the rest of its last
    // sequence (held), and the agent answers again once resumed, when the fleet has run on
    // 20 s (20 ticks) without it.
    let late = late_ticks(&out, 5);
    assert_eq!(late.first().map(|(t, _)| *t), Some(60), "{late:?}");
    assert_eq!(late[0].1, "held", "{late:?}");
    let stall = fault(&summary, "stall");
    let recovered = stall["recovered_tick"]
        .as_u64()
        .expect("the stall recovered");
    // Not before the stall's 20 ticks are over; how much later depends on how many ticks the
    // fleet runs in the milliseconds `fleet` takes to resume it (at 2000 ticks/s, tens).
    assert!(recovered >= 80, "{stall}");
    assert!(late.len() >= 20, "{late:?}");
    assert_eq!(summary["events"]["agent_down"], 1);
    assert_eq!(summary["events"]["agent_up"], 1);
    let ratio = summary["controller"]["metrics"]["disagreement_ratio_final"]
        .as_f64()
        .expect("ratio");
    assert!(ratio <= 1e-3, "D(T)/D(0) = {ratio}");
    assert_no_leftovers(&prefix);
}

/// The pids of the run's processes, from `fleet ps RUN`'s table.
fn fleet_pids(prefix: &str, tmp: &Path, run: &str) -> Vec<(String, u32)> {
    let mut command = fleet(prefix);
    command.env("TMPDIR", tmp).args(["ps", run]);
    let output = command.output().expect("fleet ps");
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .skip(2)
        .filter_map(|l| {
            let mut words = l.split_whitespace();
            Some((words.next()?.to_string(), words.next()?.parse().ok()?))
        })
        .collect()
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|stat| !stat.contains(") Z "))
        .unwrap_or(false)
}

/// Kills `victim` of a long fleet with `fleet kill`; every other process must be gone within
/// two seconds, and `fleet` must fail naming the victim and the signal.
/// Kills `victim` of a running fleet, then checks what it left in the results folder.
fn kill_core_process(victim: &str, check_results: impl FnOnce(&std::path::Path)) {
    let prefix = unique_prefix(&format!("die-{victim}"));
    let scratch = Scratch::new(&format!("die-{victim}"));
    let tmp = scratch.path.join("tmp");
    std::fs::create_dir_all(&tmp).expect("tmp");
    let mut command = fleet(&prefix);
    command.env("TMPDIR", &tmp);
    let (mut guard, out) = start_long_fleet(command, &scratch);
    let run = std::fs::read_dir(tmp.join("dmpc-fleets"))
        .expect("registry")
        .flatten()
        .filter_map(|e| {
            let path = e.path();
            (path.extension()? == "json").then(|| path.file_stem()?.to_str().map(String::from))?
        })
        .next()
        .expect("one run");
    let pids = fleet_pids(&prefix, &tmp, &run);
    assert!(pids.len() >= 7, "{pids:?}");
    // Past the coordinator's first flush of the results it streams (once a second,
    // `coordinator::results_stream::FLUSH_PERIOD`).
    std::thread::sleep(Duration::from_millis(1300));
    let mut kill = fleet(&prefix);
    kill.env("TMPDIR", &tmp).args(["kill", &run, victim]);
    assert!(kill.status().expect("fleet kill").success());
    let killed_at = Instant::now();
    while pids.iter().any(|(_, pid)| alive(*pid)) && killed_at.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = killed_at.elapsed();
    eprintln!("after the {victim} was killed, the fleet's processes were gone in {took:?}");
    let survivors: Vec<_> = pids.iter().filter(|(_, pid)| alive(*pid)).collect();
    assert!(survivors.is_empty(), "still running: {survivors:?}");
    assert!(
        took <= Duration::from_secs(2),
        "the fleet took {took:?} to exit"
    );
    let status = guard
        .wait_for(Duration::from_secs(10))
        .expect("fleet exits");
    assert!(!status.success());
    let mut stderr = String::new();
    if let Some(mut pipe) = guard.0.stderr.take() {
        use std::io::Read;
        let _ = pipe.read_to_string(&mut stderr);
    }
    assert!(
        stderr.contains(victim) && stderr.contains("SIGKILL"),
        "fleet must say which process died and how: {stderr}"
    );
    if victim == "coordinator" {
        assert!(stderr.contains("up to its last flush"), "{stderr}");
    }
    assert_no_leftovers(&prefix);
    check_results(&out);
}

#[test]
fn a_dead_plant_takes_the_fleet_down_within_two_seconds() {
    kill_core_process("plant", |out| {
        let summary = read_summary(out);
        assert_eq!(summary["completed"], false);
        assert_eq!(
            summary["end_reason"],
            "aborted: plant killed by signal SIGKILL"
        );
    });
}

/// Killed, the coordinator leaves `trajectories.csv` as it last flushed it: whole rows of the
/// first ticks, the same as a run's file begins.
#[test]
fn a_dead_coordinator_takes_the_fleet_down_within_two_seconds() {
    kill_core_process("coordinator", trajectories_as_last_flushed);
}

fn trajectories_as_last_flushed(out: &std::path::Path) {
    // The summary is `fleet`'s: how far the run got and why it ended.
    let summary = read_summary(out);
    assert_eq!(summary["completed"], false, "{summary}");
    assert_eq!(
        summary["end_reason"],
        "aborted: coordinator killed by signal SIGKILL"
    );
    assert!(
        summary["ticks"].as_u64().is_some_and(|t| t > 0),
        "{summary}"
    );
    let text = std::fs::read_to_string(out.join("trajectories.csv")).expect("trajectories.csv");
    let mut lines = text.lines();
    let columns = lines.next().expect("a header").split(',').count();
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() >= 5, "no tick was flushed: {} rows", rows.len());
    assert!(text.ends_with('\n'), "a torn last line");
    assert!(
        rows.iter().all(|row| row.split(',').count() == columns),
        "a row of the wrong width"
    );
    assert!(rows[0].starts_with("0,0.0,1,"), "{}", rows[0]);
}
