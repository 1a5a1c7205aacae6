//! The summary table `fleet run` prints at the end: a row per agent for small fleets (for large
//! ones, per column the median, p99, worst agent and total), the constraint ratio, the message
//! counts and the kind's metrics, numbers at four significant digits (`summary.json` has them
//! in full).

use serde_json::Value;

/// Fleets up to this size get a row per agent; larger ones a line per column.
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
    if let Some(metrics) = summary["controller"]["metrics"].as_object() {
        let kind = summary["controller"]["kind"]
            .as_str()
            .unwrap_or("controller");
        out.push_str(&format!("{kind} metrics:\n"));
        for (key, value) in metrics {
            push_metric(&mut out, key, value);
        }
    }
    out
}

fn push_agents(out: &mut String, agents: &[Value]) {
    if agents.len() > AGENT_ROWS {
        push_agent_aggregates(out, agents);
        return;
    }
    let row = |id: &str, pid: &str, cells: [String; 5]| {
        let [triggers, median, p99, fallbacks, infeasible] = cells;
        format!("{id:>5} {pid:>8} {triggers:>8} {median:>11} {p99:>9} {fallbacks:>9} {infeasible:>10}\n")
    };
    out.push_str(&row(
        "agent",
        "pid",
        ["triggers", "median_us", "p99_us", "fallbacks", "infeasible"].map(String::from),
    ));
    for agent in agents {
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
}

/// A large fleet: per column, the median and p99 over the agents, the worst agent, the total.
fn push_agent_aggregates(out: &mut String, agents: &[Value]) {
    out.push_str(&format!(
        "{} agents (each in summary.json `agents`):\n",
        agents.len()
    ));
    let columns: [(&str, &[&str], bool); 5] = [
        ("triggers", &["triggers"], true),
        ("median_us", &["solve_time_us", "median"], false),
        ("p99_us", &["solve_time_us", "p99"], false),
        ("fallbacks", &["fallbacks"], true),
        ("infeasible", &["infeasible"], true),
    ];
    for (label, path, counted) in columns {
        let values: Vec<(u64, &Value)> = agents
            .iter()
            .filter_map(|a| Some((path.iter().fold(a, |v, key| &v[key]).as_u64()?, &a["id"])))
            .collect();
        let numbers: Vec<u64> = values.iter().map(|&(value, _)| value).collect();
        // Nearest-rank, as summary.json's own per-agent statistics.
        let stats = kind::run::solve_time_stats(&numbers);
        // Of the agents tied for the worst, the first by id.
        let Some(&(_, worst_id)) = values.iter().find(|&&(value, _)| value == stats.max) else {
            continue;
        };
        let mut line = format!(
            "  {label:<10} median {}, p99 {}, worst {} (agent {worst_id})",
            stats.median, stats.p99, stats.max
        );
        if counted {
            let total: u64 = numbers.iter().sum();
            line.push_str(&format!(", total {total}"));
        }
        out.push_str(&line);
        out.push('\n');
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
            "controller": { "kind": "probe", "metrics": { "settling": { "1e-1": 3 } } },
        });
        let table = summary_table(&summary);
        assert_eq!(table.lines().count(), 1 + 1 + 5 + 1 + 2, "{table}");
        assert!(table.contains("100 agents"), "{table}");
        assert!(
            table.contains("p99_us     median 50, p99 99, worst 100 (agent 100)"),
            "{table}"
        );
        assert!(
            table.contains("fallbacks  median 1, p99 1, worst 1 (agent 1), total 100"),
            "{table}"
        );
        assert!(
            table.contains("probe metrics:\n  settling.1e-1: 3"),
            "{table}"
        );
        assert!(!table.contains('{'), "no JSON blob: {table}");
    }
}
