//! Garbage in a running fleet's shared memory, file kind by file kind: the fleet either goes
//! on or stops with the process and the signal named (SIGSEGV, SIGBUS), never hangs, never
//! panics, and leaves no process and no file behind: a run's files are removed by name,
//! without being read. Cost: eight 5-agent fleets of 3-6 s each.

use std::time::{Duration, Instant};

use fleet_tests::{
    corrupt_shared_memory, fleet, leftover_shared_memory, logs, processes_mentioning, read_summary,
    start_long_fleet, unique_prefix, Corruption, Scratch,
};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

/// How long a corrupted fleet may take to stop (its processes notice at their next look).
const STOP_LIMIT: Duration = Duration::from_secs(30);
/// How long a fleet that goes on is watched before it is stopped with Ctrl-C.
const GOES_ON_FOR: Duration = Duration::from_secs(2);

#[test]
fn service_dynamic_configs() {
    corrupted(
        "dynamic",
        |name| name.ends_with(".dynamic"),
        Corruption::Garbage,
    );
}

#[test]
fn connections() {
    corrupted(
        "connection",
        |name| name.ends_with(".connection"),
        Corruption::Garbage,
    );
}

#[test]
fn data_segments() {
    corrupted("data", |name| name.ends_with(".data"), Corruption::Garbage);
}

#[test]
fn truncated_data_segments() {
    corrupted(
        "datatrunc",
        |name| name.ends_with(".data"),
        Corruption::Truncate,
    );
}

#[test]
fn bells() {
    corrupted("bell", |name| name.ends_with(".bell"), Corruption::Garbage);
}

#[test]
fn truncated_bells() {
    corrupted(
        "belltrunc",
        |name| name.ends_with(".bell"),
        Corruption::Truncate,
    );
}

#[test]
fn node_files() {
    let selects = |name: &str| name.contains(".node_monitor") || name.ends_with(".details");
    corrupted("node", selects, Corruption::Garbage);
}

#[test]
fn service_configs_and_tags() {
    let selects = |name: &str| name.ends_with(".service") || name.ends_with("_tag");
    corrupted("service", selects, Corruption::Garbage);
}

/// Starts the long Example 1 fleet, corrupts the files `selects` picks, and checks the end.
fn corrupted(test: &str, selects: impl Fn(&str) -> bool, how: Corruption) {
    let prefix = unique_prefix(&format!("shm{test}"));
    let scratch = Scratch::new(&format!("shm{test}"));
    let (mut guard, out) = start_long_fleet(fleet(&prefix), &scratch);
    let count = corrupt_shared_memory(&prefix, selects, how);
    assert!(count > 0, "no file of the kind to corrupt");
    let corrupted_at = Instant::now();
    let status = match guard.wait_for(GOES_ON_FOR) {
        Some(status) => status,
        None => {
            // The fleet goes on: it must still stop as any fleet does.
            kill(Pid::from_raw(guard.0.id() as i32), Signal::SIGINT).expect("signal sent");
            guard.wait_for(STOP_LIMIT).unwrap_or_else(|| {
                panic!("the fleet hangs after {test} was corrupted\n{}", logs(&out))
            })
        }
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut guard.0.stderr.take().expect("piped"), &mut stderr)
        .expect("readable");
    eprintln!(
        "{test}: {count} files, fleet ended after {:?}: {}",
        corrupted_at.elapsed(),
        stderr
            .lines()
            .find(|l| l.starts_with("error"))
            .unwrap_or("")
    );
    assert!(
        !status.success(),
        "a corrupted or interrupted run is not a success"
    );
    let all_logs = logs(&out);
    assert!(
        !stderr.contains("panicked") && !all_logs.contains("panicked"),
        "{stderr}\n{all_logs}"
    );
    let named = stderr.contains("killed by signal SIG") || stderr.contains("interrupted by SIGINT");
    assert!(named, "the end is not named: {stderr}");
    // Every end leaves a summary (`fleet`'s own when the coordinator died) with its reason.
    let summary = read_summary(&out);
    assert_eq!(summary["completed"], false, "{summary}");
    let reason = summary["end_reason"].as_str().unwrap_or("");
    assert!(
        reason == "interrupted" || reason.starts_with("aborted: "),
        "{summary}"
    );
    let leftovers = leftover_shared_memory(&prefix);
    assert!(leftovers.is_empty(), "files left behind: {leftovers:?}");
    assert!(
        processes_mentioning(&out.display().to_string()).is_empty(),
        "processes left running"
    );
}
