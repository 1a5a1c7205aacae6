//! Chapter 3 metrics (thesis Section 3.5 and Table 3.1), pure functions over the plant log and
//! the agents' step reports, so they can be checked by hand and recomputed offline.
//!
//! Time range: the plant logs the state at the start of every tick it ran and the input applied
//! over that tick, ticks `0 .. ticks - 1` (50 ticks for `T_sim` = 15 s at T = 0.3 s). The sums
//! of `J_i` run over exactly those samples, `t = 0, T, ..., T_sim - T`: the state at `T_sim`
//! itself has no input applied after it and is not in the log. `mu_final` and `psi_final` are
//! the values at the last logged tick.

use std::collections::BTreeMap;

use msgs::agent_to_coordinator::StepReport;
use nalgebra::DMatrix;
use serde_json::{json, Value};

use kind::{Fleet, TrajectoryRecord};

/// The weights of the stage cost that the index `J` uses (`Q_i`, `Q_ij`, `R_i`).
#[derive(Debug, Clone, PartialEq)]
pub struct CostWeights {
    pub state_q: DMatrix<f64>,
    pub coupling_q: DMatrix<f64>,
    pub input_r: DMatrix<f64>,
}

/// `mu(t)` and `psi(t)` of Section 3.5 at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuPsi {
    pub tick: u64,
    pub time_s: f64,
    /// `mu(t) = sum_i ||x_i(t)||^2_Q / M`: average stabilisation error.
    pub mu: f64,
    /// `psi(t) = sum_i sum_{j in N_i} ||x_i(t) - x_j(t)||^2_Qij / M`: difference among agents.
    pub psi: f64,
    /// `sum_i ||u_i(t)||^2_R / M`, the input part of `J_bar` at this tick.
    pub input: f64,
}

/// `v' W v`; 0 when the shapes do not agree (a malformed row is not a cost).
pub fn weighted_square(v: &[f64], w: &DMatrix<f64>) -> f64 {
    if w.nrows() != v.len() || w.ncols() != v.len() {
        return 0.0;
    }
    let mut sum = 0.0;
    for (i, vi) in v.iter().enumerate() {
        for (j, vj) in v.iter().enumerate() {
            sum += vi * w[(i, j)] * vj;
        }
    }
    sum
}

fn difference(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// `mu`, `psi` and the input term per logged tick, ticks ascending. `M` is the fleet size
/// (every agent, also one without neighbours). A neighbour missing from a tick's log
/// contributes nothing to that tick.
pub fn mu_psi_series(
    records: &[TrajectoryRecord],
    fleet: &Fleet,
    weights: &CostWeights,
) -> Vec<MuPsi> {
    let fleet_size = fleet.vessels.len().max(1) as f64;
    let mut by_tick: BTreeMap<u64, BTreeMap<u16, &TrajectoryRecord>> = BTreeMap::new();
    for record in records {
        by_tick
            .entry(record.tick)
            .or_default()
            .insert(record.vessel, record);
    }
    by_tick
        .into_iter()
        .map(|(tick, rows)| {
            let (mut mu, mut psi, mut input) = (0.0, 0.0, 0.0);
            for (id, row) in &rows {
                mu += weighted_square(&row.state, &weights.state_q);
                input += weighted_square(&row.input, &weights.input_r);
                let neighbours = fleet
                    .vessel(*id)
                    .map_or(&[][..], |v| v.neighbours.as_slice());
                for (j, _) in neighbours {
                    if let Some(other) = rows.get(j) {
                        let gap = difference(&row.state, &other.state);
                        psi += weighted_square(&gap, &weights.coupling_q);
                    }
                }
            }
            let time_s = rows.values().next().map_or(0.0, |r| r.time_s);
            MuPsi {
                tick,
                time_s,
                mu: mu / fleet_size,
                psi: psi / fleet_size,
                input: input / fleet_size,
            }
        })
        .collect()
}

/// `J_bar = sum_i J_i / M` with `J_i = sum_t ||x_i||^2_Q + sum_j ||x_i - x_j||^2_Qij +
/// ||u_i||^2_R` (under Table 3.1): the sum over the logged ticks of `mu + psi + input`.
pub fn performance_index(series: &[MuPsi]) -> f64 {
    series.iter().map(|p| p.mu + p.psi + p.input).sum()
}

/// Triggers (ticks at which the agent computed) of every agent, ticks ascending.
pub fn trigger_ticks(steps: &[StepReport]) -> BTreeMap<u16, Vec<u64>> {
    let mut triggers: BTreeMap<u16, Vec<u64>> = BTreeMap::new();
    for step in steps {
        let ticks = triggers.entry(step.agent.get()).or_default();
        if step.triggered {
            ticks.push(step.tick);
        }
    }
    for ticks in triggers.values_mut() {
        ticks.sort_unstable();
    }
    triggers
}

/// `T_bar = sum_i T_sim / (M s_i)`, `s_i` the triggers of agent `i` over `T_sim`. `None` when
/// an agent never triggered (its sampling time is unbounded) or there are no agents.
pub fn average_sampling_time_s(triggers: &BTreeMap<u16, Vec<u64>>, sim_time_s: f64) -> Option<f64> {
    if triggers.is_empty() || triggers.values().any(Vec::is_empty) {
        return None;
    }
    let fleet_size = triggers.len() as f64;
    Some(
        triggers
            .values()
            .map(|ticks| sim_time_s / (fleet_size * ticks.len() as f64))
            .sum(),
    )
}

/// Rows from tick 1 on whose position `|x_1|` exceeds `position_max` (THESIS-NOTES 2: agent 3
/// starts outside the bound, so tick 0 is not held against the controller). A non-finite
/// position counts as a violation.
pub fn position_violations(records: &[TrajectoryRecord], position_max: f64) -> usize {
    records
        .iter()
        .filter(|r| r.tick >= 1)
        .filter(|r| {
            r.state
                .first()
                .is_some_and(|x| !x.is_finite() || x.abs() > position_max)
        })
        .count()
}

/// The Chapter 3 entries of `summary.json`'s `metrics`: only numbers fixed by the scenario and
/// the seed (no timing).
pub fn metrics_json(
    series: &[MuPsi],
    steps: &[StepReport],
    sim_time_s: f64,
    broadcasts: u64,
) -> Value {
    let triggers = trigger_ticks(steps);
    let total_triggers: usize = triggers.values().map(Vec::len).sum();
    let consistency = steps
        .iter()
        .filter(|s| s.triggered && s.consistency_active)
        .count();
    let last = series.last();
    json!({
        "performance_index": performance_index(series),
        "performance_index_ticks": series.len(),
        "average_sampling_time_s": average_sampling_time_s(&triggers, sim_time_s),
        "sim_time_s": sim_time_s,
        "triggers": total_triggers,
        "broadcasts": broadcasts,
        "mu_final": last.map(|p| p.mu),
        "psi_final": last.map(|p| p.psi),
        "consistency_active_triggers": consistency,
    })
}

/// `mu_psi.csv`'s columns and the rows of `series`.
pub const MU_PSI_HEADER: [&str; 4] = ["tick", "time_s", "mu", "psi"];

pub fn mu_psi_rows(series: &[MuPsi]) -> impl Iterator<Item = (u64, f64, f64, f64)> + '_ {
    series.iter().map(|p| (p.tick, p.time_s, p.mu, p.psi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::agent_to_coordinator::SolveStatus;
    use msgs::VesselId;

    fn rec(tick: u64, vessel: u16, state: [f64; 2], u: f64) -> TrajectoryRecord {
        TrajectoryRecord {
            tick,
            time_s: tick as f64 * 0.3,
            vessel,
            state: state.to_vec(),
            input: vec![u],
            disturbance: vec![0.0, 0.0],
            substeps: None,
        }
    }

    fn weights() -> CostWeights {
        CostWeights {
            state_q: DMatrix::from_row_slice(2, 2, &[0.6, 0.0, 0.0, 0.6]),
            coupling_q: DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.5]),
            input_r: DMatrix::from_element(1, 1, 1.0),
        }
    }

    /// 1 <- 2 (N_1 = {2}), agent 2 has no neighbours: a digraph edge counts one way only.
    fn digraph() -> Fleet {
        let vessel = |id, neighbours| kind::FleetVessel {
            id,
            file_index: 0,
            model_vessel: Vec::new(),
            initial_state: vec![0.0, 0.0],
            neighbours,
        };
        Fleet {
            model: "oscillator".into(),
            model_params: Vec::new(),
            state_dim: 2,
            input_dim: 1,
            sampling_period_s: 0.3,
            duration_ticks: 2,
            input_bound_inf: 4.0,
            vessels: vec![vessel(1, vec![(2, 1.0)]), vessel(2, vec![])],
            links: Vec::new(),
        }
    }

    fn step(agent: u16, tick: u64, triggered: bool, consistency: bool) -> StepReport {
        StepReport {
            agent: VesselId::new(u64::from(agent)).expect("valid id"),
            tick,
            triggered,
            solve_time_us: 0,
            status: if triggered {
                SolveStatus::Solved
            } else {
                SolveStatus::Skipped
            },
            cost: 0.0,
            fallback: None,
            hold_ticks: u32::from(triggered),
            consistency_active: consistency,
            budget_missed: false,
        }
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn weighted_square_uses_the_off_diagonal_terms() {
        let p = DMatrix::from_row_slice(2, 2, &[8.05, 2.9, 2.9, 3.48]);
        // 8.05 + 2 * 2.9 * 1 * (-2) + 3.48 * 4 = 8.05 - 11.6 + 13.92
        close(weighted_square(&[1.0, -2.0], &p), 10.37);
        assert_eq!(weighted_square(&[1.0], &p), 0.0);
    }

    #[test]
    fn mu_psi_and_j_by_hand() {
        let records = [
            rec(0, 1, [1.0, 2.0], 1.0),
            rec(0, 2, [0.0, 1.0], -2.0),
            rec(1, 1, [0.5, 0.0], 0.0),
            rec(1, 2, [0.0, 0.0], 0.5),
        ];
        let series = mu_psi_series(&records, &digraph(), &weights());
        // tick 0: ||x1||^2_Q = 0.6 * 5 = 3, ||x2||^2_Q = 0.6; mu = 3.6 / 2 = 1.8.
        // psi: only 1 <- 2: x1 - x2 = [1, 1], 0.5 * 2 = 1; psi = 1 / 2 = 0.5.
        // input: (1 + 4) / 2 = 2.5.
        close(series[0].mu, 1.8);
        close(series[0].psi, 0.5);
        close(series[0].input, 2.5);
        // tick 1: mu = 0.6 * 0.25 / 2 = 0.075, psi = 0.5 * 0.25 / 2 = 0.0625, input = 0.125.
        close(series[1].mu, 0.075);
        close(series[1].psi, 0.0625);
        close(series[1].input, 0.125);
        close(series[1].time_s, 0.3);
        // J_1 = (3 + 1 + 1) + (0.15 + 0.125 + 0) = 5.275; J_2 = (0.6 + 4) + (0 + 0.25) = 4.85;
        // J_bar = 10.125 / 2.
        close(performance_index(&series), 5.0625);
        let rows: Vec<_> = mu_psi_rows(&series).collect();
        assert_eq!(rows[1].0, 1);
        close(rows[1].2, 0.075);
    }

    #[test]
    fn missing_neighbour_row_adds_no_coupling() {
        let records = [rec(0, 1, [1.0, 0.0], 0.0)];
        let series = mu_psi_series(&records, &digraph(), &weights());
        close(series[0].psi, 0.0);
        // M stays the fleet size (2), not the rows logged.
        close(series[0].mu, 0.3);
    }

    #[test]
    fn average_sampling_time_is_the_mean_of_per_agent_intervals() {
        // 50 ticks of 0.3 s: agent 1 triggers 50 times (0.3 s), agent 2 25 times (0.6 s).
        let mut steps: Vec<StepReport> = (0..50).map(|t| step(1, t, true, false)).collect();
        steps.extend((0..50).map(|t| step(2, t, t % 2 == 0, false)));
        let triggers = trigger_ticks(&steps);
        assert_eq!(triggers[&2].len(), 25);
        close(
            average_sampling_time_s(&triggers, 15.0).expect("both triggered"),
            0.45,
        );
        let never = BTreeMap::from([(1, vec![0]), (2, vec![])]);
        assert_eq!(average_sampling_time_s(&never, 15.0), None);
    }

    #[test]
    fn position_violations_skip_tick_zero_and_count_nan() {
        let records = [
            rec(0, 3, [-2.0, 0.5], 0.0),
            rec(1, 3, [-1.95, 0.5], 0.0),
            rec(2, 3, [1.96, 0.5], 0.0),
            rec(3, 3, [f64::NAN, 0.5], 0.0),
        ];
        assert_eq!(position_violations(&records, 1.95), 2);
    }

    #[test]
    fn metrics_json_counts_triggers_consistency_and_finals() {
        let records = [rec(0, 1, [1.0, 0.0], 0.0), rec(0, 2, [0.0, 0.0], 0.0)];
        let series = mu_psi_series(&records, &digraph(), &weights());
        let steps = [
            step(1, 0, true, true),
            step(1, 1, false, false),
            step(2, 0, true, false),
            step(2, 1, true, true),
        ];
        let m = metrics_json(&series, &steps, 0.6, 3);
        assert_eq!(m["triggers"], 3);
        assert_eq!(m["consistency_active_triggers"], 2);
        assert_eq!(m["broadcasts"], 3);
        // (0.6 / (2 * 1)) + (0.6 / (2 * 2)) = 0.45
        close(m["average_sampling_time_s"].as_f64().expect("number"), 0.45);
        close(m["mu_final"].as_f64().expect("number"), 0.3);
        close(m["psi_final"].as_f64().expect("number"), 0.25);
    }
}
