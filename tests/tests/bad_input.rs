//! Bad input never starts a fleet and never panics. Cost: one `fleet validate` per file of
//! `scenarios/bad/` (milliseconds each), one refused `fleet run`, and two agent processes that
//! wait for a setup that never comes (about ten seconds each, run in parallel).

use std::time::Duration;

use fleet_tests::{bin_dir, fleet, unique_prefix, workspace, ChildGuard};

#[test]
fn every_bad_scenario_is_refused_with_a_message_naming_the_field() {
    let dir = workspace().join("scenarios").join("bad");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir)
        .expect("scenarios/bad exists")
        .flatten()
    {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("readable");
        let Some(expected) = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect:"))
            .map(str::trim)
        else {
            panic!("{} has no '# expect:' first line", path.display());
        };
        let output = fleet("unused_")
            .arg("validate")
            .arg(&path)
            .output()
            .expect("fleet runs");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(
            output.status.code(),
            Some(2),
            "{}: {stderr}",
            path.display()
        );
        assert!(
            stderr.contains(expected),
            "{}: expected {expected:?} in {stderr:?}",
            path.display()
        );
        assert!(
            !stderr.contains("panicked"),
            "{}: panicked: {stderr}",
            path.display()
        );
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} bad files checked");
}

#[test]
fn a_bad_scenario_starts_no_process() {
    let prefix = unique_prefix("badrun");
    let out = workspace().join("target").join("e2e").join(&prefix);
    let bad = workspace()
        .join("scenarios")
        .join("bad")
        .join("zero-horizon.toml");
    let output = fleet(&prefix)
        .arg("run")
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("fleet runs");
    assert_eq!(
        output.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(String::from_utf8_lossy(&output.stderr).contains("controller.horizon"));
    assert!(
        !out.exists(),
        "a results folder was created for a refused scenario"
    );
}

#[test]
fn an_agent_with_a_wrong_run_or_id_exits_with_a_clear_error() {
    let prefix = unique_prefix("badagent");
    let start = |args: &[&str]| {
        let mut command = std::process::Command::new(bin_dir().join("agent"));
        command.args(args).env(fleet_tests::PREFIX_ENV, &prefix);
        ChildGuard::spawn(command)
    };
    let mut bad_id = start(&["--run", "nosuchrun", "--id", "0"]);
    let status = bad_id
        .wait_for(Duration::from_secs(5))
        .expect("exits at once");
    assert!(!status.success());
    let mut no_run = start(&["--run", "nosuchrun", "--id", "3"]);
    let status = no_run.wait_for(Duration::from_secs(30)).expect("gives up");
    assert!(!status.success());
    let mut stderr = String::new();
    use std::io::Read;
    no_run
        .0
        .stderr
        .take()
        .expect("piped")
        .read_to_string(&mut stderr)
        .expect("readable");
    assert!(
        stderr.contains("no setup for agent 3 in run nosuchrun"),
        "{stderr}"
    );
    fleet_tests::remove_domain_counter(&prefix);
}

/// Output that cannot be written (a full device, a closed pipe) is dropped: `fleet` ends as it
/// would have, with no panic. Cost: two `fleet` commands of milliseconds.
#[test]
fn output_to_a_full_device_is_dropped_without_a_panic() {
    let prefix = fleet_tests::unique_prefix("full-device");
    let scratch = fleet_tests::Scratch::new("full-device");
    for args in [
        vec![
            "validate".to_string(),
            fleet_tests::scenario("ch4-ex1-proposed")
                .display()
                .to_string(),
        ],
        vec!["ps".to_string()],
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let result = fleet_tests::fleet(&prefix)
            .env("TMPDIR", &scratch.path)
            .args(&args)
            .stdout(full)
            .output()
            .expect("fleet runs");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(result.status.code(), Some(0), "{args:?}: {stderr}");
    }
}

/// `--time-scale` only means something on the real-time clock: on a lockstep run it is
/// refused (it used to be ignored without a word). Cost: one `fleet run` that starts nothing.
#[test]
fn a_time_scale_on_a_lockstep_run_is_refused() {
    let prefix = unique_prefix("lockstep-scale");
    let result = fleet(&prefix)
        .args([
            "run",
            "scenarios/ch4-ex1-proposed.toml",
            "--time-scale",
            "10",
        ])
        .output()
        .expect("fleet runs");
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("add --clock realtime"), "{stderr}");
}
