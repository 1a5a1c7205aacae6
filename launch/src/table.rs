//! The summary table `fleet run` prints at the end.

use serde_json::Value;

pub fn summary_table(summary: &Value) -> String {
    let mut out = format!(
        "{} (seed {}): {} ticks, completed: {}\n",
        summary["scenario"].as_str().unwrap_or("?"),
        summary["seed"],
        summary["ticks"],
        summary["completed"]
    );
    out.push_str(&format!(
        "{:>5} {:>8} {:>8} {:>11} {:>9} {:>9} {:>10}\n",
        "agent", "pid", "triggers", "median_us", "p99_us", "fallbacks", "infeasible"
    ));
    for agent in summary["agents"].as_array().into_iter().flatten() {
        out.push_str(&format!(
            "{:>5} {:>8} {:>8} {:>11} {:>9} {:>9} {:>10}\n",
            agent["id"].to_string(),
            agent["pid"].to_string(),
            agent["triggers"].to_string(),
            agent["solve_time_us"]["median"].to_string(),
            agent["solve_time_us"]["p99"].to_string(),
            agent["fallbacks"].to_string(),
            agent["infeasible"].to_string()
        ));
    }
    out.push_str(&format!(
        "max ||u||_inf / u_max = {}; messages: {}\n",
        summary["constraints"]["max_input_ratio"], summary["messages"]
    ));
    if let Some(metrics) = summary["metrics"].as_object() {
        for (key, value) in metrics {
            out.push_str(&format!("  {key}: {value}\n"));
        }
    }
    out
}
