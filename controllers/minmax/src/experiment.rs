//! `fleet reproduce table-3.1`: the five runs of thesis Table 3.1 (Section 3.5), the table with
//! the thesis's values beside ours, the checks of issue 3, and the figures of Figures 3.2-3.8.

use std::fmt::Write as _;
use std::path::Path;

use figures::Series;
use kind::experiment::read_columns;
use kind::{Experiment, ExperimentRun, KindError};
use serde_json::Value;

/// The experiment, for [`crate::MinMaxKind`]'s `experiments`.
pub const TABLE_3_1: Experiment = Experiment {
    name: "table-3.1",
    about: "thesis Table 3.1: P-DMPC, ST-DMPC, ST-DMPC-D, P-DeMPC, ST-DeMPC (Figures 3.2-3.8)",
    scenarios: &[
        kind::workspace_scenario!("ch3-p-dmpc"),
        kind::workspace_scenario!("ch3-st-dmpc"),
        kind::workspace_scenario!("ch3-st-dmpc-d"),
        kind::workspace_scenario!("ch3-p-dempc"),
        kind::workspace_scenario!("ch3-st-dempc"),
    ],
    report,
    accepts: kind::experiment::completed,
};

/// The periodic sampling time, s (T of Section 3.5).
const PERIOD_S: f64 = 0.3;
/// Self-triggered runs must sample at least this many times less often than periodic ones.
pub const MIN_SAMPLING_RATIO: f64 = 1.8;
/// Self-triggered `J_bar` at most this much above P-DMPC's (thesis: +1.8 % and +0.3 %).
pub const MAX_J_INCREASE: f64 = 0.05;

struct Row {
    scenario: &'static str,
    method: &'static str,
    /// Table 3.1: average sampling time, s.
    thesis_t_bar: f64,
    /// Table 3.1: control performance index.
    thesis_j_bar: f64,
}

const ROWS: [Row; 5] = [
    Row {
        scenario: "ch3-p-dmpc",
        method: "P-DMPC",
        thesis_t_bar: 0.3000,
        thesis_j_bar: 51.3016,
    },
    Row {
        scenario: "ch3-st-dmpc",
        method: "ST-DMPC",
        thesis_t_bar: 0.6303,
        thesis_j_bar: 52.2235,
    },
    Row {
        scenario: "ch3-st-dmpc-d",
        method: "ST-DMPC-D",
        thesis_t_bar: 0.6105,
        thesis_j_bar: 51.4515,
    },
    Row {
        scenario: "ch3-p-dempc",
        method: "P-DeMPC",
        thesis_t_bar: 0.3000,
        thesis_j_bar: 58.3909,
    },
    Row {
        scenario: "ch3-st-dempc",
        method: "ST-DeMPC",
        thesis_t_bar: 0.5878,
        thesis_j_bar: 59.1528,
    },
];

struct Outcome {
    experiment: &'static Row,
    summary: Value,
    mu: Vec<(f64, f64)>,
    psi: Vec<(f64, f64)>,
}

impl Outcome {
    fn metric(&self, key: &str) -> f64 {
        self.summary["controller"]["metrics"][key]
            .as_f64()
            .unwrap_or(f64::NAN)
    }

    fn j_bar(&self) -> f64 {
        self.metric("performance_index")
    }

    fn t_bar(&self) -> f64 {
        self.metric("average_sampling_time_s")
    }
}

fn report(runs: &[ExperimentRun<'_>], out: &Path) -> Result<String, KindError> {
    let mut outcomes = Vec::new();
    for run in runs {
        let Some(experiment) = ROWS.iter().find(|r| r.scenario == run.scenario) else {
            continue;
        };
        let mu_psi = run.dir.join("mu_psi.csv");
        outcomes.push(Outcome {
            experiment,
            summary: run.summary.clone(),
            mu: read_columns(&mu_psi, 1, 2)?,
            psi: read_columns(&mu_psi, 1, 3)?,
        });
    }
    draw_figure_3_8(out, &outcomes);
    Ok(report_text(&outcomes))
}

/// Figure 3.8: `mu(t)` (top) and `psi(t)` (bottom) of the five runs; a figure that cannot be
/// drawn is logged.
fn draw_figure_3_8(out: &Path, outcomes: &[Outcome]) {
    let lines = |pick: fn(&Outcome) -> &Vec<(f64, f64)>| -> Vec<Series> {
        outcomes
            .iter()
            .map(|o| Series {
                label: o.experiment.method.to_string(),
                points: pick(o).clone(),
            })
            .collect()
    };
    if let Err(error) = figures::plot_stacked_series(
        &out.join("figure-3.8.png"),
        "Table 3.1 runs: mu(t) and psi(t) (thesis Fig. 3.8)",
        &[("mu", lines(|o| &o.mu)), ("psi", lines(|o| &o.psi))],
    ) {
        tracing::warn!(%error, "figure 3.8 not drawn");
    }
}

fn percent(ours: f64, reference: f64) -> String {
    format!("{:+.1} %", 100.0 * (ours / reference - 1.0))
}

fn table(outcomes: &[Outcome]) -> String {
    let mut md = String::from(
        "| method | T_bar thesis [s] | T_bar ours [s] | J_bar thesis | J_bar ours | ours vs thesis | J_bar vs P-DMPC, thesis | J_bar vs P-DMPC, ours | broadcasts | triggers | consistency active | fallbacks | max abs u | x1 violations (tick >= 1) | solve time per trigger median / p99 [ms] |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let periodic = outcomes.first();
    for o in outcomes {
        let e = o.experiment;
        let (ours_vs, thesis_vs) = periodic.map_or(("".into(), "".into()), |p| {
            (
                percent(o.j_bar(), p.j_bar()),
                percent(e.thesis_j_bar, p.experiment.thesis_j_bar),
            )
        });
        let solve = &o.summary["solve_time_per_trigger_us"];
        let ms = |key: &str| solve[key].as_f64().unwrap_or(f64::NAN) / 1000.0;
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {:.1} / {:.1} |",
            e.method,
            e.thesis_t_bar,
            o.t_bar(),
            e.thesis_j_bar,
            o.j_bar(),
            percent(o.j_bar(), e.thesis_j_bar),
            thesis_vs,
            ours_vs,
            o.summary["controller"]["metrics"]["broadcasts"],
            o.summary["controller"]["metrics"]["triggers"],
            o.summary["controller"]["metrics"]["consistency_active_triggers"],
            o.summary["events"]["fallbacks"],
            o.summary["metrics"]["max_abs_input"].as_f64().unwrap_or(f64::NAN),
            o.summary["constraints"]["state_violations"],
            ms("median"),
            ms("p99"),
        );
    }
    md
}

fn by_method<'a>(outcomes: &'a [Outcome], method: &str) -> Option<&'a Outcome> {
    outcomes.iter().find(|o| o.experiment.method == method)
}

/// The "what must hold", each as a line with the numbers it rests on.
fn checks(outcomes: &[Outcome]) -> String {
    let mut md = String::new();
    let mut line = |ok: bool, text: String| {
        let _ = writeln!(md, "- [{}] {text}", if ok { "x" } else { " " });
    };
    let periodic = by_method(outcomes, "P-DMPC").map_or(f64::NAN, Outcome::j_bar);
    for method in ["ST-DMPC", "ST-DMPC-D"] {
        if let Some(o) = by_method(outcomes, method) {
            let (t, j) = (o.t_bar(), o.j_bar());
            line(
                t >= MIN_SAMPLING_RATIO * PERIOD_S,
                format!("{method}: T_bar = {t:.4} s >= {MIN_SAMPLING_RATIO} x {PERIOD_S} s"),
            );
            line(
                j <= (1.0 + MAX_J_INCREASE) * periodic,
                format!(
                    "{method}: J_bar = {j:.4} within {:.0} % of P-DMPC's {periodic:.4} ({})",
                    100.0 * MAX_J_INCREASE,
                    percent(j, periodic)
                ),
            );
        }
    }
    for (distributed, decentralised) in [("P-DMPC", "P-DeMPC"), ("ST-DMPC", "ST-DeMPC")] {
        if let (Some(a), Some(b)) = (
            by_method(outcomes, distributed),
            by_method(outcomes, decentralised),
        ) {
            line(
                a.j_bar() < b.j_bar(),
                format!(
                    "{distributed} J_bar = {:.4} < {decentralised} J_bar = {:.4}",
                    a.j_bar(),
                    b.j_bar()
                ),
            );
        }
    }
    for o in outcomes {
        let ratio = o.summary["constraints"]["max_input_ratio"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let violations = o.summary["constraints"]["state_violations"]
            .as_u64()
            .unwrap_or(u64::MAX);
        line(
            ratio <= 1.0 + 1e-6 && violations == 0,
            format!(
                "{}: max |u| / 4 = {ratio:.4}, |x_1| > 1.95 at {violations} rows from tick 1 on",
                o.experiment.method
            ),
        );
    }
    md
}

fn report_text(outcomes: &[Outcome]) -> String {
    let mut md = String::from(
        "# Table 3.1 reproduced: self-triggered min-max DMPC (thesis Section 3.5)\n\n",
    );
    md.push_str(
        "Each row is a fleet of separate processes (`fleet run scenarios/<scenario>.toml`): one \
         coordinator, one plant, five agents. T_sim = 15 s = 50 ticks of 0.3 s (not printed in \
         the thesis, THESIS-NOTES 4). J_bar = (1/M) sum_i J_i, J_i summed over the logged ticks \
         t = 0 .. 49 (the state at t = T_sim has no input after it); T_bar = (1/M) sum_i T_sim / \
         s_i. Solve time is per trigger, every H candidate together (wall clock, two shared \
         cores). Details and readings of the text: docs/ch3.md.\n\n",
    );
    md.push_str(&table(outcomes));
    md.push_str("\n## What must hold (issue 3)\n\n");
    md.push_str(&checks(outcomes));
    md.push_str("\n## Figures\n\n![Figure 3.8: mu and psi](figure-3.8.png)\n\n");
    for o in outcomes {
        let _ = writeln!(
            md,
            "- {0} (`{1}`): [states]({1}/figures/states.png), [inputs]({1}/figures/inputs.png), \
             [triggering instants]({1}/figures/triggers.png), [mu, psi]({1}/figures/mu_psi.png)",
            o.experiment.method, o.experiment.scenario
        );
    }
    md
}
