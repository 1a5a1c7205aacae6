//! `fleet reproduce table-5.1`: the nine Chapter 5 runs, Table 5.1 with the thesis's values
//! beside ours on the book companion's MSE formula (and on the mean over the AUVs), the
//! collision-avoidance test of Section 5.4.2 on the thesis's settings and on the companion
//! scripts' own (`ch5-peer-*`), the Lyapunov comparison of Figure 5.12, per-step solve times,
//! and links to the per-run figures (Figures 5.1-5.11).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use figures::Series;
use kind::run::solve_time_stats;
use kind::{Experiment, ExperimentRun, KindError};
use serde_json::Value;

/// The experiment, for [`crate::DlmpcKind`]'s `experiments`.
pub const TABLE_5_1_EXPERIMENT: Experiment = Experiment {
    name: "table-5.1",
    about: "thesis Section 5.4: the collision test and Table 5.1 (DLMPC and the auxiliary law, with and without the ESO)",
    scenarios: &[
        kind::workspace_scenario!("ch5-test1-no-ca"),
        kind::workspace_scenario!("ch5-test1-ca"),
        kind::workspace_scenario!("ch5-test1-ca-dist"),
        kind::workspace_scenario!("ch5-peer-test1-no-ca"),
        kind::workspace_scenario!("ch5-peer-test1-ca"),
        kind::workspace_scenario!("ch5-test2-aux-noeso"),
        kind::workspace_scenario!("ch5-test2-dlmpc-noeso"),
        kind::workspace_scenario!("ch5-test2-aux-eso"),
        kind::workspace_scenario!("ch5-test2-dlmpc-eso"),
    ],
    report,
    accepts,
};

/// A diverged run is a result; only a run that did not finish cleanly is a failure.
fn accepts(summary: &Value) -> bool {
    summary["completed"] == true || summary["controller"]["metrics"]["diverged"] == true
}

/// Thesis Table 5.1: (scenario, method, printed x, y, psi).
const TABLE_5_1: [(&str, &str, &str, &str, &str); 4] = [
    (
        "ch5-test2-aux-noeso",
        "Auxiliary Controller (without ESO)",
        "–",
        "unstable",
        "–",
    ),
    (
        "ch5-test2-dlmpc-noeso",
        "DLMPC (without ESO)",
        "NaN",
        "NaN",
        "NaN",
    ),
    (
        "ch5-test2-aux-eso",
        "Auxiliary Controller (with ESO)",
        "0.1063",
        "0.1235",
        "1.2374",
    ),
    (
        "ch5-test2-dlmpc-eso",
        "DLMPC (with ESO)",
        "0.0611",
        "0.0551",
        "0.3650",
    ),
];

/// Section 5.4.2: (scenario, what the thesis or the companion code shows).
const TEST_1: [(&str, &str); 5] = [
    (
        "ch5-test1-no-ca",
        "thesis: AUV2 and AUV3 collide during [0.6 s, 0.7 s] (Fig. 5.1)",
    ),
    (
        "ch5-test1-ca",
        "thesis: collision avoided during the whole run (Fig. 5.3)",
    ),
    (
        "ch5-test1-ca-dist",
        "thesis: collision avoided during the whole run, with disturbances (Fig. 5.5)",
    ),
    (
        "ch5-peer-test1-no-ca",
        "companion I_1.m (its own settings): closer than 2R = 0.6 m",
    ),
    (
        "ch5-peer-test1-ca",
        "companion I_2.m (its own settings): never closer than 2R = 0.6 m",
    ),
];

struct Outcome {
    name: String,
    summary: Value,
    lyapunov: Vec<(f64, f64)>,
    solve_times_us: Vec<u64>,
}

fn report(runs: &[ExperimentRun<'_>], out: &Path) -> Result<String, KindError> {
    let mut outcomes = BTreeMap::new();
    let names = TEST_1
        .iter()
        .map(|t| t.0)
        .chain(TABLE_5_1.iter().map(|t| t.0));
    for name in names {
        let Some(run) = runs.iter().find(|r| r.scenario == name) else {
            continue;
        };
        let outcome = Outcome {
            name: name.to_string(),
            lyapunov: lyapunov_sum(&run.dir.join("lyapunov.csv"))?,
            solve_times_us: solve_times(&run.dir.join("agents.csv"))?,
            summary: run.summary.clone(),
        };
        outcomes.insert(name, outcome);
    }
    draw_figure_5_12(out, &outcomes);
    Ok(report_text(&outcomes))
}

fn csv_rows(path: &Path) -> Result<Vec<Vec<String>>, KindError> {
    let text = std::fs::read_to_string(path).map_err(|e| KindError::io(path, e))?;
    Ok(text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect())
}

/// `(t, sum_i V_i,2)` from `lyapunov.csv` (columns tick, time_s, vessel, lyapunov, ...).
fn lyapunov_sum(path: &Path) -> Result<Vec<(f64, f64)>, KindError> {
    let mut by_time: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    for row in csv_rows(path)? {
        let (Some(tick), Some(t), Some(v)) = (
            row.first().and_then(|s| s.parse::<u64>().ok()),
            row.get(1).and_then(|s| s.parse::<f64>().ok()),
            row.get(3).and_then(|s| s.parse::<f64>().ok()),
        ) else {
            continue;
        };
        let entry = by_time.entry(tick).or_insert((t, 0.0));
        entry.1 += v;
    }
    Ok(by_time.into_values().collect())
}

/// Every computed step's solve time from `agents.csv` (tick, agent, triggered, solve_time_us, ...).
fn solve_times(path: &Path) -> Result<Vec<u64>, KindError> {
    Ok(csv_rows(path)?
        .iter()
        .filter(|r| r.get(2).is_some_and(|t| t == "true"))
        .filter_map(|r| r.get(3)?.parse().ok())
        .collect())
}

/// A figure that cannot be drawn is logged.
fn draw_figure_5_12(out: &Path, outcomes: &BTreeMap<&str, Outcome>) {
    let series: Vec<Series> = ["ch5-test2-dlmpc-eso", "ch5-test2-aux-eso"]
        .iter()
        .filter_map(|name| outcomes.get(name))
        .map(|o| Series {
            label: o.name.trim_start_matches("ch5-test2-").to_string(),
            points: o.lyapunov.clone(),
        })
        .collect();
    if let Err(error) = figures::plot_series_log(
        &out.join("figure-5.12.png"),
        "Fig. 5.12: sum_i V_i,2, DLMPC vs auxiliary law (both with ESO)",
        "time [s]",
        "V",
        &series,
    ) {
        tracing::warn!(%error, "figure 5.12 not drawn");
    }
}

fn num(v: &Value) -> String {
    v.as_f64()
        .map_or_else(|| v.to_string(), |x| format!("{x:.4}"))
}

fn pct(ours: &Value, thesis: &str) -> String {
    match (ours.as_f64(), thesis.parse::<f64>()) {
        (Some(o), Ok(t)) if t.is_finite() && t != 0.0 => format!("{:+.0} %", 100.0 * (o - t) / t),
        _ => "–".into(),
    }
}

/// First time at which `V <= fraction * V(0)` and stays there.
fn settling(series: &[(f64, f64)], fraction: f64) -> Option<f64> {
    let v0 = series.first()?.1;
    let mut first = None;
    for &(t, v) in series {
        if v <= fraction * v0 {
            first.get_or_insert(t);
        } else {
            first = None;
        }
    }
    first
}

/// `"a-b 0.1234 m at 0.7 s"` for the pair that came closest.
fn closest_pair(metrics: &Value) -> String {
    let Some(pairs) = metrics["closest_approach_by_pair"].as_object() else {
        return "–".into();
    };
    pairs
        .iter()
        .filter_map(|(pair, v)| Some((pair, v["distance_m"].as_f64()?, v["time_s"].as_f64()?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or("–".into(), |(pair, d, t)| {
            format!("{pair}: {d:.4} m at {t:.1} s")
        })
}

fn report_text(outcomes: &BTreeMap<&str, Outcome>) -> String {
    let mut md = String::from(
        "# Chapter 5 reproduced: DLMPC formation tracking of three Falcon AUVs (Table 5.1)\n\n\
         Each run is a fleet of separate processes (`fleet run`): a plant, one agent per AUV, \
         15 s (150 ticks of 0.1 s). The thesis's scenarios (`ch5-test*`) integrate (5.1)-(5.3) \
         with RK4 (10 sub-steps) and the current (5.31) evaluated at every stage; the companion \
         scenarios (`ch5-peer-*`) integrate as the book companion's scripts `I_1.m` / `I_2.m` do \
         (one explicit Euler step of 0.1 s, no current) on those scripts' settings.\n\n\
         Two MSEs per axis. **Authors' formula** (the companion's plotting script `II_plot.m`): \
         the mean over the samples t = 0..15 s of the **sum over the three AUVs** of the squared \
         error `x_i - x_r - d_ir,x`, `y_i - y_r - d_ir,y`, `psi_i - psi_r`, heading not wrapped; \
         the auxiliary law with the ESO is scored on the ESO's estimates `eta_hat`, every other \
         run on the plant's states; 150 samples t = 0..14.9 s (the script has 151, to t = 15 s: \
         the state after the last input is not a tick here). **Mean over AUVs**: the mean over the samples and the three AUVs, heading \
         wrapped (about a third of the authors' value). The thesis's magnitudes fit the \
         authors' formula, so Δ compares with that column.\n\n",
    );
    md.push_str("## Table 5.1\n\n| method | scenario | scored on | x [m²] thesis | x authors' | x mean over AUVs | y [m²] thesis | y authors' | y mean over AUVs | ψ [rad²] thesis | ψ authors' | ψ mean over AUVs | diverged | Δ authors' vs thesis (x / y / ψ) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (name, method, tx, ty, tp) in TABLE_5_1 {
        let Some(o) = outcomes.get(name) else {
            continue;
        };
        let m = &o.summary["controller"]["metrics"];
        let _ = writeln!(
            md,
            "| {method} | {name} | {} ({} samples) | {tx} | {} | {} | {ty} | {} | {} | {tp} | {} | {} | {} | {} / {} / {} |",
            m["mse_authors_scores"].as_str().unwrap_or("–"),
            m["mse_authors_samples"],
            num(&m["mse_authors_x"]),
            num(&m["mse_x"]),
            num(&m["mse_authors_y"]),
            num(&m["mse_y"]),
            num(&m["mse_authors_psi"]),
            num(&m["mse_psi"]),
            m["diverged"],
            pct(&m["mse_authors_x"], tx),
            pct(&m["mse_authors_y"], ty),
            pct(&m["mse_authors_psi"], tp),
        );
    }
    md.push_str("\n## Collision avoidance (Section 5.4.2, test 1)\n\nThe thesis's settings (`ch5-test1-*`: RK4 plant, N = 6, all AUVs at 0.4 m/s, N_1 = N_2 = {3}, N_3 = {1, 2}, k = 8, 2R = 0.5 m) and the companion scripts' (`ch5-peer-*`: Euler plant, N = 4, AUVs 2 and 3 at 0.6 / 0.7 m/s, all-to-all, k = 10, 2R = 0.6 m, the scripts' weights). Distances on the plant's samples (every 0.1 s).\n\n| scenario | 2R [m] | min distance AUV2-AUV3 [m] | closest pair | ticks closer than 2R | first such tick | mse x / y / ψ (authors') | expected |\n|---|---|---|---|---|---|---|---|\n");
    for (name, expected) in TEST_1 {
        let Some(o) = outcomes.get(name) else {
            continue;
        };
        let m = &o.summary["controller"]["metrics"];
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {} | {} | {} / {} / {} | {expected} |",
            num(&m["safety_distance_m"]),
            num(&m["min_distance_by_pair_m"]["2-3"]),
            closest_pair(m),
            m["collision_ticks"],
            m["first_collision_tick"]
                .as_u64()
                .map_or("none".into(), |t| t.to_string()),
            num(&m["mse_authors_x"]),
            num(&m["mse_authors_y"]),
            num(&m["mse_authors_psi"]),
        );
    }
    md.push_str("\n## Lyapunov function (Figure 5.12)\n\n`V = sum_i V_i,2`, `V_i,2 = 1/2 η~ᵀ K_p η~ + 1/2 sᵀ M* s` as each agent computes it (the ESO part `V_i,3` needs the true current, which no agent knows).\n\n| scenario | V(0) | V(15 s) | first time V stays ≤ 10 % V(0) [s] | first time V stays ≤ 1 % V(0) [s] | steps violating (5.25e) |\n|---|---|---|---|---|---|\n");
    for name in [
        "ch5-test2-dlmpc-eso",
        "ch5-test2-aux-eso",
        "ch5-test2-dlmpc-noeso",
        "ch5-test2-aux-noeso",
    ] {
        let Some(o) = outcomes.get(name) else {
            continue;
        };
        let fmt = |t: Option<f64>| t.map_or("never".into(), |t| format!("{t:.1}"));
        let _ = writeln!(
            md,
            "| {name} | {:.2} | {:.3} | {} | {} | {} |",
            o.lyapunov.first().map_or(f64::NAN, |p| p.1),
            o.lyapunov.last().map_or(f64::NAN, |p| p.1),
            fmt(settling(&o.lyapunov, 0.1)),
            fmt(settling(&o.lyapunov, 0.01)),
            o.summary["controller"]["metrics"]["stability_constraint_violations"],
        );
    }
    md.push_str("\n![Figure 5.12](figure-5.12.png)\n\n## Per-step solve time (all agents, every step)\n\n| scenario | steps | median [µs] | p99 [µs] | max [µs] | fallbacks | max ‖τ‖∞ [N] |\n|---|---|---|---|---|---|---|\n");
    for o in outcomes.values() {
        let stats = solve_time_stats(&o.solve_times_us);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            o.name,
            o.solve_times_us.len(),
            stats.median,
            stats.p99,
            stats.max,
            o.summary["events"]["fallbacks"],
            num(&o.summary["metrics"]["max_abs_input"]),
        );
    }
    md.push_str("\nWall-clock times of one step on the machine that ran this report (2 shared cores); not a benchmark.\n\n## Figures of each run\n\n");
    for o in outcomes.values() {
        let _ = writeln!(
            md,
            "- {0}: [X-Y with safety circles]({0}/figures/xy.png), [inputs]({0}/figures/inputs.png), [states]({0}/figures/states.png), [tracking errors]({0}/figures/tracking_errors.png), [ESO error]({0}/figures/observer_error.png), [Lyapunov]({0}/figures/lyapunov.png)",
            o.name
        );
    }
    md
}
