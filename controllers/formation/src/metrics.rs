//! The formation error over a run, its metrics, `formation.csv` and `figures/formation_error.png`.
//!
//! Formation error at tick `t`: the root mean square over the graph's links `j -> i` of
//! `|p_i(t) - p_j(t) - (c_i - c_j)|`, on the plant's true positions. Velocity error: the root
//! mean square over the vessels of `|v_i(t) - v_ref|`.

use std::collections::BTreeMap;
use std::path::Path;

use kind::{KindError, RunView};
use serde_json::{json, Map, Value};

use crate::params::FormationParams;

/// The relative level `e(t) / e(0)` at which the summary reports the settling tick.
pub const SETTLING_LEVEL: f64 = 1e-2;

/// One tick's errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationSample {
    pub tick: u64,
    pub time_s: f64,
    /// Metres.
    pub formation_error: f64,
    /// Metres per second.
    pub velocity_error: f64,
}

/// Every logged tick's errors, ticks ascending; a tick without every vessel's state is left out.
pub fn samples(params: &FormationParams, run: &RunView<'_>) -> Vec<FormationSample> {
    let axes = run.fleet.input_dim;
    let mut by_tick: BTreeMap<u64, (f64, BTreeMap<u16, &[f64]>)> = BTreeMap::new();
    for row in run.trajectories {
        let entry = by_tick
            .entry(row.tick)
            .or_insert((row.time_s, BTreeMap::new()));
        entry.1.insert(row.vessel, &row.state);
    }
    let offset = |id: u16| params.offset_of(id).unwrap_or(&[]);
    by_tick
        .into_iter()
        .filter(|(_, (_, states))| states.len() == run.fleet.vessels.len())
        .map(|(tick, (time_s, states))| {
            let mut squares = 0.0;
            for link in &run.fleet.links {
                let (Some(to), Some(from)) = (states.get(&link.to), states.get(&link.from)) else {
                    continue;
                };
                let (c_to, c_from) = (offset(link.to), offset(link.from));
                squares += (0..axes)
                    .map(|a| {
                        let e = to[a]
                            - from[a]
                            - (c_to.get(a).unwrap_or(&0.0) - c_from.get(a).unwrap_or(&0.0));
                        e * e
                    })
                    .sum::<f64>();
            }
            let links = run.fleet.links.len().max(1) as f64;
            let velocity_squares: f64 = states
                .values()
                .map(|x| {
                    (0..axes)
                        .map(|a| (x[axes + a] - params.reference_velocity[a]).powi(2))
                        .sum::<f64>()
                })
                .sum();
            FormationSample {
                tick,
                time_s,
                formation_error: (squares / links).sqrt(),
                velocity_error: (velocity_squares / states.len() as f64).sqrt(),
            }
        })
        .collect()
}

/// The metrics of `summary.json`.
pub fn metrics(params: &FormationParams, run: &RunView<'_>) -> Map<String, Value> {
    let series = samples(params, run);
    let initial = series.first().map_or(0.0, |s| s.formation_error);
    let last = series.last();
    let final_error = last.map_or(0.0, |s| s.formation_error);
    // The first tick from which the error stays below the level.
    let settling = series
        .iter()
        .rposition(|s| s.formation_error > SETTLING_LEVEL * initial)
        .map_or(series.first(), |i| series.get(i + 1))
        .map(|s| s.tick);
    let ratio = if initial > 0.0 {
        final_error / initial
    } else {
        0.0
    };
    [
        ("formation_error_initial_m", json!(initial)),
        ("formation_error_final_m", json!(final_error)),
        ("formation_error_ratio_final", json!(ratio)),
        ("formation_settling_tick", json!(settling)),
        (
            "velocity_error_final_m_s",
            json!(last.map_or(0.0, |s| s.velocity_error)),
        ),
    ]
    .into_iter()
    .map(|(key, value)| (key.to_string(), value))
    .collect()
}

/// `formation.csv` and the formation error figure.
pub fn write_results(
    params: &FormationParams,
    run: &RunView<'_>,
    dir: &Path,
) -> Result<(), KindError> {
    let series = samples(params, run);
    let rows = series
        .iter()
        .map(|s| (s.tick, s.time_s, s.formation_error, s.velocity_error));
    let header = ["tick", "time_s", "formation_error_m", "velocity_error_m_s"];
    kind::write_csv(&dir.join("formation.csv"), &header, rows)?;
    let figure = dir.join("figures").join("formation_error.png");
    let line = |label: &str, value: fn(&FormationSample) -> f64| figures::Series {
        label: label.to_string(),
        points: series.iter().map(|s| (s.time_s, value(s))).collect(),
    };
    let drawn = figures::plot_series_log(
        &figure,
        &format!("{}: formation error e(t) and velocity error", run.name),
        "time [s]",
        "error [m], [m/s]",
        &[
            line("formation error [m]", |s| s.formation_error),
            line("velocity error [m/s]", |s| s.velocity_error),
        ],
    );
    if let Err(error) = drawn {
        tracing::warn!(%error, "figure not drawn");
    }
    Ok(())
}
