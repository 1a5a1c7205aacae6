//! Storms of job-control signals on every kind of process of a running fleet: SIGSTOP and
//! SIGCONT in quick succession, then a burst of SIGCONTs alone, on `fleet`, the coordinator,
//! the plant and an agent in turn. Each signal cuts a sleep short; none may end a process or
//! the run. The fleet must run on after every storm and stop on Ctrl-C as any fleet does.
//! Cost: one 5-agent fleet for about five seconds.

use std::time::Duration;

use fleet_tests::{
    assert_no_leftovers, fleet, logs, pid_of, processes_mentioning, read_summary, start_long_fleet,
    unique_prefix, Scratch,
};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

/// Stop-continue pairs per storm, then this many SIGCONTs alone.
const PAIRS: usize = 50;
const CONTINUES: usize = 50;

fn storm(pid: i32) {
    let pid = Pid::from_raw(pid);
    for _ in 0..PAIRS {
        let _ = kill(pid, Signal::SIGSTOP);
        std::thread::sleep(Duration::from_millis(2));
        let _ = kill(pid, Signal::SIGCONT);
        std::thread::sleep(Duration::from_millis(2));
    }
    for _ in 0..CONTINUES {
        let _ = kill(pid, Signal::SIGCONT);
    }
}

#[test]
fn job_control_storms_on_every_process_kind_leave_the_run_going() {
    let prefix = unique_prefix("storm");
    let scratch = Scratch::new("storm");
    let (mut guard, out) = start_long_fleet(fleet(&prefix), &scratch);
    let needle = out.display().to_string();
    let fleet_pid = guard.0.id() as i32;
    for role in ["fleet", "coordinator.log", "plant.log", "agent-2.log"] {
        let pid = match role {
            "fleet" => fleet_pid,
            _ => pid_of(&needle, role).unwrap_or_else(|| panic!("no {role} process")),
        };
        storm(pid);
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            guard.wait_for(Duration::ZERO).is_none(),
            "the fleet ended after a storm on {role}\n{}",
            logs(&out)
        );
        for process in ["coordinator.log", "plant.log", "agent-2.log"] {
            assert!(
                pid_of(&needle, process).is_some(),
                "{process} ended after a storm on {role}\n{}",
                logs(&out)
            );
        }
    }
    kill(Pid::from_raw(fleet_pid), Signal::SIGINT).expect("signal sent");
    guard
        .wait_for(Duration::from_secs(40))
        .expect("fleet exits when interrupted");
    let summary = read_summary(&out);
    assert_eq!(summary["end_reason"], "interrupted", "{summary}");
    assert!(
        summary["ticks"].as_u64().is_some_and(|t| t > 100),
        "the fleet did not run on: {summary}"
    );
    assert!(!logs(&out).contains("panicked"), "{}", logs(&out));
    assert!(processes_mentioning(&needle).is_empty(), "processes left");
    assert_no_leftovers(&prefix);
}
