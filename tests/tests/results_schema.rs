//! The results folder is what docs/RESULTS.md says: `summary.json`'s top level is the documented
//! one (no key missing, none undocumented), `trajectories.csv` is named after the model, and the
//! documented Python example (`docs/results_example.py`, standard library only) loads a real run
//! and prints what the files hold. Cost: one Chapter 5 fleet of 150 ticks (about 2 s once the
//! binaries are built) and one `python3`.

use std::collections::BTreeSet;
use std::process::Command;

use fleet_tests::{assert_no_leftovers, csv, run_completed, unique_prefix, workspace, Scratch};

/// The keys of the table under `### \`summary.json\`` in docs/RESULTS.md, and whether the
/// table says a key is always there (`always`) or only sometimes.
fn documented_summary_keys() -> Vec<(String, bool)> {
    let text = std::fs::read_to_string(workspace().join("docs/RESULTS.md")).expect("RESULTS.md");
    let section = text
        .split("### `summary.json`")
        .nth(1)
        .expect("a summary.json section");
    let section = section.split("\n#").next().unwrap_or_default();
    section
        .lines()
        .filter_map(|line| {
            let mut cells = line.split('|').map(str::trim).skip(1);
            let key = cells.next()?.strip_prefix('`')?.strip_suffix('`')?;
            let when = cells.next()?;
            Some((key.to_string(), when == "always"))
        })
        .collect()
}

#[test]
fn a_run_writes_the_documented_schema_and_the_python_example_reads_it() {
    let prefix = unique_prefix("schema");
    let scratch = Scratch::new("schema");
    let (summary, out) = run_completed("ch5-test1-ca", &prefix, &scratch);
    assert_no_leftovers(&prefix);

    assert_eq!(summary["schema_version"], 1);
    let documented = documented_summary_keys();
    assert!(documented.len() >= 15, "{documented:?}");
    let written: BTreeSet<&str> = summary
        .as_object()
        .expect("an object")
        .keys()
        .map(String::as_str)
        .collect();
    let known: BTreeSet<&str> = documented.iter().map(|(k, _)| k.as_str()).collect();
    let undocumented: Vec<_> = written.difference(&known).collect();
    assert!(
        undocumented.is_empty(),
        "not in RESULTS.md: {undocumented:?}"
    );
    for (key, always) in &documented {
        assert!(!always || written.contains(key.as_str()), "{key} missing");
    }

    // The plant log's columns are the model's, in the summary's order.
    let model = &summary["model"];
    let names = |part: &str| -> Vec<String> {
        let list = model[part].as_array().expect("a list");
        list.iter()
            .map(|q| q["name"].as_str().expect("a name").to_string())
            .collect()
    };
    let mut expected = vec!["tick".to_string(), "time_s".into(), "vessel".into()];
    for part in ["states", "inputs", "disturbances"] {
        expected.extend(names(part));
    }
    let text = std::fs::read_to_string(out.join("trajectories.csv")).expect("trajectories");
    assert_eq!(text.lines().next(), Some(expected.join(",").as_str()));
    assert_eq!(names("states")[..3], ["x", "y", "psi"]);
    assert_eq!(model["states"][2]["unit"], "rad");

    let example = workspace().join("docs/results_example.py");
    let output = Command::new("python3")
        .arg(&example)
        .arg(&out)
        .output()
        .expect("python3 runs");
    let printed = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{printed}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        printed.contains("150 ticks, completed True, model auv_3dof, controller dlmpc"),
        "{printed}"
    );
    // Each vessel's final x as the example printed it, against the file's last row.
    let rows = csv(&out.join("trajectories.csv"));
    for vessel in ["1", "2", "3"] {
        let last = rows
            .iter()
            .rev()
            .find(|r| r["vessel"] == vessel)
            .expect("a row");
        let x: f64 = last["x"].parse().expect("x");
        let line = printed
            .lines()
            .find(|l| l.starts_with(&format!("vessel {vessel} final: x = ")))
            .unwrap_or_else(|| panic!("vessel {vessel} in {printed}"));
        let shown: f64 = line["vessel 1 final: x = ".len()..]
            .split(' ')
            .next()
            .and_then(|v| v.parse().ok())
            .expect("a number");
        assert!(
            (shown - x).abs() <= 1e-5 * x.abs().max(1.0),
            "{line} vs {x}"
        );
    }
    let metrics = summary["controller"]["metrics"]
        .as_object()
        .expect("metrics");
    let numeric = metrics.values().filter(|v| v.is_number()).count();
    assert_eq!(printed.matches("\nmetric ").count(), numeric, "{printed}");
    assert!(printed.contains("solve time median "), "{printed}");
}
