//! The run's `summary.json` as `fleet` sees it: read back after the run, removed when it is an
//! earlier run's, and written by `fleet` itself when the coordinator wrote none.

use std::path::Path;

/// `summary.json` lists every agent: a few hundred bytes each.
const SUMMARY_MAX_BYTES: u64 = 64 << 20;

/// The run's `summary.json`, if this run wrote one. Read back only if it is a regular file
/// (not a device behind its name).
pub fn read(out: &Path) -> Option<serde_json::Value> {
    scenario::read_text(&out.join("summary.json"), SUMMARY_MAX_BYTES)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
}

/// What `fleet` knows of a run whose coordinator wrote no summary (it died, or could not
/// write): how far it got and why it ended. Everything else the coordinator collected is in
/// `trajectories.csv` up to its last flush.
pub fn write_fallback(out: &Path, scenario: &scenario::Scenario, ticks: u64, reason: &str) {
    let summary = results::summary(
        scenario,
        serde_json::json!({
        "ticks": ticks,
        "completed": false,
        "end_reason": reason,
        "written_by": "fleet: the coordinator wrote no summary; trajectories.csv holds the \
                       ticks up to its last flush",
        }),
    );
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n";
    if let Err(error) = std::fs::write(out.join("summary.json"), text) {
        errln!("warning: writing summary.json: {error}");
    }
}
