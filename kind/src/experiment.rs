//! A kind's `fleet reproduce` experiments: scenarios run one after another as fleets of real
//! processes, then a report over their results.

use std::path::Path;

use serde_json::Value;

use crate::registry::KindError;

/// One completed run of an experiment.
#[derive(Debug, Clone, Copy)]
pub struct ExperimentRun<'a> {
    /// The scenario file's stem (`formation-4`).
    pub scenario: &'a str,
    /// Its `summary.json`.
    pub summary: &'a Value,
    /// Its results folder.
    pub dir: &'a Path,
}

/// The absolute path of `scenarios/<name>.toml` at the top of the workspace, for a kind crate
/// in `controllers/<kind>/` (expanded in the caller, so fixed at the caller's build).
#[macro_export]
macro_rules! workspace_scenario {
    ($name:literal) => {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/",
            $name,
            ".toml"
        )
    };
}

/// `fleet reproduce <name>`: `fleet` runs `scenarios` in order into `out/<stem>`, then calls
/// `report`, which may draw figures into `out` and returns the text of `out/REPORT.md`.
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    pub name: &'static str,
    /// One line for `fleet reproduce`'s list.
    pub about: &'static str,
    /// Absolute paths (the kind's crate folder, `concat!(env!("CARGO_MANIFEST_DIR"), ...)`, or
    /// [`workspace_scenario!`]), so that the experiment runs from any working directory of the
    /// checkout's build.
    pub scenarios: &'static [&'static str],
    pub report: fn(&[ExperimentRun<'_>], &Path) -> Result<String, KindError>,
    /// Whether a run's `summary.json` counts as a result; `fleet reproduce` fails when one does
    /// not ([`completed`] for most experiments).
    pub accepts: fn(&Value) -> bool,
}

/// A fleet of any size a kind generates for the benches (`fleet bench scale`): the same
/// scenario at every size, its graph and initial states drawn from a seed.
#[derive(Debug, Clone, Copy)]
pub struct ScaledFleet {
    /// What `--fleet` names it by.
    pub name: &'static str,
    /// One line for `fleet bench scale`'s help and report.
    pub about: &'static str,
    /// The scenario file's text for `vessels` vessels and `ticks` ticks, from `seed`; the same
    /// arguments give the same text.
    pub scenario: fn(vessels: usize, ticks: u64, seed: u64) -> String,
}

/// A run that completed every tick.
pub fn completed(summary: &Value) -> bool {
    summary["completed"] == true
}

/// `(x, y)` pairs from columns `x` and `y` (0-based) of a results CSV with one header line
/// (`mu_psi.csv`, `formation.csv`); rows that do not parse are skipped.
pub fn read_columns(path: &Path, x: usize, y: usize) -> Result<Vec<(f64, f64)>, KindError> {
    let text = std::fs::read_to_string(path).map_err(|e| KindError::io(path, e))?;
    Ok(text
        .lines()
        .skip(1)
        .filter_map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            Some((fields.get(x)?.parse().ok()?, fields.get(y)?.parse().ok()?))
        })
        .collect())
}
