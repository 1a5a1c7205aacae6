//! `fleet sweep` end to end: six fleets of processes (three seeds times two delay bounds of
//! Chapter 4 Example 1, 15 ticks each, two at a time), then `sweep.csv` and `sweep.json`
//! checked against each other and against the runs' own summaries; and a bad grid value
//! refused before any run starts. Cost: about 3 s once the binaries are built.

use std::path::Path;

use fleet_tests::{assert_no_leftovers, csv, fleet, scenario, unique_prefix, Scratch};
use serde_json::Value;

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("JSON")
}

#[test]
fn a_sweep_runs_every_seed_and_grid_point_and_aggregates_them() {
    let prefix = unique_prefix("sweep");
    let scratch = Scratch::new("sweep");
    let out = scratch.path.join("sweep");
    let output = fleet(&prefix)
        .arg("sweep")
        .arg(scenario("ch4-ex1-proposed"))
        .args(["--seeds", "1..3", "--set", "duration_ticks=15"])
        .args(["--grid", "communication.delay.max_ticks=1,3", "--jobs", "2"])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("fleet runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stdout}\n{stderr}");

    let rows = csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 6, "{rows:?}");
    let column = "controller.metrics.disagreement_final";
    for (index, row) in rows.iter().enumerate() {
        assert_eq!(row["run"], (index + 1).to_string());
        assert_eq!(row["completed"], "true", "{row:?}");
        // Each row is its run's own summary.
        let summary = json(&out.join(&row["folder"]).join("summary.json"));
        assert_eq!(row["seed"], summary["seed"].to_string());
        assert_eq!(summary["ticks"], 15);
        let final_d: f64 = row[column].parse().expect("a number");
        assert_eq!(
            Some(final_d),
            summary["controller"]["metrics"]["disagreement_final"].as_f64()
        );
        let toml = std::fs::read_to_string(out.join(&row["folder"]).join("scenario.toml"))
            .expect("scenario");
        let bound = format!("max_ticks = {}", row["communication.delay.max_ticks"]);
        assert!(
            toml.contains(&bound),
            "{bound} not in the run's scenario.toml"
        );
    }
    assert_eq!(
        rows.iter()
            .map(|r| r["communication.delay.max_ticks"].as_str())
            .collect::<Vec<_>>(),
        ["1", "1", "1", "3", "3", "3"]
    );
    // The mean per grid point, by hand from the rows.
    let summary = json(&out.join("sweep.json"));
    for (point, bound) in summary["points"]
        .as_array()
        .expect("points")
        .iter()
        .zip(["1", "3"])
    {
        let values: Vec<f64> = rows
            .iter()
            .filter(|r| r["communication.delay.max_ticks"] == bound)
            .map(|r| r[column].parse().expect("number"))
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let stats = &point["numbers"][column];
        assert_eq!(point["completed"], 3, "{point}");
        assert_eq!(stats["n"], 3);
        let reported = stats["mean"].as_f64().expect("mean");
        assert!(
            (reported - mean).abs() <= 1e-12 * mean.abs().max(1.0),
            "{reported} vs {mean}"
        );
        let (lo, hi) = (
            stats["ci95"][0].as_f64().expect("lo"),
            stats["ci95"][1].as_f64().expect("hi"),
        );
        assert!(lo <= mean && mean <= hi, "{stats}");
    }
    assert_no_leftovers(&prefix);
}

#[test]
fn a_bad_grid_value_is_refused_before_any_run() {
    let prefix = unique_prefix("sweepbad");
    let scratch = Scratch::new("sweepbad");
    let out = scratch.path.join("sweep");
    let output = fleet(&prefix)
        .arg("sweep")
        .arg(scenario("ch4-ex1-proposed"))
        .args([
            "--seeds",
            "1..2",
            "--grid",
            "communication.delay.max_ticks=2,0",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("fleet runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("run 3 (seed 1)"), "{stderr}");
    assert!(stderr.contains("communication.delay"), "{stderr}");
    assert!(
        stderr.contains("--set communication.delay.max_ticks=0"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing ran, nothing was written");
}
