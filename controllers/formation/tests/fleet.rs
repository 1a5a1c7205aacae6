//! The formation kind end to end: a fleet of real processes (coordinator, plant, one agent per
//! vehicle) over iceoryx2 runs `scenarios/formation-4.toml`, and `fleet validate` refuses a
//! broken section naming the file and the field. Cost: one 4-agent fleet of 120 ticks (well
//! under a second once the binaries are built; the first test builds them in release mode).

use std::path::PathBuf;

use fleet_tests::{
    assert_no_leftovers, csv, fleet, run_path_completed, unique_prefix, workspace, Scratch,
};

fn scenario() -> PathBuf {
    workspace().join("controllers/formation/scenarios/formation-4.toml")
}

fn metric(summary: &serde_json::Value, key: &str) -> f64 {
    summary["controller"]["metrics"][key]
        .as_f64()
        .unwrap_or_else(|| panic!("metric {key}: {}", summary["controller"]["metrics"]))
}

#[test]
fn four_vehicles_reach_their_square_within_the_bound() {
    let prefix = unique_prefix("formation");
    let scratch = Scratch::new("formation");
    let (summary, out) = run_path_completed(&scenario(), &prefix, scratch.path.join("run"));
    assert_no_leftovers(&prefix);

    // From about 7.4 m to below a millimetre, and at the reference velocity.
    assert!(metric(&summary, "formation_error_initial_m") > 5.0);
    assert!(metric(&summary, "formation_error_ratio_final") < 1e-4);
    assert!(metric(&summary, "velocity_error_final_m_s") < 1e-3);
    // The scattered start saturates the first plans; the bound holds.
    let ratio = summary["constraints"]["max_input_ratio"]
        .as_f64()
        .expect("ratio");
    assert!(ratio <= 1.0 + 1e-9, "max |u| / u_max = {ratio}");
    assert!(
        ratio >= 1.0 - 1e-6,
        "the bound should bind at the start: {ratio}"
    );
    assert_eq!(summary["agents"].as_array().map(Vec::len), Some(4));

    let rows = csv(&out.join("formation.csv"));
    assert_eq!(rows.len(), 120, "one row per tick");
    assert!(out.join("figures/formation_error.png").is_file());
}

#[test]
fn a_broken_section_is_refused_with_the_file_and_the_field() {
    let scratch = Scratch::new("formation-bad");
    let text = std::fs::read_to_string(scenario()).expect("scenario");
    let broken = text.replacen("position = [2.0, 2.0]", "position = [2.0]", 1);
    let path = scratch.path.join("broken.toml");
    std::fs::write(&path, broken).expect("written");
    let output = fleet(&unique_prefix("formation-bad"))
        .arg("validate")
        .arg(&path)
        .output()
        .expect("fleet runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("broken.toml"), "{stderr}");
    assert!(
        stderr.contains("controller.offset[2].position: has 1 numbers, the model has 2 axes"),
        "{stderr}"
    );
}

#[test]
fn the_delays_experiment_reports_its_three_runs() {
    let prefix = unique_prefix("formation-exp");
    let scratch = Scratch::new("formation-exp");
    let out = scratch.path.join("reproduce");
    let output = fleet(&prefix)
        .args(["reproduce", "formation-delays", "--out"])
        .arg(&out)
        .output()
        .expect("fleet runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_no_leftovers(&prefix);
    let report = std::fs::read_to_string(out.join("REPORT.md")).expect("REPORT.md");
    for run in [
        "formation-4-no-delay",
        "formation-4",
        "formation-4-long-delay",
    ] {
        assert!(report.contains(&format!("| {run} |")), "{report}");
        assert!(out.join(run).join("summary.json").is_file(), "{run}");
    }
    assert!(out.join("formation-delays.png").is_file());
}
