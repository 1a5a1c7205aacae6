//! What happens when a fleet is interrupted or one of its processes dies: every process stops,
//! `fleet` says what happened, and no shared memory is left behind. Cost: each test runs one or
//! two 5-agent fleets for a few seconds.

use std::time::Duration;

use fleet_tests::{
    fleet, leftover_shared_memory, logs, pid_of, processes_mentioning, read_summary,
    remove_domain_counter, unique_prefix, ChildGuard, Scratch,
};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

#[test]
fn ctrl_c_stops_every_child_and_removes_the_runs_shared_memory() {
    stopped_by(Signal::SIGINT, "ctrlc");
}

#[test]
fn sigterm_to_fleet_stops_the_run_as_ctrl_c_does() {
    stopped_by(Signal::SIGTERM, "sigterm");
}

/// `signal` to `fleet`: every child stops, no shared memory is left, and the summary holds
/// what was collected up to then, its reason `interrupted`.
fn stopped_by(signal: Signal, test: &str) {
    let prefix = unique_prefix(test);
    let scratch = Scratch::new(test);
    let (mut guard, out) = start_long_fleet(&prefix, &scratch);
    std::thread::sleep(Duration::from_millis(500));
    let needle = out.display().to_string();
    assert!(
        processes_mentioning(&needle).len() >= 7,
        "not all processes running: {:?}",
        processes_mentioning(&needle)
    );

    kill(Pid::from_raw(guard.0.id() as i32), signal).expect("signal sent");
    let status = guard
        .wait_for(Duration::from_secs(40))
        .expect("fleet exits when interrupted");
    assert!(
        !status.success(),
        "an interrupted run must not report success"
    );
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut guard.0.stderr.take().expect("piped"), &mut stderr)
        .expect("readable");
    assert!(
        stderr.contains(&format!("interrupted by {signal}")),
        "{stderr}"
    );
    assert!(stderr.contains("did not complete: interrupted"), "{stderr}");
    let summary = read_summary(&out);
    assert_eq!(summary["completed"], false, "{summary}");
    assert_eq!(summary["end_reason"], "interrupted", "{summary}");
    assert!(
        summary["ticks"].as_u64().is_some_and(|t| t > 0),
        "{summary}"
    );
    let survivors = processes_mentioning(&needle);
    assert!(
        survivors.is_empty(),
        "processes left running: {survivors:?}"
    );
    let leftovers = leftover_shared_memory(&prefix);
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}\n{}",
        logs(&out)
    );
    remove_domain_counter(&prefix);
}

/// Starts the long-running Example 1 fleet and waits until the plant is ticking.
fn start_long_fleet(prefix: &str, scratch: &Scratch) -> (ChildGuard, std::path::PathBuf) {
    fleet_tests::start_long_fleet(fleet(prefix), scratch)
}

/// An agent that crashes (SIGKILL from outside, not a scripted fault) is named with how it
/// died, the fleet goes on without it, and what it held in shared memory is cleaned up.
/// Cost: one 5-agent fleet for about two seconds.
#[test]
fn a_crashed_agent_is_reported_and_the_fleet_goes_on() {
    let prefix = unique_prefix("killed");
    let scratch = Scratch::new("killed");
    let (mut guard, out) = start_long_fleet(&prefix, &scratch);
    let needle = out.display().to_string();
    let agent = pid_of(&needle, "agent-3.log").expect("agent 3 is running");
    kill(Pid::from_raw(agent), Signal::SIGKILL).expect("signal sent");
    std::thread::sleep(Duration::from_secs(1));
    assert!(
        guard.wait_for(Duration::ZERO).is_none(),
        "the fleet stopped when one agent died"
    );
    assert!(pid_of(&needle, "plant.log").is_some(), "the plant stopped");
    kill(Pid::from_raw(guard.0.id() as i32), Signal::SIGINT).expect("signal sent");
    let status = guard
        .wait_for(Duration::from_secs(15))
        .expect("fleet exits when interrupted");
    assert!(!status.success());
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut guard.0.stderr.take().expect("piped"), &mut stderr)
        .expect("readable");
    assert!(
        stderr.contains("agent-3") && stderr.contains("killed by signal SIGKILL"),
        "{stderr}"
    );
    assert!(stderr.contains("goes on without it"), "{stderr}");
    let summary = read_summary(&out);
    assert!(
        external_kill_of(&summary, 3).is_some(),
        "the crash is not among the faults: {}",
        summary["faults"]
    );
    assert!(
        processes_mentioning(&needle).is_empty(),
        "processes left running"
    );
    let leftovers = leftover_shared_memory(&prefix);
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}"
    );
    remove_domain_counter(&prefix);
}

/// A fleet whose every process was SIGKILLed (a crashed machine) leaves stale shared memory,
/// here corrupted as well; the next run in the same domain removes it and runs. Cost: two short 5-agent fleets.
#[test]
fn a_run_after_a_crashed_fleet_cleans_up_and_succeeds() {
    let prefix = unique_prefix("crashed");
    let scratch = Scratch::new("crashed");
    let (mut guard, out) = start_long_fleet(&prefix, &scratch);
    let needle = out.display().to_string();
    // Every process of the run at once, then fleet, so that nobody can clean up (children
    // told of fleet's death would leave cleanly).
    for role in [
        "coordinator.log",
        "plant.log",
        "agent-1.log",
        "agent-2.log",
        "agent-3.log",
        "agent-4.log",
        "agent-5.log",
    ] {
        if let Some(pid) = pid_of(&needle, role) {
            let _ = kill(Pid::from_raw(pid), Signal::SIGKILL);
        }
    }
    kill(Pid::from_raw(guard.0.id() as i32), Signal::SIGKILL).expect("signal sent");
    let _ = guard.wait_for(Duration::from_secs(5));
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        !leftover_shared_memory(&prefix).is_empty(),
        "a crash should leave stale shared memory to clean"
    );
    // Corrupted too: the next run removes them by name, without reading them (a look at a
    // corrupted node file made the process that read it die with SIGSEGV).
    fleet_tests::corrupt_shared_memory(&prefix, |_| true, fleet_tests::Corruption::Garbage);

    let next = scratch.path.join("next");
    let output =
        fleet_tests::run_scenario(&prefix, &fleet_tests::scenario("ch4-ex2-proposed"), &next);
    assert!(
        output.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&output.stderr),
        logs(&next)
    );
    let leftovers = leftover_shared_memory(&prefix);
    assert!(
        leftovers.is_empty(),
        "stale shared memory not cleaned: {leftovers:?}"
    );
    remove_domain_counter(&prefix);
}

/// `fleet` killed with SIGKILL cannot stop its children; the kernel tells them (each asked for
/// SIGTERM on its parent's death) and they leave cleanly. Cost: one 5-agent fleet, 2 s.
#[test]
fn a_killed_fleet_takes_its_processes_with_it() {
    let prefix = unique_prefix("orphans");
    let scratch = Scratch::new("orphans");
    let (mut guard, out) = start_long_fleet(&prefix, &scratch);
    let needle = out.display().to_string();
    assert!(pid_of(&needle, "plant.log").is_some(), "the plant runs");
    kill(Pid::from_raw(guard.0.id() as i32), Signal::SIGKILL).expect("signal sent");
    let _ = guard.wait_for(Duration::from_secs(5));
    let killed_at = std::time::Instant::now();
    while !processes_mentioning(&needle).is_empty() && killed_at.elapsed() < Duration::from_secs(5)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = killed_at.elapsed();
    eprintln!("the processes of a killed fleet were gone in {took:?}");
    assert!(
        processes_mentioning(&needle).is_empty(),
        "orphans left running"
    );
    assert!(took <= Duration::from_secs(2), "{took:?}");
    let leftovers = leftover_shared_memory(&prefix);
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}"
    );
    remove_domain_counter(&prefix);
}

/// The fault `summary.json` lists for an agent killed from outside the runtime, if any.
fn external_kill_of(summary: &serde_json::Value, agent: u64) -> Option<&serde_json::Value> {
    summary["faults"].as_array()?.iter().find(|fault| {
        fault["source"] == "external" && fault["kind"] == "kill" && fault["agent"] == agent
    })
}

/// An agent killed while the fleet starts, before it told the plant it is ready: the plant
/// starts without it (it used to wait for it until the start-up limit and abort), the kill is
/// an external fault in the summary, and nothing is left behind. Whether the kill lands before
/// the agent is ready is a race; a try the agent won is run again, at most five times.
/// Cost: one to five 5-agent fleets of 100 ticks, a second or two each.
#[test]
fn an_agent_killed_during_start_up_leaves_the_fleet_going() {
    let prefix = unique_prefix("startkill");
    let scratch = Scratch::new("startkill");
    let path = fleet_tests::variant(
        &scratch,
        "ch4-ex1-proposed",
        "startkill",
        "duration_ticks = 100",
    );
    for attempt in 0..5 {
        let out = scratch.path.join(format!("out-{attempt}"));
        let mut command = fleet(&prefix);
        command.arg("run").arg(&path).arg("--out").arg(&out);
        let mut guard = ChildGuard::spawn(command);
        let needle = out.display().to_string();
        let agent = loop {
            if let Some(pid) = pid_of(&needle, "agent-3.log") {
                break pid;
            }
            assert!(
                guard.wait_for(Duration::ZERO).is_none(),
                "fleet ended first"
            );
            std::thread::sleep(Duration::from_micros(200));
        };
        kill(Pid::from_raw(agent), Signal::SIGKILL).expect("signal sent");
        let status = guard
            .wait_for(Duration::from_secs(60))
            .expect("the fleet ends");
        let plant_log = std::fs::read_to_string(out.join("logs/plant.log")).unwrap_or_default();
        let summary = read_summary(&out);
        let completed = status.success() && summary["completed"] == true;
        if completed && !plant_log.contains("gone before it was ready") {
            eprintln!("try {attempt}: agent 3 was ready before the kill landed; again");
            continue;
        }
        assert!(
            completed,
            "the run did not go on without agent 3: {summary}\n{}",
            logs(&out)
        );
        let fault = external_kill_of(&summary, 3)
            .unwrap_or_else(|| panic!("no external fault: {}", summary["faults"]));
        assert_eq!(fault["tick"], 0, "{fault}");
        assert_eq!(fault["recovered_tick"], serde_json::Value::Null, "{fault}");
        let leftovers = leftover_shared_memory(&prefix);
        assert!(
            leftovers.is_empty(),
            "shared memory left behind: {leftovers:?}\n{}",
            logs(&out)
        );
        assert!(processes_mentioning(&needle).is_empty(), "processes left");
        remove_domain_counter(&prefix);
        eprintln!("try {attempt}: agent 3 killed during start-up; the fleet went on");
        return;
    }
    panic!("in five tries the kill never landed before agent 3 was ready");
}
