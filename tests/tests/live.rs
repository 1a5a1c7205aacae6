//! Live commands on a running fleet, from another `fleet` process: `ps` lists the run and its
//! processes with their states, `stall`/`resume` freeze and thaw one agent and the coordinator
//! (whose run goes on), `kill` takes one
//! down and `restart` brings it back, `delay`/`drop` disturb its links, and a second fleet run
//! beside it is not affected. Cost: one endless 5-agent fleet for a few seconds, and two runs
//! of 100 ticks of Example 1 (about a second each).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use fleet_tests::{
    assert_no_leftovers, fleet, read_summary, run_path_completed, start_long_fleet, unique_prefix,
    variant, Scratch,
};

const KILL_AND_RESTART: &str = r#"
[[fault]]
kind = "kill"
agent = 2
at_tick = 20

[[fault]]
kind = "restart"
agent = 2
at_tick = 40
"#;

fn pid_of(ps: &str, process: &str) -> String {
    ps.lines()
        .find(|l| l.split_whitespace().next() == Some(process))
        .and_then(|l| l.split_whitespace().nth(1))
        .unwrap_or("missing")
        .to_string()
}

/// A `fleet` command that sees only this test's registry (`$TMPDIR/dmpc-fleets`).
fn fleet_in(prefix: &str, tmp: &Path) -> Command {
    let mut command = fleet(prefix);
    command.env("TMPDIR", tmp);
    command
}

fn output(mut command: Command) -> Output {
    command.output().expect("fleet can be started")
}

fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn registry_files(tmp: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(tmp.join("dmpc-fleets"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect()
}

fn state_of(ps: &str, process: &str) -> String {
    ps.lines()
        .find(|l| l.split_whitespace().next() == Some(process))
        .and_then(|l| l.split_whitespace().nth(2))
        .unwrap_or("missing")
        .to_string()
}

#[test]
fn live_faults_act_on_a_running_fleet_and_a_fleet_beside_it_is_not_affected() {
    let prefix = unique_prefix("live");
    let scratch = Scratch::new("live");
    let tmp = scratch.path.join("tmp");
    std::fs::create_dir_all(&tmp).expect("tmp");
    let (mut guard, out) = start_long_fleet(fleet_in(&prefix, &tmp), &scratch);

    let files = registry_files(&tmp);
    assert_eq!(files.len(), 1, "one registry file: {files:?}");
    let run = files[0]
        .file_stem()
        .and_then(|s| s.to_str())
        .expect("run id")
        .to_string();
    let list = stdout(&output({
        let mut c = fleet_in(&prefix, &tmp);
        c.arg("ps");
        c
    }));
    assert!(list.contains(&run) && list.contains("running"), "{list}");

    let ps = |tmp: &Path| {
        let mut c = fleet_in(&prefix, tmp);
        c.args(["ps", &run]);
        stdout(&output(c))
    };
    let table = ps(&tmp);
    for process in ["coordinator", "plant", "agent-1", "agent-5"] {
        let state = state_of(&table, process);
        assert!(
            state == "running" || state == "sleeping",
            "{process}: {state}\n{table}"
        );
    }

    let act = |verb: &str, process: &str| {
        let mut c = fleet_in(&prefix, &tmp);
        c.args([verb, &run, process]);
        let result = output(c);
        assert!(
            result.status.success(),
            "fleet {verb} {process}: {result:?}"
        );
    };
    let act_with = |verb: &str, process: &str, extra: &[&str]| {
        let mut c = fleet_in(&prefix, &tmp);
        c.args([verb, &run, process]).args(extra);
        let result = output(c);
        assert!(
            result.status.success(),
            "fleet {verb} {process}: {result:?}"
        );
    };
    act("stall", "2");
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(state_of(&ps(&tmp), "agent-2"), "stopped");
    act("resume", "agent-2");
    std::thread::sleep(Duration::from_millis(200));
    assert_ne!(state_of(&ps(&tmp), "agent-2"), "stopped");

    // Stalling the coordinator and resuming it (SIGSTOP, then SIGCONT, which cuts its sleep
    // short) must not end the run as if it had been asked to stop.
    act("stall", "coordinator");
    std::thread::sleep(Duration::from_millis(300));
    act("resume", "coordinator");
    std::thread::sleep(Duration::from_millis(300));
    let table = ps(&tmp);
    let state = state_of(&table, "coordinator");
    assert!(state == "running" || state == "sleeping", "{table}");
    assert!(
        guard.wait_for(Duration::ZERO).is_none(),
        "resuming the coordinator ended the fleet"
    );

    // An unknown process is refused with the names that exist.
    let mut c = fleet_in(&prefix, &tmp);
    c.args(["kill", &run, "9"]);
    let refused = output(c);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("agent-1"));

    // A killed agent no longer stops the fleet: the plant goes on without it.
    act("kill", "3");
    std::thread::sleep(Duration::from_millis(500));
    let table = ps(&tmp);
    assert_eq!(state_of(&table, "agent-3"), "exited", "{table}");
    assert_ne!(state_of(&table, "plant"), "exited", "{table}");
    assert!(
        guard.wait_for(Duration::ZERO).is_none(),
        "the fleet stopped"
    );

    // Meanwhile a second fleet on the same machine and prefix runs a scripted kill and restart
    // to its end; it must be exactly what it is when run alone.
    let scripted = variant(&scratch, "ch4-ex1-proposed", "ch4-kill", KILL_AND_RESTART);
    let (beside, beside_out) = run_path_completed(&scripted, &prefix, scratch.path.join("beside"));
    assert_eq!(beside["completed"], true);

    let pid_before = pid_of(&table, "agent-3");
    act("restart", "3");
    std::thread::sleep(Duration::from_millis(500));
    let table = ps(&tmp);
    let state = state_of(&table, "agent-3");
    assert!(state == "running" || state == "sleeping", "{table}");
    assert_ne!(pid_of(&table, "agent-3"), pid_before, "a new process");
    act_with("delay", "2", &["2", "--for", "5"]);
    act_with("drop", "4", &["0.5", "--for", "5"]);
    std::thread::sleep(Duration::from_millis(300));

    // The plant's death ends the first fleet; what it collected, faults included, is written.
    act("kill", "plant");
    let status = guard
        .wait_for(Duration::from_secs(20))
        .expect("the fleet stops once its plant is killed");
    assert!(
        !status.success(),
        "a run without its plant must not report success"
    );
    let stderr = {
        let mut text = String::new();
        if let Some(mut pipe) = guard.0.stderr.take() {
            use std::io::Read;
            let _ = pipe.read_to_string(&mut text);
        }
        text
    };
    assert!(
        stderr.contains("plant"),
        "the dead process is named: {stderr}"
    );
    let summary = read_summary(&out);
    let live: Vec<String> = summary["faults"]
        .as_array()
        .expect("faults")
        .iter()
        .filter(|f| f["source"] == "live")
        .map(|f| f["kind"].as_str().unwrap_or("?").to_string())
        .collect();
    for kind in ["stall", "resume", "kill", "restart", "delay", "drop"] {
        assert!(
            live.iter().any(|k| k == kind),
            "{kind} not recorded: {live:?}"
        );
    }
    let faults = summary["faults"].as_array().expect("faults");
    assert!(
        !faults.iter().any(|f| f["source"] == "external"),
        "a live kill is not an external fault too: {faults:?}"
    );
    assert_eq!(
        summary["end_reason"], "aborted: plant killed by signal SIGKILL",
        "{summary}"
    );
    assert!(
        registry_files(&tmp).is_empty(),
        "the registry is removed with the run"
    );

    let (alone, alone_out) = run_path_completed(&scripted, &prefix, scratch.path.join("alone"));
    assert_eq!(alone["faults"], beside["faults"]);
    let read = |out: &Path| std::fs::read(out.join("trajectories.csv")).expect("trajectories.csv");
    assert!(
        read(&alone_out) == read(&beside_out),
        "the fleet beside the broken one is not the fleet run alone"
    );
    assert_no_leftovers(&prefix);
}

/// The start time (`/proc/<pid>/stat` field 22) of a live process.
fn start_time(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("stat");
    let after_name = &stat[stat.rfind(')').expect("a command name") + 1..];
    after_name
        .split_whitespace()
        .nth(19)
        .and_then(|s| s.parse().ok())
        .expect("field 22")
}

#[test]
fn a_stale_run_never_signals_a_process_that_took_its_pid() {
    let prefix = unique_prefix("live-stale");
    let scratch = Scratch::new("live-stale");
    let tmp = scratch.path.join("tmp");
    std::fs::create_dir_all(tmp.join("dmpc-fleets")).expect("registry folder");
    // A run whose fleet was SIGKILLed: its fleet is gone and its agent's pid is now an
    // unrelated process's (a `sleep` that started later than the recorded agent).
    let mut gone = Command::new("true").spawn().expect("true");
    let gone_pid = gone.id();
    gone.wait().expect("reaped");
    let bystander = fleet_tests::ChildGuard::spawn({
        let mut c = Command::new("sleep");
        c.arg("60");
        c
    });
    let pid = bystander.0.id();
    let registry = serde_json::json!({
        "run": "stale-run",
        "fleet": { "pid": gone_pid, "start": 1 },
        "out": scratch.path.join("stale-out"),
        "processes": [{ "name": "agent-1", "process": { "pid": pid, "start": start_time(pid) - 1 } }],
    });
    let file = tmp.join("dmpc-fleets/stale-run.json");
    std::fs::write(&file, registry.to_string()).expect("registry");

    for verb in ["stall", "kill", "delay"] {
        let mut c = fleet_in(&prefix, &tmp);
        c.args([verb, "stale-run", "1"]);
        if verb == "delay" {
            c.args(["2", "--for", "5"]);
        }
        let result = output(c);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{verb} must fail: {stderr}");
        assert!(
            stderr.contains("already exited") || stderr.contains("is gone"),
            "{verb}: {stderr}"
        );
    }
    let state = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("still there");
    let state = state[state.rfind(')').expect("name") + 2..].chars().next();
    assert_eq!(
        state,
        Some('S'),
        "the bystander is neither stopped nor killed"
    );
    let list = stdout(&output({
        let mut c = fleet_in(&prefix, &tmp);
        c.arg("ps");
        c
    }));
    assert!(
        list.contains("stale-run") && list.contains("stale"),
        "{list}"
    );

    // The next run removes the stale registry file and leaves nothing of its own.
    let scenario = fleet_tests::scenario("ch4-ex1-proposed");
    let mut c = fleet_in(&prefix, &tmp);
    c.arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(scratch.path.join("next"));
    let result = output(c);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(!file.exists(), "the stale run's registry file is removed");
    assert!(
        registry_files(&tmp).is_empty(),
        "{:?}",
        registry_files(&tmp)
    );
    assert_no_leftovers(&prefix);
}
