//! A results folder that cannot take a file (a full disk): every other file is still written,
//! the run is reported incomplete with the reason, and nothing is left behind. The full disk
//! is `/dev/full` behind the file's name, whose writes fail with ENOSPC as a full disk's do.
//! Cost: two Example 1 fleets of a fraction of a second each.

use std::path::Path;

use fleet_tests::{
    assert_no_leftovers, fleet, logs, read_summary, scenario, unique_prefix, Scratch,
};

/// `fleet run` of Example 1 into `out`, whose `file` is `/dev/full`: its exit code and stderr.
fn run_with_full(
    file: &str,
    test: &str,
    scratch: &Scratch,
) -> (Option<i32>, String, std::path::PathBuf) {
    let prefix = unique_prefix(test);
    let out = scratch.path.join("out");
    std::fs::create_dir_all(&out).expect("results folder");
    std::os::unix::fs::symlink(Path::new("/dev/full"), out.join(file)).expect("symlink");
    let output = fleet(&prefix)
        .arg("run")
        .arg(scenario("ch4-ex1-proposed"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("fleet runs");
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}\n{}", logs(&out));
    assert_no_leftovers(&prefix);
    (output.status.code(), stderr, out)
}

#[test]
fn a_full_disk_under_a_results_file_is_named_and_the_other_files_are_written() {
    let scratch = Scratch::new("full-trajectories");
    let (code, stderr, out) = run_with_full("trajectories.csv", "full-trajectories", &scratch);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("did not complete: disk full writing trajectories.csv"),
        "{stderr}"
    );
    let summary = read_summary(&out);
    assert_eq!(summary["completed"], false, "{summary}");
    assert_eq!(summary["end_reason"], "disk full writing trajectories.csv");
    assert_eq!(
        summary["write_failures"],
        serde_json::json!(["disk full writing trajectories.csv"])
    );
    assert!(
        summary["ticks"].as_u64().is_some_and(|t| t > 0),
        "the run itself went to its end: {summary}"
    );
    for written in ["agents.csv", "scenario.toml", "memory.csv"] {
        assert!(
            std::fs::metadata(out.join(written)).is_ok_and(|m| m.len() > 0),
            "{written} was not written"
        );
    }
}

#[test]
fn a_summary_that_cannot_be_written_is_reported_by_fleet() {
    let scratch = Scratch::new("full-summary");
    let (code, stderr, _) = run_with_full("summary.json", "full-summary", &scratch);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("no summary.json was written: disk full writing summary.json"),
        "{stderr}"
    );
}
