//! What a min-max run adds to its results: `mu_psi.csv`, the Table 3.1 metrics, the position
//! constraint's violations, the triggering-instants and `mu`/`psi` figures.

use std::path::Path;

use figures::Series;
use kind::{FieldError, KindError, RunView};
use serde_json::{Map, Value};

use crate::metrics::{self, CostWeights, MuPsi};
use crate::params::MinMaxSection;

/// `mu(t)`, `psi(t)` and the input term of the run.
fn series(section: &MinMaxSection, run: &RunView<'_>) -> Result<Vec<MuPsi>, FieldError> {
    let fleet = run.fleet;
    let weights = section.weights(fleet.state_dim, fleet.input_dim)?;
    let weights = CostWeights {
        state_q: weights.state_q,
        coupling_q: weights.coupling_q,
        input_r: weights.input_r,
    };
    Ok(metrics::mu_psi_series(run.trajectories, fleet, &weights))
}

/// `T_sim`: the ticks the plant ran times the sampling period.
fn sim_time_s(run: &RunView<'_>) -> f64 {
    run.ticks as f64 * run.fleet.sampling_period_s
}

/// The entries of `summary.json`'s `metrics` (none if the section's matrices do not fit the
/// fleet, which validation excludes).
pub fn metrics(section: &MinMaxSection, run: &RunView<'_>) -> Map<String, Value> {
    let Ok(series) = series(section, run) else {
        return Map::new();
    };
    match metrics::metrics_json(&series, run.steps, sim_time_s(run), run.trajectories_sent) {
        Value::Object(map) => map,
        _ => Map::new(),
    }
}

/// Rows from tick 1 on with `|x_1| > position_max`.
pub fn state_violations(section: &MinMaxSection, run: &RunView<'_>) -> usize {
    metrics::position_violations(run.trajectories, section.position_max)
}

/// `mu_psi.csv`, and the figures (a figure that cannot be drawn is logged).
pub fn write(section: &MinMaxSection, run: &RunView<'_>, dir: &Path) -> Result<(), KindError> {
    let series = series(section, run).unwrap_or_default();
    let path = dir.join("mu_psi.csv");
    kind::write_csv(
        &path,
        &metrics::MU_PSI_HEADER,
        metrics::mu_psi_rows(&series),
    )?;
    draw_figures(run, &dir.join("figures"), &series);
    Ok(())
}

/// `(time, mu)` and `(time, psi)` series of one run, labelled.
pub fn mu_psi_lines(label: &str, series: &[MuPsi]) -> (Series, Series) {
    let line = |pick: fn(&MuPsi) -> f64| Series {
        label: label.to_string(),
        points: series.iter().map(|p| (p.time_s, pick(p))).collect(),
    };
    (line(|p| p.mu), line(|p| p.psi))
}

fn draw_figures(run: &RunView<'_>, figures_dir: &Path, series: &[MuPsi]) {
    let name = run.name;
    let (mu, psi) = mu_psi_lines(name, series);
    let results = [
        figures::plot_triggers(
            &figures_dir.join("triggers.png"),
            &format!("{name}: triggering instants"),
            &metrics::trigger_ticks(run.steps),
            run.fleet.sampling_period_s,
            sim_time_s(run),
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
