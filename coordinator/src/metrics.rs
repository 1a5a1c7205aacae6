//! Scalar metrics computed from a finished run's plant log.
//!
//! Everything here is a pure function over in-memory records so that the
//! numbers every run reports (input-bound usage, solver latency) can be
//! unit-tested by hand and recomputed offline from a saved log without
//! re-running the fleet. A kind's own metrics are its crate's.

pub use kind::run::TrajectoryRecord;

/// Largest `|u_k|` over every input component of every row; 0 for no inputs.
///
/// A NaN input is returned as NaN instead of being skipped, so that a
/// broken solver output cannot make a bound check pass.
pub fn max_abs_input(records: &[TrajectoryRecord]) -> f64 {
    records
        .iter()
        .map(applied_max_abs_input)
        .fold(0.0, nan_propagating_max)
}

/// The largest `|u|` the plant applied over a row's tick: the logged input, or when an
/// ancillary law ran, the largest it applied at any stage (the row's input is then the nominal
/// `u_bar`, and the bound is about what reached the vessel).
fn applied_max_abs_input(record: &TrajectoryRecord) -> f64 {
    match &record.substeps {
        Some(summary) => summary.max_abs_input,
        None => record
            .input
            .iter()
            .map(|u| u.abs())
            .fold(0.0, nan_propagating_max),
    }
}

/// Largest `||u||_inf / u_max` over all rows: above 1 means the input bound
/// was violated. `u_max` should be positive; the ratio is a plain division.
pub fn max_input_ratio(records: &[TrajectoryRecord], u_max: f64) -> f64 {
    // max over rows of (max over components) / u_max == (global max) / u_max
    max_abs_input(records) / u_max
}

/// `max` that lets a NaN win, unlike `f64::max` which hides it.
fn nan_propagating_max(acc: f64, x: f64) -> f64 {
    if acc.is_nan() || x.is_nan() {
        f64::NAN
    } else {
        acc.max(x)
    }
}

pub use kind::run::{solve_time_stats, SolveTimeStats};

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(tick: u64, vessel: u16, state: Vec<f64>, input: Vec<f64>) -> TrajectoryRecord {
        TrajectoryRecord {
            tick,
            time_s: tick as f64 * 0.1,
            vessel,
            state,
            input,
            disturbance: vec![],
            substeps: None,
        }
    }

    #[test]
    fn max_abs_input_takes_largest_magnitude_component() {
        let records = [
            rec(0, 1, vec![], vec![0.5, -2.5]),
            rec(0, 2, vec![], vec![1.0]),
            rec(1, 1, vec![], vec![]),
        ];
        assert_eq!(max_abs_input(&records), 2.5);
        assert_eq!(max_abs_input(&[]), 0.0);
    }

    #[test]
    fn max_abs_input_propagates_nan() {
        let records = [rec(0, 1, vec![], vec![f64::NAN, 1.0])];
        assert!(max_abs_input(&records).is_nan());
    }

    #[test]
    fn max_input_ratio_is_inf_norm_over_bound() {
        let records = [
            rec(0, 1, vec![], vec![0.5, -1.5]),
            rec(0, 2, vec![], vec![1.0]),
        ];
        assert_eq!(max_input_ratio(&records, 2.0), 0.75);
        assert_eq!(max_input_ratio(&records, 1.0), 1.5);
    }

    #[test]
    fn solve_time_stats_use_nearest_rank() {
        let samples: Vec<u64> = (1..=100).rev().collect();
        let stats = solve_time_stats(&samples);
        assert_eq!(
            stats,
            SolveTimeStats {
                median: 50,
                p99: 99,
                max: 100
            }
        );
        // n = 4: median rank ceil(2) = 2, p99 rank ceil(3.96) = 4.
        let stats = solve_time_stats(&[40, 10, 30, 20]);
        assert_eq!((stats.median, stats.p99, stats.max), (20, 40, 40));
        // n = 1: every percentile is the single sample.
        let stats = solve_time_stats(&[7]);
        assert_eq!((stats.median, stats.p99, stats.max), (7, 7, 7));
    }

    #[test]
    fn solve_time_stats_of_nothing_are_zero() {
        assert_eq!(solve_time_stats(&[]), SolveTimeStats::default());
    }

    #[test]
    fn solve_time_stats_serialize_with_field_names() {
        let json = serde_json::to_string(&solve_time_stats(&[3])).unwrap();
        assert_eq!(json, r#"{"median":3,"p99":3,"max":3}"#);
    }
}
