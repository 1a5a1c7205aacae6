//! The Chapter 3 part of a results directory: `mu_psi.csv`, the Table 3.1 metrics, the
//! triggering-instants and `mu`/`psi` figures. Called by [`crate::results`] for min-max runs.

use std::path::Path;

use msgs::agent_to_coordinator::StepReport;
use scenario::{MinMaxSpec, Scenario};
use serde_json::Value;

use crate::collect::Collected;
use crate::figures::{self, Series};
use crate::metrics::TrajectoryRecord;
use crate::metrics_ch3::{self, CostWeights, MuPsi};
use crate::results::{graph, write, ResultsError};

/// What the Chapter 3 part adds to `summary.json`.
#[derive(Debug)]
pub struct Ch3Summary {
    /// Entries for `metrics`.
    pub metrics: Value,
    /// Rows from tick 1 on with `|x_1| > position_max`.
    pub position_violations: usize,
}

/// `T_sim`: the ticks the plant ran times the sampling period.
pub fn sim_time_s(scenario: &Scenario, collected: &Collected) -> f64 {
    let ticks = collected
        .plant_end
        .as_ref()
        .map_or(collected.records.len() as u64, |e| e.ticks);
    ticks as f64 * scenario.sampling_period_s
}

pub fn write_all(
    dir: &Path,
    scenario: &Scenario,
    spec: &MinMaxSpec,
    rows: &[TrajectoryRecord],
    steps: &[StepReport],
    collected: &Collected,
) -> Result<Ch3Summary, ResultsError> {
    let weights = CostWeights {
        state_q: spec.state_weight_q.clone(),
        coupling_q: spec.coupling_weight_q.clone(),
        input_r: spec.input_weight_r.clone(),
    };
    let series = metrics_ch3::mu_psi_series(rows, &graph(scenario), &weights);
    write(dir, "mu_psi.csv", &metrics_ch3::mu_psi_csv(&series))?;
    let broadcasts = collected
        .agents
        .values()
        .map(|end| end.totals.trajectories_sent)
        .sum();
    let sim_time_s = sim_time_s(scenario, collected);
    draw_figures(dir, scenario, steps, &series, sim_time_s);
    Ok(Ch3Summary {
        metrics: metrics_ch3::metrics_json(&series, steps, sim_time_s, broadcasts),
        position_violations: metrics_ch3::position_violations(rows, spec.position_max),
    })
}

/// `(time, mu)` and `(time, psi)` series of one run, labelled.
pub fn mu_psi_lines(label: &str, series: &[MuPsi]) -> (Series, Series) {
    let line = |pick: fn(&MuPsi) -> f64| Series {
        label: label.to_string(),
        points: series.iter().map(|p| (p.time_s, pick(p))).collect(),
    };
    (line(|p| p.mu), line(|p| p.psi))
}

/// Figures are a convenience: a failure is logged, never fatal to the results.
fn draw_figures(
    dir: &Path,
    scenario: &Scenario,
    steps: &[StepReport],
    series: &[MuPsi],
    end_s: f64,
) {
    let figures_dir = dir.join("figures");
    let name = &scenario.name;
    let (mu, psi) = mu_psi_lines(name, series);
    let results = [
        figures::plot_triggers(
            &figures_dir.join("triggers.png"),
            &format!("{name}: triggering instants"),
            &metrics_ch3::trigger_ticks(steps),
            scenario.sampling_period_s,
            end_s,
        ),
        figures::plot_stacked_series(
            &figures_dir.join("mu_psi.png"),
            &format!("{name}: mu(t) and psi(t)"),
            &[("mu", vec![mu]), ("psi", vec![psi])],
        ),
    ];
    for error in results.into_iter().filter_map(Result::err) {
        tracing::warn!(%error, "figure not drawn");
    }
}
