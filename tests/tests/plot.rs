//! `fleet plot` end to end: a small Chapter 4 Example 1 fleet (five vessels, 15 ticks), its
//! figures redrawn as SVG from its results folder alone, overlaid with a copy of itself, and
//! refused for a folder that is not a run, an unknown figure and two runs without `--out`.
//! Cost: about 2 s once the binaries are built.

use std::path::Path;

use fleet_tests::{
    assert_no_leftovers, fleet, run_file_completed, scenario, unique_prefix, Scratch,
};
use serde_json::Value;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The label is a whole `<text>` element's content (plotters puts it on a line of its own).
fn has_text(svg: &str, label: &str) -> bool {
    svg.split("<text").skip(1).any(|element| {
        let content = element.split_once('>').map_or("", |(_, rest)| rest);
        content.split("</text>").next().map(str::trim) == Some(label)
    })
}

/// The axis label of the model's first state: "name [unit]" from the summary's `model` block.
fn first_state_label(summary: &Value) -> String {
    let state = &summary["model"]["states"][0];
    let name = state["name"]
        .as_str()
        .expect("the summary names the model's states");
    match state["unit"].as_str() {
        Some(unit) => format!("{name} [{unit}]"),
        None => name.to_string(),
    }
}

fn plot(prefix: &str, args: &[&std::ffi::OsStr]) -> std::process::Output {
    fleet(prefix)
        .arg("plot")
        .args(args)
        .output()
        .expect("fleet runs")
}

#[test]
fn a_finished_run_is_redrawn_as_svg_and_overlaid() {
    let prefix = unique_prefix("plot");
    let scratch = Scratch::new("plot");
    let run = scratch.path.join("run");
    let summary = run_file_completed(
        &scenario("ch4-ex1-proposed"),
        &prefix,
        &run,
        &["--set", "duration_ticks=15"],
    );

    let output = plot(
        &prefix,
        &[run.as_os_str(), "--format".as_ref(), "svg".as_ref()],
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let (states, inputs) = (
        run.join("figures/states.svg"),
        run.join("figures/inputs.svg"),
    );
    assert!(stdout.contains(&states.display().to_string()), "{stdout}");
    let states = read(&states);
    assert!(
        has_text(&states, &first_state_label(&summary)),
        "no state label"
    );
    let agents = summary["agents"].as_array().expect("agents");
    assert_eq!(agents.len(), 5);
    for agent in agents {
        let name = format!("vessel {}", agent["id"]);
        assert!(has_text(&states, &name), "{name} not in the legend");
    }
    assert!(!has_text(&states, "median"));
    let inputs = read(&inputs);
    assert_eq!(summary["metrics"]["input_bound"], 0.3);
    assert!(has_text(&inputs, "bound"), "the input bound is drawn");
    assert!(has_text(&inputs, "time [s]"));

    // The same run under another name: overlaid, one legend entry per folder.
    let copy = scratch.path.join("run-copy");
    std::fs::create_dir_all(&copy).expect("copy");
    for file in ["summary.json", "trajectories.csv"] {
        std::fs::copy(run.join(file), copy.join(file)).expect("copied");
    }
    let both = scratch.path.join("both");
    let output = plot(
        &prefix,
        &[
            run.as_os_str(),
            copy.as_os_str(),
            "--out".as_ref(),
            both.as_os_str(),
            "--only".as_ref(),
            "inputs".as_ref(),
            "--format".as_ref(),
            "svg".as_ref(),
        ],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let overlay = read(&both.join("inputs.svg"));
    assert!(has_text(&overlay, "run") && has_text(&overlay, "run-copy"));
    assert!(
        !both.join("states.svg").exists(),
        "--only inputs draws the inputs only"
    );

    // Refusals, each naming what is wrong.
    let refusals: [(Vec<&std::ffi::OsStr>, &str); 3] = [
        (
            vec![scratch.path.as_os_str()],
            "is not a run's results folder",
        ),
        (
            vec![run.as_os_str(), "--only".as_ref(), "speed".as_ref()],
            "known: states, inputs",
        ),
        (vec![run.as_os_str(), copy.as_os_str()], "--out"),
    ];
    for (args, expected) in refusals {
        let output = plot(&prefix, &args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} was accepted");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
    assert_no_leftovers(&prefix);
}
