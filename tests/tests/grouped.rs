//! Agents grouped per process (`--group k`, `[processes] agents_per_process`): a lockstep run
//! is byte-identical to a process per agent, a fault on a grouped agent takes its process's
//! agents and says which, a live `kill` of a grouped agent names its group, and a real-time
//! grouped fleet runs. Cost: six runs of 5 agents and 60-100 ticks (about a second each once
//! built), one real-time run of 100 ticks at 50 ms (5 s), and one endless fleet for a few
//! seconds.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use fleet_tests::{
    assert_no_leftovers, csv, fleet, run_completed_with, run_path_completed, start_long_fleet_with,
    unique_prefix, variant, Scratch,
};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::Value;

fn trajectories(out: &Path) -> Vec<u8> {
    std::fs::read(out.join("trajectories.csv")).expect("trajectories.csv")
}

/// Ticks at which the plant had no answer from `agent` (events.jsonl).
fn late_ticks(out: &Path, agent: u64) -> Vec<u64> {
    let text = std::fs::read_to_string(out.join("events.jsonl")).expect("events.jsonl");
    text.lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|e| e["kind"] == "late" && e["agent"] == agent)
        .filter_map(|e| e["tick"].as_u64())
        .collect()
}

/// Agents in `summary.json`, and how many processes they ran in.
fn pids(summary: &Value) -> (usize, usize) {
    let agents = summary["agents"].as_array().cloned().unwrap_or_default();
    let pids: std::collections::BTreeSet<u64> =
        agents.iter().filter_map(|a| a["pid"].as_u64()).collect();
    (agents.len(), pids.len())
}

#[test]
fn grouped_agents_run_as_they_do_alone_and_a_fault_takes_their_process() {
    let prefix = unique_prefix("grouped");
    let scratch = Scratch::new("grouped");
    // A periodic consensus fleet and a self-triggered one (its schedule skips ticks), each in
    // groups of 2 (5 agents: 1-2, 3-4, 5) and of all 5, against a process per agent.
    for name in ["ch4-ex1-proposed", "ch3-st-dmpc"] {
        let alone = scratch.path.join(format!("{name}-alone"));
        run_completed_with(name, &prefix, &alone, &[]);
        for group in ["2", "5"] {
            let grouped = scratch.path.join(format!("{name}-group{group}"));
            let summary = run_completed_with(name, &prefix, &grouped, &["--group", group]);
            assert!(
                trajectories(&alone) == trajectories(&grouped),
                "{name}: trajectories.csv differs with --group {group}"
            );
            let processes = if group == "2" { 3 } else { 1 };
            assert_eq!(pids(&summary), (5, processes), "{summary}");
        }
    }
    assert!(scratch
        .path
        .join("ch4-ex1-proposed-group2/logs/agents-3-4.log")
        .exists());

    // Agent 3 killed at tick 20 and restarted at 40, in groups of 2: its process holds agent
    // 4 too, and both are down from 20 to 39, then back.
    let faults = "[processes]\nagents_per_process = 2\n\
                  [[fault]]\nkind = \"kill\"\nagent = 3\nat_tick = 20\n\
                  [[fault]]\nkind = \"restart\"\nagent = 3\nat_tick = 40\n";
    let path = variant(&scratch, "ch4-ex1-proposed", "grouped-kill", faults);
    let (summary, out) = run_path_completed(&path, &prefix, scratch.path.join("kill"));
    let listed = summary["faults"].as_array().cloned().unwrap_or_default();
    for kind in ["kill", "restart"] {
        let fault = listed.iter().find(|f| f["kind"] == kind).expect(kind);
        assert_eq!(fault["agent"], 3, "{fault}");
        assert_eq!(fault["agents"], serde_json::json!([3, 4]), "{fault}");
    }
    for agent in [3, 4] {
        assert_eq!(
            late_ticks(&out, agent),
            (20..40).collect::<Vec<_>>(),
            "late ticks of agent {agent}"
        );
    }
    assert!(
        late_ticks(&out, 2).is_empty(),
        "agent 2 was not in the group"
    );
    assert!(out.join("logs/agents-3-4.restart1.log").exists());
    assert_no_leftovers(&prefix);
}

#[test]
fn a_real_time_grouped_fleet_runs_every_agent_on_its_own_clock() {
    let prefix = unique_prefix("grouprt");
    let scratch = Scratch::new("grouprt");
    let out = scratch.path.join("out");
    let summary = run_completed_with("ch4-ex1-realtime", &prefix, &out, &["--group", "5"]);
    assert_eq!(pids(&summary), (5, 1), "{summary}");
    // Every agent computed, on its own instants, in the one process.
    let rows = csv(&out.join("agents.csv"));
    for agent in 1..=5 {
        let computed = rows
            .iter()
            .filter(|r| r["agent"] == agent.to_string() && r["triggered"] == "true")
            .count();
        assert!(computed >= 50, "agent {agent} computed {computed} times");
    }
    assert!(out.join("logs/agents-1-5.log").exists());
    assert_no_leftovers(&prefix);
}

#[test]
fn a_live_kill_of_a_grouped_agent_says_it_takes_the_group() {
    let prefix = unique_prefix("groupkill");
    let scratch = Scratch::new("groupkill");
    let tmp = scratch.path.join("tmp");
    std::fs::create_dir_all(&tmp).expect("tmp");
    let in_tmp = || {
        let mut command = fleet(&prefix);
        command.env("TMPDIR", &tmp);
        command
    };
    let grouped = "[processes]\nagents_per_process = 2\n";
    let (mut guard, out) = start_long_fleet_with(in_tmp(), &scratch, grouped);
    let run = std::fs::read_dir(tmp.join("dmpc-fleets"))
        .expect("registry")
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "json"))
        .and_then(|p| p.file_stem().and_then(|s| s.to_str()).map(str::to_string))
        .expect("run id");
    let run_fleet = |args: &[&str]| {
        let mut command: Command = in_tmp();
        command.args(args);
        command.output().expect("fleet can be started")
    };
    let killed = run_fleet(&["kill", &run, "4"]);
    let said = String::from_utf8_lossy(&killed.stdout).into_owned();
    assert!(killed.status.success(), "{said}");
    assert!(
        said.contains("killed agents-3-4") && said.contains("with its agents 3, 4"),
        "{said}"
    );
    let ps = run_fleet(&["ps", &run]);
    let table = String::from_utf8_lossy(&ps.stdout).into_owned();
    assert!(
        table.contains("agents-1-2") && table.contains("agent-5"),
        "{table}"
    );
    assert!(
        guard.wait_for(Duration::ZERO).is_none(),
        "the fleet goes on without the group"
    );
    // Ctrl-C ends the run as any run ends: a summary, and no shared memory left.
    let pid = Pid::from_raw(guard.0.id() as i32);
    kill(pid, Signal::SIGINT).expect("signal sent");
    assert!(
        guard.wait_for(Duration::from_secs(40)).is_some(),
        "fleet stops"
    );
    let summary = fleet_tests::read_summary(&out);
    let kill_fault = summary["faults"]
        .as_array()
        .and_then(|f| f.first().cloned());
    let kill_fault = kill_fault.expect("the live kill is listed");
    assert_eq!(
        (&kill_fault["kind"], &kill_fault["agents"]),
        (&serde_json::json!("kill"), &serde_json::json!([3, 4])),
        "{kill_fault}"
    );
    assert_no_leftovers(&prefix);
}
