//! `fleet reproduce formation-delays`: the square of `formation-4` without delays, with delays
//! in [1, 3] and in [1, 8] ticks, side by side: how the delay bound slows the formation down,
//! and whether the bound on the inputs still holds.

use std::fmt::Write as _;
use std::path::Path;

use kind::{Experiment, ExperimentRun, KindError};
use serde_json::Value;

/// The experiment, for [`crate::FormationKind`]'s `experiments`.
pub const DELAYS: Experiment = Experiment {
    name: "formation-delays",
    about: "formation-4 without delays, with delays in [1, 3] and in [1, 8] ticks",
    scenarios: &[
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/formation-4-no-delay.toml"
        ),
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/formation-4.toml"),
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/formation-4-long-delay.toml"
        ),
    ],
    report,
    accepts: kind::experiment::completed,
};

fn number(summary: &Value, group: &str, key: &str) -> Option<f64> {
    summary[group][key].as_f64()
}

fn cell(value: Option<f64>) -> String {
    value.map_or_else(|| "-".into(), |v| format!("{v:.3e}"))
}

/// `(time, formation error)` of one run's `formation.csv`.
fn error_series(dir: &Path) -> Result<Vec<(f64, f64)>, KindError> {
    kind::experiment::read_columns(&dir.join("formation.csv"), 1, 2)
}

fn report(runs: &[ExperimentRun<'_>], out: &Path) -> Result<String, KindError> {
    let mut text = String::from(
        "# Formation under delays\n\nFour double-integrator vehicles keep a 4 m square moving \
         east at 0.5 m/s (`controllers/formation/scenarios/formation-4*.toml`), each agent its \
         own process; only the delay bound changes.\n\n\
         | scenario | formation error at t = 0 (m) | at the end (m) | settled below 1 % at tick | \
         max \\|u\\|∞ / u_max | fallbacks |\n|---|---|---|---|---|---|\n",
    );
    let mut settling = Vec::new();
    for run in runs {
        let summary = run.summary;
        let tick = summary["controller"]["metrics"]["formation_settling_tick"].as_u64();
        settling.push(tick);
        let _ = writeln!(
            text,
            "| {} | {} | {} | {} | {} | {} |",
            run.scenario,
            cell(number(summary, "metrics", "formation_error_initial_m")),
            cell(number(summary, "metrics", "formation_error_final_m")),
            tick.map_or_else(|| "never".into(), |t| t.to_string()),
            cell(number(summary, "constraints", "max_input_ratio")),
            summary["events"]["fallbacks"].as_u64().unwrap_or(0),
        );
    }
    let rising = settling.windows(2).all(|pair| match (pair[0], pair[1]) {
        (Some(a), Some(b)) => a <= b,
        (Some(_), None) => true,
        _ => false,
    });
    let _ = writeln!(
        text,
        "\nThe settling tick {} with the delay bound.",
        if rising {
            "does not fall"
        } else {
            "does not grow monotonically"
        }
    );
    let series: Vec<figures::Series> = runs
        .iter()
        .map(|run| {
            Ok(figures::Series {
                label: run.scenario.to_string(),
                points: error_series(run.dir)?,
            })
        })
        .collect::<Result<_, KindError>>()?;
    let figure = out.join("formation-delays.png");
    match figures::plot_series_log(
        &figure,
        "formation error e(t) under delays",
        "time [s]",
        "formation error [m]",
        &series,
    ) {
        Ok(()) => text.push_str("\n![formation error under delays](formation-delays.png)\n"),
        Err(error) => tracing::warn!(%error, "figure not drawn"),
    }
    Ok(text)
}
