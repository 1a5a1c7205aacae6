//! What a sweep leaves: `sweep.csv`, one row per run with its settings and numbers, and
//! `sweep.json`, each number's statistics per grid point over the completed runs.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::{json, Map, Value};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::sweep_plan::{describe, Plan, PlannedRun};

/// `sweep.json`'s layout; raised when a field changes meaning.
pub const SCHEMA_VERSION: u32 = 1;

/// The parts of `summary.json` whose numbers a sweep compares: what depends on the scenario
/// and the seed (and the solve times), not the machine's start-up or CPU.
const SUMMARY_PARTS: [&str; 6] = [
    "metrics",
    "controller",
    "constraints",
    "events",
    "messages",
    "solve_time_per_trigger_us",
];

/// One run's row.
#[derive(Debug, Clone)]
pub struct RunRow {
    pub index: usize,
    pub point: usize,
    pub seed: u64,
    pub completed: bool,
    /// `summary.json`'s `end_reason`, or why there is none.
    pub end_reason: String,
    /// Numeric leaves of [`SUMMARY_PARTS`] and `ticks`, as `part.key[.key]`.
    pub numbers: Vec<(String, f64)>,
}

impl RunRow {
    /// The row of `run` from its `summary.json` (`None`: the run left none, `why` says why).
    pub fn new(run: &PlannedRun, summary: Option<&Value>, why: &str) -> Self {
        let mut row = Self {
            index: run.index,
            point: run.point,
            seed: run.seed,
            completed: false,
            end_reason: why.to_string(),
            numbers: Vec::new(),
        };
        let Some(summary) = summary else {
            return row;
        };
        if let Some(ticks) = summary["ticks"].as_f64() {
            row.numbers.push(("ticks".to_string(), ticks));
        }
        for part in SUMMARY_PARTS {
            flatten(part, &summary[part], &mut row.numbers);
        }
        row.completed = summary["completed"] == true;
        if let Some(reason) = summary["end_reason"].as_str() {
            row.end_reason = reason.to_string();
        }
        row
    }

    fn number(&self, column: &str) -> Option<f64> {
        self.numbers
            .iter()
            .find(|(name, _)| name == column)
            .map(|(_, v)| *v)
    }
}

/// Every finite number under `value`, named by its path from `prefix`.
fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, f64)>) {
    match value {
        Value::Number(number) => {
            if let Some(v) = number.as_f64().filter(|v| v.is_finite()) {
                out.push((prefix.to_string(), v));
            }
        }
        Value::Bool(flag) => out.push((prefix.to_string(), f64::from(u8::from(*flag)))),
        Value::Object(map) => {
            for (key, inner) in map {
                flatten(&format!("{prefix}.{key}"), inner, out);
            }
        }
        _ => {}
    }
}

/// The number columns of `rows`, in the order they first appear.
fn columns(rows: &[RunRow]) -> Vec<String> {
    let mut seen = BTreeSet::new();
    let mut columns = Vec::new();
    for (name, _) in rows.iter().flat_map(|r| &r.numbers) {
        if seen.insert(name.clone()) {
            columns.push(name.clone());
        }
    }
    columns
}

/// Writes `sweep.csv`: `run, seed`, one column per grid key, `completed, end_reason, folder`,
/// then the numbers (empty where a run has none). Floats in shortest round-trip form.
pub fn write_csv(path: &Path, plan: &Plan, rows: &[RunRow]) -> Result<(), csv::Error> {
    let grid_keys: Vec<String> = plan
        .points
        .first()
        .map(|point| point.iter().map(scenario::Setting::key).collect())
        .unwrap_or_default();
    let numbers = columns(rows);
    let mut writer = csv::Writer::from_path(path)?;
    let mut header: Vec<String> = vec!["run".into(), "seed".into()];
    header.extend(grid_keys.iter().cloned());
    header.extend(["completed", "end_reason", "folder"].map(String::from));
    header.extend(numbers.iter().cloned());
    writer.write_record(&header)?;
    for row in rows {
        let mut record = vec![row.index.to_string(), row.seed.to_string()];
        record.extend(
            plan.points[row.point]
                .iter()
                .map(|s| s.value_text().to_string()),
        );
        record.push(row.completed.to_string());
        record.push(row.end_reason.clone());
        record.push(format!("run-{:04}", row.index));
        record.extend(numbers.iter().map(|column| {
            row.number(column)
                .map(|v| v.to_string())
                .unwrap_or_default()
        }));
        writer.write_record(&record)?;
    }
    writer.flush()?;
    Ok(())
}

/// Mean, sample standard deviation, range and a 95 % confidence interval of the mean
/// (Student's t; `null` for fewer than two values).
pub fn statistics(values: &[f64]) -> Value {
    let n = values.len();
    if n == 0 {
        return json!({ "n": 0 });
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let (min, max) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let mut stats =
        json!({ "n": n, "mean": mean, "min": min, "max": max, "std": null, "ci95": null });
    if n >= 2 {
        let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let std = variance.sqrt();
        let half = StudentsT::new(0.0, 1.0, (n - 1) as f64)
            .map(|t| t.inverse_cdf(0.975) * std / (n as f64).sqrt())
            .unwrap_or(f64::NAN);
        stats["std"] = json!(std);
        if half.is_finite() {
            stats["ci95"] = json!([mean - half, mean + half]);
        }
    }
    stats
}

/// `sweep.json`: per grid point, its settings, how many runs completed, and every number's
/// [`statistics`] over the completed runs.
pub fn summary(scenario: &str, seeds: &[u64], plan: &Plan, rows: &[RunRow]) -> Value {
    let numbers = columns(rows);
    let points: Vec<Value> = plan
        .points
        .iter()
        .enumerate()
        .map(|(index, point)| {
            let runs: Vec<&RunRow> = rows.iter().filter(|r| r.point == index).collect();
            let completed: Vec<&RunRow> = runs.iter().copied().filter(|r| r.completed).collect();
            let settings: Map<String, Value> = point
                .iter()
                .map(|s| (s.key(), Value::String(s.value_text().to_string())))
                .collect();
            let stats: Map<String, Value> = numbers
                .iter()
                .map(|column| {
                    let values: Vec<f64> =
                        completed.iter().filter_map(|r| r.number(column)).collect();
                    (column.clone(), statistics(&values))
                })
                .collect();
            json!({
                "settings": settings,
                "label": describe(point),
                "runs": runs.len(),
                "completed": completed.len(),
                "not_completed": runs.iter().filter(|r| !r.completed).map(|r| json!({
                    "run": r.index, "seed": r.seed, "end_reason": r.end_reason,
                })).collect::<Vec<_>>(),
                "numbers": stats,
            })
        })
        .collect();
    json!({
        "schema_version": SCHEMA_VERSION,
        "scenario": scenario,
        "seeds": seeds,
        "runs": rows.len(),
        "points": points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_by_hand() {
        // Mean 2, sample std 1; t(0.975, 2) = 4.302653: half-width 4.302653 / sqrt(3).
        let stats = statistics(&[1.0, 2.0, 3.0]);
        assert_eq!(stats["mean"], 2.0);
        assert_eq!(stats["std"], 1.0);
        let high = stats["ci95"][1].as_f64().expect("interval");
        assert!(
            (high - (2.0 + 4.302_653 / 3f64.sqrt())).abs() < 1e-5,
            "{stats}"
        );
        assert_eq!(
            (stats["min"].as_f64(), stats["max"].as_f64()),
            (Some(1.0), Some(3.0))
        );
        let one = statistics(&[5.0]);
        assert!(one["std"].is_null() && one["ci95"].is_null(), "{one}");
        assert_eq!(statistics(&[])["n"], 0);
    }

    #[test]
    fn a_run_without_a_summary_is_a_row_that_says_why() {
        let plan = Plan::new(&[4], &[], &[], Path::new("o")).expect("plan");
        let run_summary = json!({
            "completed": true, "end_reason": "completed", "ticks": 30,
            "metrics": {"d_final": 0.5, "nested": {"x": 2}, "name": "text"},
            "events": {"late": 0}, "cpu_s": {"agents": 9.0},
        });
        let row = RunRow::new(&plan.runs[0], Some(&run_summary), "");
        let names: Vec<&str> = row.numbers.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "ticks",
                "metrics.d_final",
                "metrics.nested.x",
                "events.late"
            ]
        );
        let lost = RunRow::new(&plan.runs[0], None, "fleet exited with status 2");
        assert!(!lost.completed && lost.end_reason.contains("status 2"));
        let out = summary("s", &[4], &plan, &[row, lost]);
        assert_eq!(
            (
                out["points"][0]["runs"].as_u64(),
                out["points"][0]["completed"].as_u64()
            ),
            (Some(2), Some(1))
        );
        assert_eq!(out["points"][0]["numbers"]["metrics.d_final"]["mean"], 0.5);
    }
}
