//! Every `fleet reproduce` run gives the results it gave when they were pinned: the digest of its
//! `trajectories.csv` and of `summary.json`'s `metrics` (what the REPORT numbers are read from)
//! must match `tests/golden/reproduce.json`, which was written by the release build before the
//! controller kinds moved into their own crates. Lockstep runs are byte-identical for one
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

fn hex_digest(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect()
}

/// What is pinned of one completed run: its `trajectories.csv` digest and its metrics.
fn measure(name: &str, summary: &Value, out: &Path) -> Value {
    let trajectories = std::fs::read(out.join("trajectories.csv"))
        .unwrap_or_else(|e| panic!("{name}: trajectories.csv: {e}"));
    json!({
        "trajectories_sha256": hex_digest(&trajectories),
        "metrics": summary["metrics"],
    })
}

/// Every difference between the pinned and the measured runs, one line each.
fn differences(pinned: &Value, measured: &Value) -> Vec<String> {
    let mut lines = Vec::new();
    for name in REPRODUCED {
        let (old, new) = (&pinned[name], &measured[name]);
        if old["trajectories_sha256"] != new["trajectories_sha256"] {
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
