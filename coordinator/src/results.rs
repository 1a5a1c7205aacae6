//! The results directory of a run: resolved scenario, CSVs, events, `summary.json`, figures.
//!
//! Everything here is computed from what the plant and the agents reported, sorted by tick
//! and vessel, and printed with Rust's shortest round-trip float format, so that the same
//! scenario and seed give byte-identical `trajectories.csv` files.

use std::collections::BTreeMap;
use std::path::Path;

use msgs::agent_to_coordinator::StepReport;
use msgs::plant_to_coordinator::{PlantEvent, TickRecord};
use scenario::Scenario;
use serde_json::{json, Value};

use crate::collect::Collected;
use crate::figures;
use crate::metrics::{self, TrajectoryRecord};
use crate::results_dir::{ResultsDir, WriteFailure};
use crate::results_stream::TrajectoryStream;

/// Flattens the plant log into rows, sorted by (tick, vessel).
pub fn trajectory_records(records: &[TickRecord]) -> Vec<TrajectoryRecord> {
    let mut rows: Vec<TrajectoryRecord> = records
        .iter()
        .flat_map(|record| {
            record.rows.iter().map(move |row| TrajectoryRecord {
                tick: record.tick,
                time_s: record.time_s,
                vessel: row.vessel.get(),
                state: row.state.clone(),
                input: row.input.clone(),
                disturbance: row.disturbance.clone(),
                substeps: row.substeps.clone(),
            })
        })
        .collect();
    rows.sort_by_key(|r| (r.tick, r.vessel));
    rows
}

/// `agents.csv`'s columns, in the order of [`AgentRow`]'s fields.
const AGENTS_HEADER: [&str; 10] = [
    "tick",
    "agent",
    "triggered",
    "solve_time_us",
    "status",
    "cost",
    "fallback",
    "hold_ticks",
    "consistency_active",
    "budget_missed",
];

/// One row of `agents.csv`: one agent's step at one tick.
#[derive(Debug, serde::Serialize)]
struct AgentRow<'a> {
    tick: u64,
    agent: u16,
    triggered: bool,
    solve_time_us: u64,
    status: &'a str,
    cost: f64,
    /// Empty when the step's own plan was used.
    fallback: Option<&'a str>,
    hold_ticks: u32,
    consistency_active: bool,
    budget_missed: bool,
}

impl<'a> AgentRow<'a> {
    fn of(step: &'a StepReport) -> Self {
        Self {
            tick: step.tick,
            agent: step.agent.get(),
            triggered: step.triggered,
            solve_time_us: step.solve_time_us,
            status: step.status.as_str(),
            cost: step.cost,
            fallback: step.fallback.map(|f| f.as_str()),
            hold_ticks: step.hold_ticks,
            consistency_active: step.consistency_active,
            budget_missed: step.budget_missed,
        }
    }
}

fn events_json(collected: &Collected, steps: &[StepReport]) -> Value {
    let mut events = crate::fault_control::event_counts(collected);
    events["late"] = json!(collected
        .records
        .iter()
        .map(|r| r.late.len())
        .sum::<usize>());
    events["fallbacks"] = json!(steps.iter().filter(|s| s.fallback.is_some()).count());
    events
}

/// `steps`: the agents' step reports as [`steps_in_order`] gives them.
fn events_jsonl(collected: &Collected, steps: &[StepReport]) -> String {
    let mut out = String::new();
    let mut push = |value: Value| {
        out.push_str(&value.to_string());
        out.push('\n');
    };
    for record in &collected.records {
        for agent in &record.late {
            // What the vessel got instead: the rest of the last sequence, or zero.
            let input = record
                .rows
                .iter()
                .find(|r| r.vessel == *agent)
                .map(|r| r.input_source.as_str());
            push(
                json!({ "tick": record.tick, "kind": "late", "agent": agent.get(), "input": input }),
            );
        }
    }
    for step in steps.iter().filter(|s| s.fallback.is_some()) {
        let fallback = step.fallback.map(|f| f.as_str());
        push(
            json!({ "tick": step.tick, "kind": "fallback", "agent": step.agent.get(),
                     "status": step.status.as_str(), "fallback": fallback }),
        );
    }
    for (tick, event) in &collected.plant_events {
        push(plant_event_json(*tick, event));
    }
    for event in &collected.process_events {
        push(
            json!({ "tick": event.tick, "kind": "process", "process": event.process, "what": event.what }),
        );
    }
    if let Some(reason) = &collected.abort_reason {
        push(json!({ "kind": "aborted", "reason": reason }));
    }
    out
}

/// One line of `events.jsonl` for what the plant noticed, its fields by name.
fn plant_event_json(tick: u64, event: &PlantEvent) -> Value {
    match event {
        PlantEvent::AgentDown { agent } => {
            json!({ "tick": tick, "kind": "agent_down", "agent": agent.get() })
        }
        PlantEvent::AgentUp { agent } => {
            json!({ "tick": tick, "kind": "agent_up", "agent": agent.get() })
        }
        PlantEvent::FaultDue { index } => {
            json!({ "tick": tick, "kind": "fault_due", "fault": index })
        }
    }
}

/// The `metrics` object of `summary.json`: the metrics every run has (a kind's own are under
/// `controller.metrics`). Only numbers that depend on the scenario and the seed, never on
/// timing, so that it is identical between two runs.
pub fn metrics_json(scenario: &Scenario, rows: &[TrajectoryRecord]) -> Value {
    json!({
        "max_abs_input": metrics::max_abs_input(rows),
        "input_bound": scenario.input_bound_inf,
    })
}

/// Per agent; with `budgeted` (a budget was set) each agent's budget misses too.
fn agents_json(collected: &Collected, budgeted: bool) -> Vec<Value> {
    let mut by_agent: BTreeMap<u16, Vec<&StepReport>> = BTreeMap::new();
    for step in &collected.steps {
        by_agent.entry(step.agent.get()).or_default().push(step);
    }
    by_agent
        .iter()
        .map(|(id, steps)| {
            let times: Vec<u64> = steps
                .iter()
                .filter(|s| s.triggered)
                .map(|s| s.solve_time_us)
                .collect();
            let end = collected
                .agents
                .iter()
                .find(|(agent, _)| agent.get() == *id)
                .map(|(_, end)| end);
            let mut agent = json!({
                "id": id,
                "pid": end.map(|e| e.pid),
                "triggers": steps.iter().filter(|s| s.triggered).count(),
                "solve_time_us": metrics::solve_time_stats(&times),
                "fallbacks": steps.iter().filter(|s| s.fallback.is_some()).count(),
                "infeasible": steps.iter().filter(|s| s.status.is_failure()).count(),
            });
            if budgeted {
                agent["budget_misses"] = json!(steps.iter().filter(|s| s.budget_missed).count());
            }
            agent
        })
        .collect()
}

fn messages_json(collected: &Collected) -> Value {
    let totals = collected.agents.values().map(|end| &end.totals);
    let (mut sent, mut delivered, mut dropped) = (0, 0, collected.dropped_invalid);
    for t in totals {
        sent += t.trajectories_sent;
        delivered += t.trajectories_delivered;
        dropped += t.dropped_invalid;
    }
    json!({ "trajectories_sent": sent, "trajectories_delivered": delivered, "dropped_invalid": dropped })
}

/// CPU seconds by process kind (what each reported at its end: an agent killed before it
/// finished is missing), and the busiest agent's.
fn cpu_json(collected: &Collected) -> Value {
    let seconds = |us: u64| us as f64 / 1e6;
    let agents = collected
        .agents
        .values()
        .map(|end| end.totals.cpu.total_us());
    let (sum, max) = agents.fold((0, 0), |(sum, max), us| (sum + us, max.max(us)));
    json!({
        "agents": seconds(sum),
        "agents_reporting": collected.agents.len(),
        "busiest_agent": seconds(max),
        "plant": collected.plant_end.as_ref().map(|end| seconds(end.cpu.total_us())),
        "coordinator": seconds(collected.coordinator_cpu.total_us()),
    })
}

/// The agents' step reports by (tick, agent): the order they arrived in changes from run to run.
fn steps_in_order(collected: &Collected) -> Vec<StepReport> {
    let mut steps = collected.steps.clone();
    steps.sort_by_key(|s| (s.tick, s.agent));
    steps
}

/// Writes the whole results directory. Returns the summary it wrote; a file that could not be
/// written makes the run incomplete, its failure the `end_reason` (unless the run had already
/// ended for another reason) and listed in `write_failures`. Fails only when `summary.json`
/// itself cannot be written.
pub fn write_all(
    dir: &Path,
    scenario: &Scenario,
    (collected, trajectories): (&Collected, TrajectoryStream),
) -> Result<Value, WriteFailure> {
    let mut out = ResultsDir::create(dir);
    let rows = trajectory_records(&collected.records);
    let steps = steps_in_order(collected);

    out.write("scenario.toml", &scenario.resolved_toml);
    if let Err(failure) = trajectories.finish(&collected.records) {
        out.failed(failure);
    }
    out.write_csv("agents.csv", &AGENTS_HEADER, steps.iter().map(AgentRow::of));
    out.write("events.jsonl", &events_jsonl(collected, &steps));

    let metrics = metrics_json(scenario, &rows);
    let kind = crate::results_kind::write(&mut out, scenario, collected, (&rows, &steps));
    let clock = crate::results_clock::write_all(&mut out, scenario, collected);
    let trigger_times: Vec<u64> = steps
        .iter()
        .filter(|s| s.triggered)
        .map(|s| s.solve_time_us)
        .collect();
    let failures: Vec<String> = out.failures().iter().map(ToString::to_string).collect();
    let completed = collected.plant_end.as_ref().is_some_and(|e| e.completed)
        && collected.abort_reason.is_none()
        && failures.is_empty();
    let end_reason = collected
        .abort_reason
        .clone()
        .or_else(|| failures.first().cloned())
        .or_else(|| collected.plant_end.as_ref().map(|e| e.reason.clone()));
    let rest = json!({
        "ticks": collected.ticks_run(),
        "completed": completed,
        "end_reason": end_reason,
        "agents": agents_json(collected, scenario.step_budget.is_set()),
        // Every trigger of every agent (a self-triggered step solves all its H candidates).
        // Timing, so outside `metrics`.
        "solve_time_per_trigger_us": metrics::solve_time_stats(&trigger_times),
        "constraints": {
            "max_input_ratio": metrics::max_input_ratio(&rows, scenario.input_bound_inf),
            // The kind's own state constraint, if it has one.
            "state_violations": kind.state_violations,
        },
        "messages": messages_json(collected),
        // Machine figures, like the solve times: not part of a run's results proper.
        "startup_ms": collected.startup.map(|d| d.as_secs_f64() * 1000.0),
        "cpu_s": cpu_json(collected),
        "events": events_json(collected, &steps),
        "faults": crate::fault_control::faults_json(collected),
        "metrics": metrics,
    });
    let mut summary = results::summary(scenario, rest);
    summary["controller"]["metrics"] = Value::Object(kind.metrics);
    // Timing, like the solve times: outside `metrics`, and only where a budget was set, so
    // that a run without one writes the summary it wrote before budgets existed.
    if scenario.step_budget.is_set() {
        summary["budget_misses"] = json!(steps.iter().filter(|s| s.budget_missed).count());
        summary["step_budget_ms"] = json!({
            "fleet": scenario.step_budget.fleet_ms,
            "vessels": scenario.step_budget.vessel_ms.iter()
                .map(|(id, ms)| (id.to_string(), json!(ms)))
                .collect::<serde_json::Map<_, _>>(),
        });
    }
    if let Some(clock) = clock {
        summary["clock"] = clock;
    }
    if !failures.is_empty() {
        summary["write_failures"] = json!(failures);
    }
    let pretty = serde_json::to_string_pretty(&summary).unwrap_or_default();
    out.write_last("summary.json", &(pretty + "\n"))?;
    draw_figures(dir);
    Ok(summary)
}

/// The generic figures, from the files just written (what `fleet plot` redraws). Figures are a
/// convenience: a failure to draw one is logged, never fatal to the results.
fn draw_figures(dir: &Path) {
    let drawn = figures::run_figures::draw(
        dir,
        &dir.join("figures"),
        figures::run_figures::Format::Png,
        None,
    );
    if let Err(error) = drawn {
        tracing::warn!(%error, "figures not drawn");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::agent_to_coordinator::{FallbackKind, SolveStatus};
    use msgs::VesselId;

    fn fallback_step(tick: u64, agent: u64) -> StepReport {
        StepReport {
            agent: VesselId::new(agent).expect("valid id"),
            tick,
            triggered: true,
            solve_time_us: 0,
            status: SolveStatus::PrimalInfeasible,
            cost: 0.0,
            fallback: Some(FallbackKind::PredesignedSaturated),
            hold_ticks: 1,
            consistency_active: false,
            budget_missed: false,
        }
    }

    /// The header written before the rows is the one the row type's fields give.
    #[test]
    fn the_agents_header_names_the_row_fields_in_order() {
        let step = fallback_step(3, 2);
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.serialize(AgentRow::of(&step)).expect("serialized");
        let text = String::from_utf8(writer.into_inner().expect("flushed")).expect("utf-8");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(AGENTS_HEADER.join(",").as_str()));
        assert_eq!(
            lines.next(),
            Some("3,2,true,0,primal_infeasible,0.0,predesigned_saturated,1,false,false")
        );
    }

    /// The reports arrive in whichever order the agents answered; the file must not show it.
    #[test]
    fn the_fallback_events_do_not_depend_on_the_order_the_reports_arrived_in() {
        let arrived = [(0, 11), (0, 70), (1, 3), (0, 28), (1, 2)];
        let events = |order: &[(u64, u64)]| {
            let collected = Collected {
                steps: order.iter().map(|&(t, a)| fallback_step(t, a)).collect(),
                ..Collected::default()
            };
            events_jsonl(&collected, &steps_in_order(&collected))
        };
        let mut reversed = arrived;
        reversed.reverse();
        assert_eq!(events(&arrived), events(&reversed));
        let agents: Vec<u64> = events(&arrived)
            .lines()
            .map(|line| {
                let value: Value = serde_json::from_str(line).expect("json");
                value["agent"].as_u64().expect("agent")
            })
            .collect();
        assert_eq!(agents, [11, 28, 70, 2, 3]);
    }

    /// Every field of a line is a name or a number a reader can filter on, never a Rust
    /// debug string (`"AgentDown { agent: VesselId(2) }"`).
    #[test]
    fn plant_events_are_written_as_fields() {
        let agent = VesselId::new(2).expect("valid id");
        let collected = Collected {
            plant_events: vec![
                (20, PlantEvent::AgentDown { agent }),
                (40, PlantEvent::AgentUp { agent }),
                (20, PlantEvent::FaultDue { index: 1 }),
            ],
            ..Collected::default()
        };
        let lines: Vec<Value> = events_jsonl(&collected, &[])
            .lines()
            .map(|line| serde_json::from_str(line).expect("json"))
            .collect();
        assert_eq!(
            lines,
            [
                json!({ "tick": 20, "kind": "agent_down", "agent": 2 }),
                json!({ "tick": 40, "kind": "agent_up", "agent": 2 }),
                json!({ "tick": 20, "kind": "fault_due", "fault": 1 }),
            ]
        );
    }
}
