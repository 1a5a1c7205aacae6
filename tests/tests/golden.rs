//! Every `fleet reproduce` run gives the results it gave when they were pinned: the digest of the
//! numbers in its `trajectories.csv` and `summary.json`'s metrics (the generic `metrics` and the
//! kind's `controller.metrics`, what the REPORT numbers are read from) must match
//! `tests/golden/reproduce.json`. The digest is of the values (each field's `f64` bits, or its
//! text where it is not a number), not of the bytes: a change of the file's header or number
//! format leaves it as it was, a change of any value does not. Lockstep runs are byte-identical for one
//! scenario and seed (docs/ARCHITECTURE.md, Determinism), so any difference is a change of
//! behaviour, never noise.
//!
//! Cost: the 23 reproduce fleets one after another, about 40 s of wall time on two cores once the
//! binaries are built. `DMPC_GOLDEN_WRITE=1` rewrites the file instead of comparing: a
//! deliberate change of results shows in that file's diff, which its commit must explain.

use std::collections::BTreeSet;
use std::path::Path;

use fleet_tests::{assert_no_leftovers, run_completed, unique_prefix, workspace, Scratch};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

/// The scenarios `fleet reproduce ch4`, `table-3.1`, `table-5.1` and `fig-6` run.
const REPRODUCED: [&str; 23] = [
    "ch3-p-dmpc",
    "ch3-st-dmpc",
    "ch3-st-dmpc-d",
    "ch3-p-dempc",
    "ch3-st-dempc",
    "ch4-ex1-proposed",
    "ch4-ex1-predesigned",
    "ch4-ex1-bounded",
    "ch4-ex2-proposed",
    "ch4-ex2-predesigned",
    "ch5-test1-no-ca",
    "ch5-test1-ca",
    "ch5-test1-ca-dist",
    "ch5-peer-test1-no-ca",
    "ch5-peer-test1-ca",
    "ch5-test2-dlmpc-eso",
    "ch5-test2-dlmpc-noeso",
    "ch5-test2-aux-eso",
    "ch5-test2-aux-noeso",
    "ch6-platoon",
    "ch6-platoon-nominal",
    "ch6-platoon-nominal-measured",
    "ch6-platoon-20",
];

/// The digest of a CSV's values below its header line: each field's `f64` bits where it parses
/// as a number (`0.001` and `1e-3` alike), else its text; rows and fields kept apart.
fn values_digest(csv: &str) -> String {
    let mut hasher = Sha256::new();
    for line in csv.lines().skip(1) {
        for field in line.split(',') {
            match field.parse::<f64>() {
                Ok(value) => hasher.update([&[0u8][..], &value.to_bits().to_le_bytes()].concat()),
                Err(_) => hasher.update([&[1u8][..], field.as_bytes(), &[0u8]].concat()),
            }
        }
        hasher.update([2u8]);
    }
    hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect()
}

/// The generic metrics and the kind's in one object (they share no key).
fn all_metrics(summary: &Value) -> Value {
    let mut all = summary["metrics"].as_object().cloned().unwrap_or_default();
    if let Some(kind) = summary["controller"]["metrics"].as_object() {
        all.extend(kind.clone());
    }
    Value::Object(all)
}

/// What is pinned of one completed run: its trajectories' digest and its metrics.
fn measure(name: &str, summary: &Value, out: &Path) -> Value {
    let trajectories = std::fs::read_to_string(out.join("trajectories.csv"))
        .unwrap_or_else(|e| panic!("{name}: trajectories.csv: {e}"));
    json!({
        "trajectory_values_sha256": values_digest(&trajectories),
        "metrics": all_metrics(summary),
    })
}

/// Every difference between the pinned and the measured runs, one line each.
fn differences(pinned: &Value, measured: &Value) -> Vec<String> {
    let mut lines = Vec::new();
    for name in REPRODUCED {
        let (old, new) = (&pinned[name], &measured[name]);
        if old["trajectory_values_sha256"] != new["trajectory_values_sha256"] {
            lines.push(format!("{name}: trajectories.csv differs"));
        }
        let keys = |run: &Value| -> BTreeSet<String> {
            run["metrics"]
                .as_object()
                .map(|m| m.keys().cloned().collect())
                .unwrap_or_default()
        };
        for key in keys(old).union(&keys(new)) {
            let (was, is) = (&old["metrics"][key], &new["metrics"][key]);
            if was != is {
                lines.push(format!("{name}: metrics.{key} was {was}, is {is}"));
            }
        }
    }
    lines
}

#[test]
fn reproduce_runs_match_their_pinned_digests() {
    let prefix = unique_prefix("golden");
    let scratch = Scratch::new("golden");
    let mut measured = serde_json::Map::new();
    for name in REPRODUCED {
        let (summary, out) = run_completed(name, &prefix, &scratch);
        measured.insert(name.to_string(), measure(name, &summary, &out));
    }
    assert_no_leftovers(&prefix);
    // Through the same text as the pinned file, so both sides are parsed alike.
    let measured: Value = serde_json::from_str(&Value::Object(measured).to_string())
        .expect("measured results are JSON");

    let file = workspace().join("tests/golden/reproduce.json");
    if std::env::var_os("DMPC_GOLDEN_WRITE").is_some() {
        let text = serde_json::to_string_pretty(&measured).expect("json") + "\n";
        std::fs::write(&file, text).expect("golden file written");
        return;
    }
    let text = std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{}: {e} (DMPC_GOLDEN_WRITE=1 writes it)", file.display()));
    let pinned: Value = serde_json::from_str(&text).expect("the golden file is JSON");
    let differing = differences(&pinned, &measured);
    if !differing.is_empty() {
        // The panic keeps the scratch folder with every run's results.
        panic!(
            "results differ from tests/golden/reproduce.json:\n{}",
            differing.join("\n")
        );
    }
}
