//! Live commands on a running fleet, from another `fleet` process: `ps` lists the run and its
//! processes with their states, `stall`/`resume` freeze and thaw one agent, `kill` takes one
//! down. Cost: one 5-agent fleet for a few seconds.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use fleet_tests::{assert_no_leftovers, fleet, start_long_fleet, unique_prefix, Scratch};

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
fn ps_stall_resume_and_kill_act_on_a_running_fleet() {
    let prefix = unique_prefix("live");
    let scratch = Scratch::new("live");
    let tmp = scratch.path.join("tmp");
    std::fs::create_dir_all(&tmp).expect("tmp");
    let (mut guard, _out) = start_long_fleet(fleet_in(&prefix, &tmp), &scratch);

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
    act("stall", "2");
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(state_of(&ps(&tmp), "agent-2"), "stopped");
    act("resume", "agent-2");
    std::thread::sleep(Duration::from_millis(200));
    assert_ne!(state_of(&ps(&tmp), "agent-2"), "stopped");

    // An unknown process is refused with the names that exist.
    let mut c = fleet_in(&prefix, &tmp);
    c.args(["kill", &run, "9"]);
    let refused = output(c);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("agent-1"));

    act("kill", "3");
    let status = guard
        .wait_for(Duration::from_secs(20))
        .expect("the fleet stops once an agent is killed");
    assert!(
        !status.success(),
        "a run with a killed agent must not report success"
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
        stderr.contains("agent-3"),
        "the dead process is named: {stderr}"
    );
    assert!(
        registry_files(&tmp).is_empty(),
        "the registry is removed with the run"
    );
    assert_no_leftovers(&prefix);
}
