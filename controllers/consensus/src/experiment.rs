//! `fleet reproduce ch4`: the five Chapter 4 runs, Figure 4.8, and a report that puts each of
//! our numbers beside what the thesis says. The thesis prints no numeric table for Chapter 4,
//! only figures and statements, so the "thesis" column quotes those statements.

use std::fmt::Write as _;
use std::path::Path;

use figures::Series;
use kind::experiment::read_columns;
use kind::{Experiment, ExperimentRun, KindError};
use serde_json::Value;

/// The experiment, for [`crate::kinds::RobustConsensusKind`]'s `experiments`.
pub const CH4: Experiment = Experiment {
    name: "ch4",
    about: "thesis Chapter 4, Examples 1 and 2: the robust protocol beside the predesigned and bounded ones (Figure 4.8)",
    scenarios: &[
        kind::workspace_scenario!("ch4-ex1-proposed"),
        kind::workspace_scenario!("ch4-ex1-predesigned"),
        kind::workspace_scenario!("ch4-ex1-bounded"),
        kind::workspace_scenario!("ch4-ex2-proposed"),
        kind::workspace_scenario!("ch4-ex2-predesigned"),
    ],
    report,
    accepts: kind::experiment::completed,
};

/// `D(T) / D(0)` at or below which a run counts as having reached consensus: three orders of
/// magnitude below where it started, far below the delay-induced tube radius (eta) the thesis's
/// robust agreement (4.9) allows, and far above numerical noise.
pub const CONSENSUS_RATIO: f64 = 1e-3;

struct Row {
    scenario: &'static str,
    thesis: &'static str,
}

const ROWS: [Row; 5] = [
    Row {
        scenario: "ch4-ex1-proposed",
        thesis: "reaches consensus (Fig. 4.5); ‖u‖∞ ≤ 0.3 (Fig. 4.7); D(t) falls faster than the bounded protocol's (Fig. 4.8)",
    },
    Row {
        scenario: "ch4-ex1-predesigned",
        thesis: "violates ‖u‖∞ ≤ 0.3 (Fig. 4.6); text of Fig. 4.4: no consensus under delays; text of Fig. 4.8: converges fastest",
    },
    Row { scenario: "ch4-ex1-bounded", thesis: "satisfies ‖u‖∞ ≤ 0.3; D(t) falls slower than the proposed protocol's (Fig. 4.8)" },
    Row { scenario: "ch4-ex2-proposed", thesis: "reaches consensus (Fig. 4.10); ‖u‖∞ ≤ 0.1 (Fig. 4.12)" },
    Row { scenario: "ch4-ex2-predesigned", thesis: "no consensus (Fig. 4.9); violates ‖u‖∞ ≤ 0.1 (Fig. 4.11)" },
];

struct Outcome {
    name: &'static str,
    thesis: &'static str,
    summary: Value,
    disagreement: Vec<(f64, f64)>,
}

fn report(runs: &[ExperimentRun<'_>], out: &Path) -> Result<String, KindError> {
    let mut outcomes = Vec::new();
    for run in runs {
        let Some(row) = ROWS.iter().find(|r| r.scenario == run.scenario) else {
            continue;
        };
        outcomes.push(Outcome {
            name: row.scenario,
            thesis: row.thesis,
            summary: run.summary.clone(),
            disagreement: read_columns(&run.dir.join("disagreement.csv"), 1, 2)?,
        });
    }
    draw_figure_4_8(out, &outcomes);
    Ok(report_text(&outcomes))
}

/// A figure that cannot be drawn is logged.
fn draw_figure_4_8(out: &Path, outcomes: &[Outcome]) {
    for (example, file) in [
        ("ch4-ex1", "figure-4.8-ex1.png"),
        ("ch4-ex2", "figure-4.8-ex2.png"),
    ] {
        let series: Vec<Series> = outcomes
            .iter()
            .filter(|o| o.name.starts_with(example))
            .map(|o| Series {
                label: o
                    .name
                    .trim_start_matches(example)
                    .trim_start_matches('-')
                    .to_string(),
                points: o.disagreement.clone(),
            })
            .collect();
        if let Err(error) = figures::plot_series_log(
            &out.join(file),
            &format!("{example}: disagreement D(t) (thesis Fig. 4.8)"),
            "time [s]",
            "D(t)",
            &series,
        ) {
            tracing::warn!(%error, "{file} not drawn");
        }
    }
}

fn consensus(summary: &Value) -> bool {
    summary["controller"]["metrics"]["disagreement_ratio_final"]
        .as_f64()
        .is_some_and(|r| r <= CONSENSUS_RATIO)
}

fn report_text(outcomes: &[Outcome]) -> String {
    let mut md = String::from("# Chapter 4 reproduced: robust DMPC consensus under delays\n\n");
    let _ = writeln!(
        md,
        "Each row is a fleet of separate processes (`fleet run`). Consensus means `D(T)/D(0) <= {CONSENSUS_RATIO:e}` \
         at the end of the run. The thesis prints no numbers for these examples, only figures and statements, \
         quoted in the last column.\n"
    );
    md.push_str("| scenario | ticks | D(0) | D(T) | D(T)/D(0) | tick D < 1e-2 D(0) | consensus | max abs u | bound | within bound | fallbacks | thesis says |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for o in outcomes {
        let m = &o.summary["controller"]["metrics"];
        let fallbacks: u64 = o.summary["agents"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|a| a["fallbacks"].as_u64())
            .sum();
        let within = o.summary["constraints"]["max_input_ratio"]
            .as_f64()
            .is_some_and(|r| r <= 1.0 + 1e-6);
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} | {:.3e} | {:.3e} | {} | {} | {:.4} | {} | {} | {} | {} |",
            o.name,
            o.summary["ticks"],
            m["disagreement_initial"].as_f64().unwrap_or(f64::NAN),
            m["disagreement_final"].as_f64().unwrap_or(f64::NAN),
            m["disagreement_ratio_final"].as_f64().unwrap_or(f64::NAN),
            m["disagreement_settling_tick"]["1e-2"]
                .as_u64()
                .map_or("never".to_string(), |t| t.to_string()),
            if consensus(&o.summary) { "yes" } else { "no" },
            o.summary["metrics"]["max_abs_input"]
                .as_f64()
                .unwrap_or(f64::NAN),
            o.summary["metrics"]["input_bound"],
            if within { "yes" } else { "no" },
            fallbacks,
            o.thesis
        );
    }
    md.push_str("\n## Figures\n\n![Figure 4.8, example 1](figure-4.8-ex1.png)\n\n![Figure 4.8, example 2](figure-4.8-ex2.png)\n\n");
    for o in outcomes {
        let _ = writeln!(
            md,
            "- {0}: [states]({0}/figures/states.png), [inputs]({0}/figures/inputs.png)",
            o.name
        );
    }
    md
}
