//! A plug-in controller kind's part of the results: its metrics, its state constraint and its
//! own files and figures, computed over the run as [`kind::RunView`] shows it.

use msgs::agent_to_coordinator::StepReport;
use scenario::Scenario;
use serde_json::{Map, Value};

use crate::collect::Collected;
use crate::metrics::TrajectoryRecord;
use crate::results_dir::{ResultsDir, WriteFailure};

/// What the kind adds to `summary.json`.
#[derive(Debug, Default)]
pub struct KindResults {
    /// Entries for `metrics`.
    pub metrics: Map<String, Value>,
    /// `constraints.state_violations`.
    pub state_violations: usize,
}

/// Writes the kind's files into `dir` and returns what it adds to the summary. What fails is
/// recorded in `dir`: a kind's files that cannot be written do not cost its metrics.
pub fn write(
    dir: &mut ResultsDir,
    scenario: &Scenario,
    collected: &Collected,
    (rows, steps): (&[TrajectoryRecord], &[StepReport]),
) -> KindResults {
    let plugged = &scenario.controller;
    let fleet = scenario.fleet();
    let mut diagnostics = collected.diagnostics.clone();
    diagnostics.sort_by_key(|d| (d.tick, d.agent));
    let run = kind::RunView {
        name: &scenario.name,
        fleet: &fleet,
        trajectories: rows,
        steps,
        diagnostics: &diagnostics,
        ticks: collected.ticks_run(),
        trajectories_sent: collected
            .agents
            .values()
            .map(|end| end.totals.trajectories_sent)
            .sum(),
        plant_stopped: collected
            .plant_end
            .as_ref()
            .filter(|end| !end.completed)
            .map(|end| end.reason.as_str()),
    };
    let failed = |source: kind::KindError| WriteFailure::Kind {
        kind: plugged.kind.name(),
        source,
    };
    let (kind, params) = (plugged.kind, &plugged.params);
    if let Err(error) = kind.write_results(params, &run, dir.path()) {
        dir.failed(failed(error));
    }
    let mut results = KindResults::default();
    match kind.metrics(params, &run) {
        Ok(metrics) => results.metrics = metrics,
        Err(error) => dir.failed(failed(error)),
    }
    match kind.state_violations(params, &run) {
        Ok(violations) => results.state_violations = violations,
        Err(error) => dir.failed(failed(error)),
    }
    results
}
