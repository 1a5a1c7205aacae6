//! Chapter 6 metrics from the plant's log: spacing margin, applied and ancillary inputs, tube
//! errors, and the nominal error at the end (from the nominal states the agents handed the
//! plant, measured against the reference every process knows); `tube.csv` and the figures.

use std::path::Path;

use kind::{KindError, RunView, TrajectoryRecord};
use serde::Serialize;
use serde_json::{Map, Value};

use crate::figures::VesselSeries;
use crate::params::PlatoonSection;
use crate::profile::SpeedProfile;

/// The metrics the issue names, plus what they are checked against.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PlatoonMetrics {
    /// Smallest `x_{i-1} - x_i - d_safe` over every tick and follower (`+inf` for one vessel).
    pub min_spacing_margin_m: f64,
    /// Largest `|u|` the plant applied at any RK4 stage.
    pub max_abs_input_n: f64,
    /// Largest `|u - u_bar|` (the ancillary law's part).
    pub max_ancillary_input_n: f64,
    /// Largest `|x - x_bar|` and `|mu - mu_bar|` at the sub-step grid points.
    pub max_tube_error_x: f64,
    pub max_tube_error_v: f64,
    /// Largest `||z_bar_i||` at the end of the run.
    pub final_nominal_error: f64,
    /// Largest `abs(x_i - x_des_i)` of the actual vessels over the run (tracking, not tube).
    pub max_tracking_error_x: f64,
    /// Largest `e^x_max` assumed by `d_hat_safe` (0 for the baseline).
    pub tube_position_bound_m: f64,
    /// Vessels whose measured position tube error exceeded their `e^x_max`.
    pub tube_bound_exceeded_by: Vec<u16>,
    /// Ticks with a vessel the plant had no ancillary plan for.
    pub ticks_without_plan: u64,
}

/// The metrics, as `summary.json`'s `metrics` carries them beside the generic ones.
pub fn metrics(section: &PlatoonSection, run: &RunView<'_>) -> Map<String, Value> {
    match serde_json::to_value(platoon_metrics(section, run)) {
        Ok(Value::Object(map)) => map,
        _ => Map::new(),
    }
}

/// `tube.csv` into `dir` and Figures 6.2-6.4 into `dir/figures`.
pub fn write_files(
    section: &PlatoonSection,
    run: &RunView<'_>,
    dir: &Path,
) -> Result<(), KindError> {
    let path = dir.join("tube.csv");
    kind::write_csv(&path, &TUBE_HEADER, tube_rows(section, run))?;
    crate::figures::draw(dir, run, &figure_series(section, run));
    Ok(())
}

/// The vessel's place in the fleet's id order.
fn index_of(run: &RunView<'_>, vessel: u16) -> Option<usize> {
    run.fleet
        .vessels
        .binary_search_by_key(&vessel, |v| v.id)
        .ok()
}

/// The rows of each tick, in tick order.
fn ticks<'a>(run: &RunView<'a>) -> impl Iterator<Item = &'a [TrajectoryRecord]> {
    run.trajectories.chunk_by(|a, b| a.tick == b.tick)
}

/// Computes the metrics.
pub fn platoon_metrics(section: &PlatoonSection, run: &RunView<'_>) -> PlatoonMetrics {
    let vessels = run.fleet.vessels.len();
    let mut m = PlatoonMetrics {
        min_spacing_margin_m: f64::INFINITY,
        tube_position_bound_m: (0..vessels)
            .map(|i| section.tube_position_bound(i))
            .fold(0.0, f64::max),
        ..PlatoonMetrics::default()
    };
    let mut exceeded = std::collections::BTreeSet::new();
    let profile = SpeedProfile::of(&section.reference_speed);
    for rows in ticks(run) {
        let mut positions = vec![None; vessels];
        for row in rows {
            let Some(index) = index_of(run, row.vessel) else {
                continue;
            };
            positions[index] = row.state.first().copied();
            if let Some(&x) = row.state.first() {
                let x_des = desired(&profile, section.spacing_m, index, row.time_s)[0];
                m.max_tracking_error_x = m.max_tracking_error_x.max((x - x_des).abs());
            }
            let Some(summary) = &row.substeps else {
                m.ticks_without_plan += 1;
                m.max_abs_input_n = m.max_abs_input_n.max(max_abs(&row.input));
                continue;
            };
            m.max_abs_input_n = m.max_abs_input_n.max(summary.max_abs_input);
            m.max_ancillary_input_n = m.max_ancillary_input_n.max(summary.max_abs_feedback);
            let dev = &summary.max_abs_deviation;
            let (ex, ev) = (
                dev.first().copied().unwrap_or(0.0),
                dev.get(1).copied().unwrap_or(0.0),
            );
            m.max_tube_error_x = m.max_tube_error_x.max(ex);
            m.max_tube_error_v = m.max_tube_error_v.max(ev);
            if section.ancillary.is_some() && ex > section.tube_position_bound(index) {
                exceeded.insert(row.vessel);
            }
        }
        for pair in positions.windows(2) {
            if let [Some(ahead), Some(behind)] = pair {
                let margin = ahead - behind - section.safe_distance_m;
                m.min_spacing_margin_m = m.min_spacing_margin_m.min(margin);
            }
        }
    }
    m.tube_bound_exceeded_by = exceeded.into_iter().collect();
    m.final_nominal_error = final_nominal_error(section, run);
    m
}

/// `||q_bar_i(t_end) - q_des_i(t_end)||`, largest over the vessels.
fn final_nominal_error(section: &PlatoonSection, run: &RunView<'_>) -> f64 {
    let Some(last) = ticks(run).last() else {
        return 0.0;
    };
    let Some(t_end) = last.first().map(|r| r.time_s + run.fleet.sampling_period_s) else {
        return 0.0;
    };
    let profile = SpeedProfile::of(&section.reference_speed);
    last.iter()
        .filter_map(|row| {
            let index = index_of(run, row.vessel)?;
            let nominal = &row.substeps.as_ref()?.nominal_end;
            let desired = desired(&profile, section.spacing_m, index, t_end);
            Some((nominal[0] - desired[0]).hypot(nominal[1] - desired[1]))
        })
        .fold(0.0, f64::max)
}

/// `q_des(t)` of the member at `index` (thesis (6.3)).
pub fn desired(profile: &SpeedProfile, spacing_m: f64, index: usize, t: f64) -> [f64; 2] {
    [
        profile.position(t) - index as f64 * spacing_m,
        profile.speed(t),
    ]
}

fn max_abs(values: &[f64]) -> f64 {
    values.iter().map(|v| v.abs()).fold(0.0, f64::max)
}

/// `tube.csv`'s columns.
const TUBE_HEADER: [&str; 13] = [
    "tick",
    "time_s",
    "vessel",
    "x_bar",
    "v_bar",
    "z_bar_x",
    "z_bar_v",
    "u_bar",
    "u_mean",
    "max_abs_u",
    "max_abs_ancillary",
    "max_abs_e_x",
    "max_abs_e_v",
];

/// One row of `tube.csv`, by [`TUBE_HEADER`].
type TubeRow = (
    u64,
    f64,
    u16,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
);

/// `tube.csv`: per tick and vessel, the nominal state, the nominal error `z_bar`, the largest
/// tube errors and inputs seen over the tick.
fn tube_rows(section: &PlatoonSection, run: &RunView<'_>) -> Vec<TubeRow> {
    let profile = SpeedProfile::of(&section.reference_speed);
    let mut rows = Vec::new();
    for row in run.trajectories {
        let (Some(s), Some(index)) = (&row.substeps, index_of(run, row.vessel)) else {
            continue;
        };
        let d = desired(&profile, section.spacing_m, index, row.time_s);
        let n = &s.nominal_start;
        rows.push((
            row.tick,
            row.time_s,
            row.vessel,
            n[0],
            n[1],
            n[0] - d[0],
            n[1] - d[1],
            row.input.first().copied().unwrap_or(0.0),
            s.mean_input.first().copied().unwrap_or(0.0),
            s.max_abs_input,
            s.max_abs_feedback,
            s.max_abs_deviation[0],
            s.max_abs_deviation[1],
        ));
    }
    rows
}

/// The per-vessel series of Figures 6.2-6.4 (vessels in id order, ticks in order).
pub fn figure_series(section: &PlatoonSection, run: &RunView<'_>) -> Vec<VesselSeries> {
    let profile = SpeedProfile::of(&section.reference_speed);
    let mut series: Vec<VesselSeries> = run
        .fleet
        .vessels
        .iter()
        .enumerate()
        .map(|(i, v)| VesselSeries {
            label: format!("ASV {i} (vessel {})", v.id),
            tube_half_width: section.tube_position_bound(i),
            ..Default::default()
        })
        .collect();
    for row in run.trajectories {
        let Some(index) = index_of(run, row.vessel) else {
            continue;
        };
        let (Some(s), Some(out)) = (&row.substeps, series.get_mut(index)) else {
            continue;
        };
        let d = desired(&profile, section.spacing_m, index, row.time_s);
        let n = &s.nominal_start;
        out.time_s.push(row.time_s);
        out.position.push(row.state[0]);
        out.nominal_position.push(n[0]);
        out.nominal_error_x.push(n[0] - d[0]);
        out.nominal_error_v.push(n[1] - d[1]);
        out.tube_error_x.push(row.state[0] - n[0]);
        out.tube_error_v.push(row.state[1] - n[1]);
        out.input.push(s.mean_input.first().copied().unwrap_or(0.0));
    }
    series
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::plant_to_coordinator::SubstepSummary;

    fn scenario() -> scenario::Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ch6-platoon.toml");
        scenario::load(&path, &kinds::REGISTRY).expect("loads")
    }

    fn section(scenario: &scenario::Scenario) -> PlatoonSection {
        let plugged = &scenario.controller;
        kind::decode_params(&plugged.params).expect("a platoon section")
    }

    fn row(
        (tick, id): (u64, u16),
        state: [f64; 2],
        nominal: [f64; 2],
        dev_x: f64,
        u_max: f64,
    ) -> TrajectoryRecord {
        TrajectoryRecord {
            tick,
            time_s: tick as f64 * 0.1,
            vessel: id,
            state: state.to_vec(),
            input: vec![1.0],
            disturbance: vec![0.0, 0.0],
            substeps: Some(SubstepSummary {
                nominal_start: nominal.to_vec(),
                nominal_end: nominal.to_vec(),
                max_abs_input: u_max,
                max_abs_feedback: u_max - 1.0,
                mean_input: vec![1.0],
                max_abs_deviation: vec![dev_x, 0.01],
            }),
        }
    }

    #[test]
    fn metrics_by_hand() {
        let scenario = scenario();
        let fleet = scenario.fleet();
        // Two of the seven vessels logged: 1 at x = 0, 2 at x = -1.2 (margin -1.2 + ... = 0.7).
        let rows = [
            row((0, 1), [0.0, 1.0], [0.0, 1.0], 0.05, 20.0),
            row((0, 2), [-1.2, 1.0], [-2.5, 1.0], 0.2, 31.0),
            row((1, 1), [0.1, 1.0], [0.1, 1.0], 0.01, 25.0),
            row((1, 2), [-2.4, 1.0], [-2.4, 1.0], 0.01, 22.0),
        ];
        let run = RunView {
            name: "by-hand",
            fleet: &fleet,
            trajectories: &rows,
            steps: &[],
            diagnostics: &[],
            ticks: 2,
            trajectories_sent: 0,
            plant_stopped: None,
        };
        let m = platoon_metrics(&section(&scenario), &run);
        assert!((m.min_spacing_margin_m - 0.7).abs() < 1e-12, "{m:?}");
        assert_eq!(m.max_abs_input_n, 31.0);
        assert_eq!(m.max_ancillary_input_n, 30.0);
        assert_eq!(m.max_tube_error_x, 0.2);
        assert_eq!(m.max_tube_error_v, 0.01);
        // Vessel 2's 0.2 m exceeds its 0.15 m tube.
        assert_eq!(m.tube_bound_exceeded_by, vec![2]);
        assert_eq!(m.tube_position_bound_m, 0.15);
        // At t = 0.2 the reference is at 0.2 m: vessel 1's nominal end 0.1 m is 0.1 behind;
        // vessel 2's (-2.4) is 0.1 behind -2.3.
        assert!((m.final_nominal_error - 0.1).abs() < 1e-12, "{m:?}");
        // Vessel 2 at tick 0 is 1.3 m ahead of its place.
        assert!((m.max_tracking_error_x - 1.3).abs() < 1e-12, "{m:?}");
    }
}
