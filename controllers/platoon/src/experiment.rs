//! `fleet reproduce fig-6`: the Chapter 6 platoon (robust and baseline) and the 20-vessel
//! platoon, their Figures 6.2-6.4, and a report that puts our numbers beside what the thesis
//! states. Section 6.5 prints parameters but no result numbers, so the "thesis" column quotes
//! its statements and the numbers it does print (the tightened input bounds).

use std::fmt::Write as _;
use std::path::Path;

use kind::run::solve_time_stats;
use kind::{Experiment, ExperimentRun, KindError};
use serde_json::Value;

/// The experiment, for [`crate::TubePlatoonKind`]'s `experiments`.
pub const FIG_6_EXPERIMENT: Experiment = Experiment {
    name: "fig-6",
    about: "thesis Section 6.5: the tube platoon and its nominal baselines (Figures 6.2-6.4), and 20 vessels",
    scenarios: &[
        kind::workspace_scenario!("ch6-platoon"),
        kind::workspace_scenario!("ch6-platoon-nominal"),
        kind::workspace_scenario!("ch6-platoon-nominal-measured"),
        kind::workspace_scenario!("ch6-platoon-20"),
    ],
    report,
    accepts: kind::experiment::completed,
};

/// Tightened nominal bounds of Section 6.5, ASV 0..6.
const THESIS_TIGHTENED_N: [f64; 7] = [20.67, 22.16, 21.32, 22.93, 26.24, 26.02, 21.38];
const ACTUATOR_BOUND_N: f64 = 40.0;

struct Outcome<'a> {
    name: &'a str,
    summary: &'a Value,
    /// Solve time of every computed step of every agent, microseconds.
    solve_times_us: Vec<u64>,
}

fn report(runs: &[ExperimentRun<'_>], _out: &Path) -> Result<String, KindError> {
    let outcomes = runs
        .iter()
        .map(|run| {
            Ok(Outcome {
                name: run.scenario,
                summary: run.summary,
                solve_times_us: read_solve_times(&run.dir.join("agents.csv"))?,
            })
        })
        .collect::<Result<Vec<_>, KindError>>()?;
    let per_vessel = match runs.first() {
        Some(run) => read_per_vessel(&run.dir.join("tube.csv"))?,
        None => Vec::new(),
    };
    Ok(table(&outcomes, &per_vessel))
}

/// A results CSV's header and rows.
fn csv_rows(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>), KindError> {
    let text = std::fs::read_to_string(path).map_err(|e| KindError::io(path, e))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    Ok((header, rows))
}

fn column(path: &Path, header: &[String], name: &str) -> Result<usize, KindError> {
    header.iter().position(|h| h == name).ok_or_else(|| {
        let missing =
            std::io::Error::new(std::io::ErrorKind::InvalidData, format!("no column {name}"));
        KindError::io(path, missing)
    })
}

fn read_solve_times(path: &Path) -> Result<Vec<u64>, KindError> {
    let (header, rows) = csv_rows(path)?;
    let (triggered, time) = (
        column(path, &header, "triggered")?,
        column(path, &header, "solve_time_us")?,
    );
    Ok(rows
        .iter()
        .filter(|r| r.get(triggered).is_some_and(|t| t == "true"))
        .filter_map(|r| r.get(time)?.parse().ok())
        .collect())
}

/// Per vessel of the robust 7-vessel run: largest ancillary input, largest applied input,
/// largest position and velocity tube errors (rows that do not parse are skipped).
fn read_per_vessel(path: &Path) -> Result<Vec<[f64; 4]>, KindError> {
    let (header, rows) = csv_rows(path)?;
    let names = [
        "max_abs_ancillary",
        "max_abs_u",
        "max_abs_e_x",
        "max_abs_e_v",
    ];
    let columns = names
        .iter()
        .map(|n| column(path, &header, n))
        .collect::<Result<Vec<_>, KindError>>()?;
    let vessel = column(path, &header, "vessel")?;
    let mut out: Vec<[f64; 4]> = Vec::new();
    for row in &rows {
        let Some(id) = row.get(vessel).and_then(|v| v.parse::<usize>().ok()) else {
            continue;
        };
        if id == 0 {
            continue;
        }
        if out.len() < id {
            out.resize(id, [0.0; 4]);
        }
        for (k, &c) in columns.iter().enumerate() {
            if let Some(value) = row.get(c).and_then(|v| v.parse::<f64>().ok()) {
                out[id - 1][k] = out[id - 1][k].max(value);
            }
        }
    }
    Ok(out)
}

/// Four decimals, or scientific notation for what would print as 0.0000.
fn number(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 {
        format!("{x:.2e}")
    } else {
        format!("{x:.4}")
    }
}

fn metric(summary: &Value, name: &str) -> f64 {
    summary["controller"]["metrics"][name]
        .as_f64()
        .unwrap_or(f64::NAN)
}

fn table(outcomes: &[Outcome<'_>], per_vessel: &[[f64; 4]]) -> String {
    let mut md = String::from(
        "# Chapter 6 reproduced: tube-based DMPC platooning of heterogeneous surface vessels\n\n",
    );
    md.push_str(
        "Each column is a fleet of separate processes (`fleet run`): one agent per vessel solving \
         problem (6.11) by SCP with Clarabel, the plant integrating (6.2) with RK4 at 0.01 s and \
         evaluating the ancillary law (6.12)-(6.13) at every RK4 stage. Section 6.5 prints no \
         result numbers; the last column quotes what it states.\n\n",
    );
    md.push_str("| metric | ");
    md.push_str(
        &outcomes
            .iter()
            .map(|o| o.name)
            .collect::<Vec<_>>()
            .join(" | "),
    );
    md.push_str(" | thesis (Section 6.5) |\n|---|");
    md.push_str(&"---|".repeat(outcomes.len() + 1));
    md.push('\n');
    let rows: [(&str, &str, &str); 8] = [
        (
            "max_abs_input_n",
            "largest applied `abs(u)` [N]",
            "`abs(u_i) <= 40 N` always satisfied (Fig. 6.4)",
        ),
        (
            "max_ancillary_input_n",
            "largest ancillary `abs(u - u_bar)` [N]",
            "not stated; the tightening implies up to 40 - 20.67 = 19.33 N",
        ),
        (
            "min_spacing_margin_m",
            "smallest `x_{i-1} - x_i - d_safe` [m]",
            "`>= 0` (Theorem 6.1, 2)",
        ),
        (
            "max_tube_error_x",
            "largest `abs(x - x_bar)` [m]",
            "\"stays within a small bounded set\" (Fig. 6.3)",
        ),
        (
            "max_tube_error_v",
            "largest `abs(mu - mu_bar)` [m/s]",
            "\"stays within a small bounded set\" (Fig. 6.3)",
        ),
        (
            "final_nominal_error",
            "largest `norm(z_bar_i)` at the end",
            "\"approximately converges to zero\" (Fig. 6.3); terminal level 0.2",
        ),
        (
            "max_tracking_error_x",
            "largest `abs(x_i - x_des_i)` of the vessels [m]",
            "\"good platooning control performance\" (Fig. 6.2)",
        ),
        (
            "tube_position_bound_m",
            "`e^x_max` assumed in `d_hat_safe` [m]",
            "not printed (note 10); ours",
        ),
    ];
    for (key, label, thesis) in rows {
        let values: Vec<String> = outcomes
            .iter()
            .map(|o| number(metric(o.summary, key)))
            .collect();
        let _ = writeln!(md, "| {label} | {} | {thesis} |", values.join(" | "));
    }
    let fallbacks: Vec<String> = outcomes
        .iter()
        .map(|o| o.summary["events"]["fallbacks"].to_string())
        .collect();
    let _ = writeln!(
        md,
        "| fallbacks to candidate (6.16) | {} | not stated |",
        fallbacks.join(" | ")
    );
    let times: Vec<String> = outcomes
        .iter()
        .map(|o| {
            let s = solve_time_stats(&o.solve_times_us);
            format!(
                "{} / {} µs ({} steps)",
                s.median,
                s.p99,
                o.solve_times_us.len()
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "| solve time per step, median / p99 | {} | not stated |",
        times.join(" | ")
    );
    md.push_str(
        "\nSolve times are wall-clock per agent step (SCP iterations and rollouts included), all \
                 agents pooled, on the machine that ran this report; they vary between runs.\n\n",
    );
    md.push_str(
        "## Per vessel (ch6-platoon): the tightening against what the ancillary law used\n\n",
    );
    md.push_str("| ASV | tightened bound (thesis) [N] | implied room for `K_i e` [N] | largest ancillary input [N] | largest applied input [N] | largest tube error x [m] / v [m/s] |\n|---|---|---|---|---|---|\n");
    for (i, v) in per_vessel.iter().enumerate() {
        let bound = THESIS_TIGHTENED_N.get(i).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            md,
            "| {i} | {bound:.2} | {:.2} | {:.3} | {:.3} | {:.4} / {:.4} |",
            ACTUATOR_BOUND_N - bound,
            v[0],
            v[1],
            v[2],
            v[3]
        );
    }
    md.push_str("\n## Figures (thesis Figures 6.2-6.4)\n\n");
    for o in outcomes {
        let _ = writeln!(
            md,
            "- {0}: [positions and tube (6.2)]({0}/figures/fig6_2_positions.png), \
             [errors (6.3)]({0}/figures/fig6_3_errors.png), [inputs (6.4)]({0}/figures/fig6_4_inputs.png)",
            o.name
        );
    }
    md
}
