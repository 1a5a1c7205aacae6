//! A plug-in controller kind's part of the results: its metrics and its own files and figures,
//! computed over the run as [`kind::RunView`] shows it.

use std::path::Path;

use msgs::agent_to_coordinator::StepReport;
use scenario::{ControllerSpec, Scenario};
use serde_json::{Map, Value};

use crate::collect::Collected;
use crate::metrics::TrajectoryRecord;
use crate::results::ResultsError;

/// Writes the kind's files into `dir` and returns its metrics; nothing for a built-in kind.
pub fn write(
    dir: &Path,
    scenario: &Scenario,
    collected: &Collected,
    (rows, steps): (&[TrajectoryRecord], &[StepReport]),
) -> Result<Map<String, Value>, ResultsError> {
    let ControllerSpec::Plugin(plugged) = &scenario.controller else {
        return Ok(Map::new());
    };
    let fleet = scenario.fleet();
    let mut diagnostics = collected.diagnostics.clone();
    diagnostics.sort_by_key(|d| (d.tick, d.agent));
    let run = kind::RunView {
        name: &scenario.name,
        fleet: &fleet,
        trajectories: rows,
        steps,
        diagnostics: &diagnostics,
    };
    let failed = |source: kind::KindError| ResultsError::Kind {
        kind: plugged.kind.name(),
        source,
    };
    plugged
        .kind
        .write_results(&plugged.params, &run, dir)
        .map_err(failed)?;
    plugged.kind.metrics(&plugged.params, &run).map_err(failed)
}
