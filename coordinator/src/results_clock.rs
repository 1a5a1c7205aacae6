//! Real-time runs: `timing.csv` (each tick's publication lateness), `answers.csv` (when each
//! answer reached the plant) and `summary.json`'s `clock` object (docs/REALTIME.md). Lockstep
//! runs get none of it, so their results are unchanged.

use std::collections::BTreeMap;

use msgs::plant_to_coordinator::InputSource;
use scenario::{ClockMode, Scenario};
use serde_json::{json, Value};

use crate::collect::Collected;
use crate::metrics;
use crate::results_dir::ResultsDir;

/// Writes the real-time files and returns the `clock` object; `None` in lockstep.
pub fn write_all(
    dir: &mut ResultsDir,
    scenario: &Scenario,
    collected: &Collected,
) -> Option<Value> {
    if scenario.clock.mode != ClockMode::Realtime {
        return None;
    }
    write_timing(dir, collected);
    write_answers(dir, collected);
    Some(clock_json(scenario, collected))
}

fn write_timing(dir: &mut ResultsDir, collected: &Collected) {
    let rows = collected
        .timings
        .iter()
        .map(|t| (t.tick, t.lateness_us, t.woken_us));
    dir.write_csv("timing.csv", &["tick", "lateness_us", "woken_us"], rows);
}

fn write_answers(dir: &mut ResultsDir, collected: &Collected) {
    let rows = collected.timings.iter().flat_map(|timing| {
        timing.answers.iter().map(move |a| {
            (
                timing.tick,
                a.vessel,
                a.measured_tick,
                a.arrival_us,
                a.computed,
            )
        })
    });
    let header = ["tick", "vessel", "measured_tick", "arrival_us", "computed"];
    dir.write_csv("answers.csv", &header, rows);
}

/// Milliseconds from microseconds, for people.
fn ms(us: u64) -> f64 {
    us as f64 / 1000.0
}

/// Per agent: what the plant saw of it, tick by tick.
#[derive(Default)]
struct AgentClockStats {
    late: u64,
    held: u64,
    zero: u64,
    answers: u64,
    computed: u64,
    first_computed: Option<Value>,
}

/// Median, p99 and max in milliseconds.
fn stats_ms(samples: &[u64]) -> Value {
    let stats = metrics::solve_time_stats(samples);
    json!({ "median": ms(stats.median), "p99": ms(stats.p99), "max": ms(stats.max) })
}

fn clock_json(scenario: &Scenario, collected: &Collected) -> Value {
    let lateness: Vec<u64> = collected.timings.iter().map(|t| t.lateness_us).collect();
    let woken: Vec<u64> = collected
        .timings
        .iter()
        .filter_map(|t| t.woken_us)
        .collect();
    // Answers computed on the tick's own measurement: the deadline is the next tick's instant.
    let own_arrivals: Vec<u64> = collected
        .timings
        .iter()
        .flat_map(|t| {
            t.answers
                .iter()
                .filter(move |a| a.measured_tick == t.tick)
                .map(|a| a.arrival_us)
        })
        .collect();
    let mut agents: BTreeMap<u16, AgentClockStats> = scenario
        .vessels
        .iter()
        .map(|v| (v.id, AgentClockStats::default()))
        .collect();
    for record in &collected.records {
        for vessel in &record.late {
            agents.entry(vessel.get()).or_default().late += 1;
        }
        for row in &record.rows {
            let entry = agents.entry(row.vessel.get()).or_default();
            match row.input_source {
                InputSource::Held => entry.held += 1,
                InputSource::Zero => entry.zero += 1,
                InputSource::Fresh => {}
            }
        }
    }
    for timing in &collected.timings {
        for answer in &timing.answers {
            let entry = agents.entry(answer.vessel.get()).or_default();
            entry.answers += 1;
            if answer.computed {
                entry.computed += 1;
                entry.first_computed.get_or_insert_with(|| {
                    json!({ "tick": timing.tick, "measured_tick": answer.measured_tick,
                            "arrival_ms": ms(answer.arrival_us) })
                });
            }
        }
    }
    let late: u64 = agents.values().map(|a| a.late).sum();
    let vessel_ticks = collected.records.len() as u64 * scenario.vessels.len() as u64;
    let agents: Vec<Value> = agents
        .into_iter()
        .map(|(id, a)| {
            let own = scenario.clock.agent_clock(id);
            json!({
                "id": id,
                "offset_ms": own.offset_ms,
                "drift_ppm": own.drift_ppm,
                "jitter_ms": own.jitter_ms,
                "late_ticks": a.late,
                "held_ticks": a.held,
                "zero_ticks": a.zero,
                "answers": a.answers,
                "computed_answers": a.computed,
                "first_computed_answer": a.first_computed,
            })
        })
        .collect();
    json!({
        "mode": "realtime",
        "time_scale": scenario.clock.time_scale,
        "period_ms": scenario.sampling_period_s * 1000.0 / scenario.clock.time_scale,
        "ticks_timed": collected.timings.len(),
        "tick_lateness_ms": stats_ms(&lateness),
        "tick_woken_ms": stats_ms(&woken),
        "late_answers": {
            "count": late,
            "of": vessel_ticks,
            "percent": if vessel_ticks == 0 { 0.0 } else { 100.0 * late as f64 / vessel_ticks as f64 },
        },
        "own_answer_arrival_ms": stats_ms(&own_arrivals),
        "agents": agents,
    })
}
