//! Ctrl-C on a running fleet stops every process and leaves no shared memory behind.
//! Cost: one fleet of 5 agents running for about two seconds.

use std::time::Duration;

use fleet_tests::{
    fleet, leftover_shared_memory, logs, remove_domain_counter, unique_prefix, workspace,
    ChildGuard, Scratch,
};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

/// Processes whose command line mentions `needle` (the run's results folder).
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if cmdline.contains(needle) && !cmdline.contains("cargo") {
            found.push(cmdline);
        }
    }
    found
}

#[test]
fn ctrl_c_stops_every_child_and_removes_the_runs_shared_memory() {
    let prefix = unique_prefix("ctrlc");
    let scratch = Scratch::new("ctrlc");
    let long_run = scratch.path.join("long.toml");
    let base = workspace().join("scenarios").join("ch4-ex1-proposed.toml");
    std::fs::write(
        &long_run,
        format!(
            "base = {:?}\nname = \"ch4-long\"\nduration_ticks = 10000000\n",
            base.display().to_string()
        ),
    )
    .expect("scenario written");
    let out = scratch.path.join("out");
    let mut command = fleet(&prefix);
    command.arg("run").arg(&long_run).arg("--out").arg(&out);
    let mut guard = ChildGuard::spawn(command);

    // Wait until the plant is ticking.
    let started = std::time::Instant::now();
    while !std::fs::read_to_string(out.join("logs/plant.log")).is_ok_and(|l| l.contains("starting"))
    {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "fleet never started\n{}",
            logs(&out)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    let needle = out.display().to_string();
    assert!(
        processes_mentioning(&needle).len() >= 7,
        "not all processes running: {:?}",
        processes_mentioning(&needle)
    );

    kill(Pid::from_raw(guard.0.id() as i32), Signal::SIGINT).expect("signal sent");
    let status = guard
        .wait_for(Duration::from_secs(15))
        .expect("fleet exits after Ctrl-C");
    assert!(
        !status.success(),
        "an interrupted run must not report success"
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
