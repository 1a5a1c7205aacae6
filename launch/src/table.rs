//! The summary table `fleet run` prints at the end: a row per agent for small fleets (a few
//! rows and the totals for large ones), the constraint ratio, the message counts and the
//! kind's metrics, numbers at four significant digits (`summary.json` has them in full).

use serde_json::Value;

/// Fleets up to this size get a row per agent; larger ones their first rows and the totals.
const AGENT_ROWS: usize = 10;

pub fn summary_table(summary: &Value) -> String {
    let mut out = format!(
        "{} (seed {}): {} ticks, completed: {}\n",
        summary["scenario"].as_str().unwrap_or("?"),
        summary["seed"],
        summary["ticks"],
        summary["completed"]
    );
    let agents: &[Value] = summary["agents"].as_array().map_or(&[], Vec::as_slice);
    if !agents.is_empty() {
        push_agents(&mut out, agents);
    }
    let messages = &summary["messages"];
    out.push_str(&format!(
        "max ||u||_inf / u_max = {}; trajectories sent {}, delivered {}; invalid messages dropped {}\n",
        short(&summary["constraints"]["max_input_ratio"]),
        messages["trajectories_sent"],
        messages["trajectories_delivered"],
        messages["dropped_invalid"]
    ));
    if let Some(misses) = summary["budget_misses"].as_u64() {
        out.push_str(&format!(
            "steps that missed their compute budget: {misses} (agents.csv `budget_missed`)\n"
        ));
    }
    if let Some(metrics) = summary["metrics"].as_object() {
        for (key, value) in metrics {
            push_metric(&mut out, key, value);
        }
    }
    out
}

fn push_agents(out: &mut String, agents: &[Value]) {
    let row = |id: &str, pid: &str, cells: [String; 5]| {
        let [triggers, median, p99, fallbacks, infeasible] = cells;
        format!("{id:>5} {pid:>8} {triggers:>8} {median:>11} {p99:>9} {fallbacks:>9} {infeasible:>10}\n")
    };
    out.push_str(&row(
        "agent",
        "pid",
        ["triggers", "median_us", "p99_us", "fallbacks", "infeasible"].map(String::from),
    ));
    let shown = if agents.len() > AGENT_ROWS + 2 {
        AGENT_ROWS
    } else {
        agents.len()
    };
    for agent in &agents[..shown] {
        let times = &agent["solve_time_us"];
        out.push_str(&row(
            &agent["id"].to_string(),
            &agent["pid"].to_string(),
            [
                &agent["triggers"],
                &times["median"],
                &times["p99"],
                &agent["fallbacks"],
                &agent["infeasible"],
            ]
            .map(Value::to_string),
        ));
    }
    if shown < agents.len() {
        let sum = |key: &str| agents.iter().filter_map(|a| a[key].as_u64()).sum::<u64>();
        let worst_p99 = agents
            .iter()
            .filter_map(|a| a["solve_time_us"]["p99"].as_u64())
            .max()
            .unwrap_or(0);
        out.push_str(&format!(
            "  ... {} more agents (summary.json `agents`)\n",
            agents.len() - shown
        ));
        out.push_str(&row(
            "all",
            "",
            [
                sum("triggers").to_string(),
                "".into(),
                format!("<= {worst_p99}"),
                sum("fallbacks").to_string(),
                sum("infeasible").to_string(),
            ],
        ));
    }
}

/// `key: value`, a nested object as `key.inner: value`.
fn push_metric(out: &mut String, key: &str, value: &Value) {
    match value.as_object() {
        Some(inner) => {
            for (inner_key, inner_value) in inner {
                push_metric(out, &format!("{key}.{inner_key}"), inner_value);
            }
        }
        None => out.push_str(&format!("  {key}: {}\n", short(value))),
    }
}

/// A number at four significant digits (integers as they are); anything else as JSON.
pub(crate) fn short(value: &Value) -> String {
    match value.as_f64() {
        Some(x) if value.is_f64() && x != 0.0 && x.is_finite() => {
            let magnitude = x.abs().log10().floor();
            if (-3.0..6.0).contains(&magnitude) {
                let decimals = (3.0 - magnitude).max(0.0) as usize;
                format!("{x:.decimals$}")
            } else {
                format!("{x:.3e}")
            }
        }
        _ => value.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn numbers_are_shown_at_four_significant_digits() {
        assert_eq!(short(&json!(1.0034567)), "1.003");
        assert_eq!(short(&json!(4.11e-23)), "4.110e-23");
        assert_eq!(short(&json!(123.456)), "123.5");
        assert_eq!(short(&json!(0.0)), "0.0");
        assert_eq!(short(&json!(42)), "42");
        assert_eq!(short(&Value::Null), "null");
    }

    #[test]
    fn a_large_fleet_shows_its_first_agents_and_the_totals() {
        let agents: Vec<Value> = (1..=100)
            .map(|id| {
                json!({ "id": id, "pid": 1000 + id, "triggers": 10, "fallbacks": 1, "infeasible": 0,
                        "solve_time_us": { "median": 5, "p99": id } })
            })
            .collect();
        let summary = json!({
            "scenario": "big", "seed": 1, "ticks": 10, "completed": true, "agents": agents,
            "constraints": { "max_input_ratio": 0.5 },
            "messages": { "trajectories_sent": 1, "trajectories_delivered": 1, "dropped_invalid": 0 },
            "metrics": { "settling": { "1e-1": 3 } },
        });
        let table = summary_table(&summary);
        assert_eq!(
            table.lines().count(),
            1 + 1 + AGENT_ROWS + 2 + 1 + 1,
            "{table}"
        );
        assert!(table.contains("90 more agents"), "{table}");
        assert!(table.contains("<= 100"), "{table}");
        assert!(table.contains("  settling.1e-1: 3"), "{table}");
        assert!(!table.contains('{'), "no JSON blob: {table}");
    }
}
