//! Chapter 6 metrics from the plant's log: spacing margin, applied and ancillary inputs, tube
//! errors, and the nominal error at the end (from the nominal states the agents handed the
//! plant, measured against the reference every process knows).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use msgs::plant_to_coordinator::TickRecord;
use msgs::tube_platoon::SpeedProfile;
use scenario::{Scenario, TubePlatoonSpec};
use serde::Serialize;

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

/// The reference of the platoon as the agents use it.
pub fn speed_profile(spec: &TubePlatoonSpec) -> SpeedProfile {
    SpeedProfile {
        breakpoints: spec.reference_speed.clone(),
    }
}

/// Computes the metrics; `None` when the scenario is not a platoon.
pub fn platoon_metrics(scenario: &Scenario, records: &[TickRecord]) -> Option<PlatoonMetrics> {
    let scenario::ControllerSpec::TubePlatoon(spec) = &scenario.controller else {
        return None;
    };
    let order: BTreeMap<u16, usize> = scenario
        .vessels
        .iter()
        .enumerate()
        .map(|(i, v)| (v.id, i))
        .collect();
    let tube_bound = |index: usize| {
        spec.ancillary
            .as_ref()
            .and_then(|a| a.get(index))
            .map_or(0.0, |g| g.tube_position_bound)
    };
    let mut m = PlatoonMetrics {
        min_spacing_margin_m: f64::INFINITY,
        tube_position_bound_m: (0..order.len()).map(tube_bound).fold(0.0, f64::max),
        ..PlatoonMetrics::default()
    };
    let mut exceeded = std::collections::BTreeSet::new();
    let profile = speed_profile(spec);
    for record in records {
        let mut positions = vec![None; order.len()];
        for row in &record.rows {
            let Some(&index) = order.get(&row.vessel.get()) else {
                continue;
            };
            positions[index] = row.state.first().copied();
            if let Some(&x) = row.state.first() {
                let x_des = desired(&profile, spec.spacing_m, index, record.time_s)[0];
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
            if spec.ancillary.is_some() && ex > tube_bound(index) {
                exceeded.insert(row.vessel.get());
            }
        }
        for pair in positions.windows(2) {
            if let [Some(ahead), Some(behind)] = pair {
                let margin = ahead - behind - spec.safe_distance_m;
                m.min_spacing_margin_m = m.min_spacing_margin_m.min(margin);
            }
        }
    }
    m.tube_bound_exceeded_by = exceeded.into_iter().collect();
    m.final_nominal_error = final_nominal_error(scenario, spec, records, &order);
    Some(m)
}

/// `||q_bar_i(t_end) - q_des_i(t_end)||`, largest over the vessels.
fn final_nominal_error(
    scenario: &Scenario,
    spec: &TubePlatoonSpec,
    records: &[TickRecord],
    order: &BTreeMap<u16, usize>,
) -> f64 {
    let Some(last) = records.iter().max_by_key(|r| r.tick) else {
        return 0.0;
    };
    let t_end = last.time_s + scenario.sampling_period_s;
    let profile = speed_profile(spec);
    last.rows
        .iter()
        .filter_map(|row| {
            let index = *order.get(&row.vessel.get())?;
            let nominal = &row.substeps.as_ref()?.nominal_end;
            let desired = desired(&profile, spec.spacing_m, index, t_end);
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

/// `tube.csv`: per tick and vessel, the nominal state, the nominal error `z_bar`, the largest
/// tube errors and inputs seen over the tick.
pub fn tube_csv(scenario: &Scenario, records: &[TickRecord]) -> Option<String> {
    let scenario::ControllerSpec::TubePlatoon(spec) = &scenario.controller else {
        return None;
    };
    let profile = speed_profile(spec);
    let mut out = String::from(
        "tick,time_s,vessel,x_bar,v_bar,z_bar_x,z_bar_v,u_bar,u_mean,max_abs_u,max_abs_ancillary,max_abs_e_x,max_abs_e_v\n",
    );
    let mut sorted: Vec<&TickRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.tick);
    for record in sorted {
        let mut rows: Vec<_> = record.rows.iter().collect();
        rows.sort_by_key(|r| r.vessel);
        for row in rows {
            let (Some(s), Some(index)) = (
                &row.substeps,
                scenario
                    .vessels
                    .iter()
                    .position(|v| v.id == row.vessel.get()),
            ) else {
                continue;
            };
            let d = desired(&profile, spec.spacing_m, index, record.time_s);
            let n = &s.nominal_start;
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                record.tick,
                record.time_s,
                row.vessel,
                n[0],
                n[1],
                n[0] - d[0],
                n[1] - d[1],
                row.input.first().copied().unwrap_or(0.0),
                s.mean_input,
                s.max_abs_input,
                s.max_abs_feedback,
                s.max_abs_deviation[0],
                s.max_abs_deviation[1],
            );
        }
    }
    Some(out)
}

/// The per-vessel series of Figures 6.2-6.4 (vessels in id order, ticks in order).
pub fn figure_series(
    scenario: &Scenario,
    records: &[TickRecord],
) -> Option<Vec<crate::figures::platoon::VesselSeries>> {
    let scenario::ControllerSpec::TubePlatoon(spec) = &scenario.controller else {
        return None;
    };
    let profile = speed_profile(spec);
    let mut series: Vec<crate::figures::platoon::VesselSeries> = scenario
        .vessels
        .iter()
        .enumerate()
        .map(|(i, v)| crate::figures::platoon::VesselSeries {
            label: format!("ASV {i} (vessel {})", v.id),
            tube_half_width: spec
                .ancillary
                .as_ref()
                .and_then(|a| a.get(i))
                .map_or(0.0, |g| g.tube_position_bound),
            ..Default::default()
        })
        .collect();
    let mut sorted: Vec<&TickRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.tick);
    for record in sorted {
        for row in &record.rows {
            let Some(index) = scenario
                .vessels
                .iter()
                .position(|v| v.id == row.vessel.get())
            else {
                continue;
            };
            let (Some(s), Some(out)) = (&row.substeps, series.get_mut(index)) else {
                continue;
            };
            let d = desired(&profile, spec.spacing_m, index, record.time_s);
            let n = &s.nominal_start;
            out.time_s.push(record.time_s);
            out.position.push(row.state[0]);
            out.nominal_position.push(n[0]);
            out.nominal_error_x.push(n[0] - d[0]);
            out.nominal_error_v.push(n[1] - d[1]);
            out.tube_error_x.push(row.state[0] - n[0]);
            out.tube_error_v.push(row.state[1] - n[1]);
            out.input.push(s.mean_input);
        }
    }
    Some(series)
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::plant_to_coordinator::{InputSource, VesselRow};
    use msgs::tube_platoon::SubstepSummary;
    use msgs::VesselId;

    fn scenario() -> Scenario {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/ch6-platoon.toml");
        scenario::load(&path, &kinds::REGISTRY).expect("loads")
    }

    fn row(id: u16, state: [f64; 2], nominal: [f64; 2], dev_x: f64, u_max: f64) -> VesselRow {
        VesselRow {
            vessel: VesselId::new(u64::from(id)).expect("id"),
            state: state.to_vec(),
            input: vec![1.0],
            disturbance: vec![0.0, 0.0],
            input_source: InputSource::Fresh,
            substeps: Some(SubstepSummary {
                nominal_start: nominal.to_vec(),
                nominal_end: nominal.to_vec(),
                max_abs_input: u_max,
                max_abs_feedback: u_max - 1.0,
                mean_input: 1.0,
                max_abs_deviation: vec![dev_x, 0.01],
            }),
        }
    }

    #[test]
    fn metrics_by_hand() {
        let scenario = scenario();
        // Two of the seven vessels logged: 1 at x = 0, 2 at x = -1.2 (margin -1.2 + ... = 0.7).
        let records = vec![
            TickRecord {
                tick: 0,
                time_s: 0.0,
                rows: vec![
                    row(1, [0.0, 1.0], [0.0, 1.0], 0.05, 20.0),
                    row(2, [-1.2, 1.0], [-2.5, 1.0], 0.2, 31.0),
                ],
                late: vec![],
            },
            TickRecord {
                tick: 1,
                time_s: 0.1,
                rows: vec![
                    row(1, [0.1, 1.0], [0.1, 1.0], 0.01, 25.0),
                    row(2, [-2.4, 1.0], [-2.4, 1.0], 0.01, 22.0),
                ],
                late: vec![],
            },
        ];
        let m = platoon_metrics(&scenario, &records).expect("a platoon");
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
