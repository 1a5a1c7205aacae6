//! Scalar metrics computed from a finished run's plant log.
//!
//! Everything here is a pure function over in-memory records so that the
//! numbers reported for a scenario (thesis chapter 4: disagreement, settling,
//! input-bound usage, solver latency) can be unit-tested by hand and
//! recomputed offline from a saved log without re-running the fleet.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

pub use kind::run::TrajectoryRecord;

/// Communication graph of the fleet.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Graph {
    /// vessel -> `[(neighbour, weight a_ij)]`.
    pub neighbours: BTreeMap<u16, Vec<(u16, f64)>>,
}

impl Graph {
    /// Fleet size M: every vessel named in the graph, as a key or a neighbour.
    ///
    /// Counting neighbours too keeps M right for directed graphs where a
    /// leader has no in-neighbours and so may be absent from the keys.
    pub fn vessel_count(&self) -> usize {
        let mut ids: BTreeSet<u16> = self.neighbours.keys().copied().collect();
        ids.extend(self.neighbours.values().flatten().map(|(j, _)| *j));
        ids.len()
    }
}

/// Disagreement `D(t) = (1/M) sum_i sum_{j in N_i} a_ij ||x_i(t) - x_j(t)||_2`
/// (thesis section 4.6), one value per tick, ticks ascending.
///
/// M is the fleet size from the graph ([`Graph::vessel_count`]), not the
/// number of vessels logged at that tick, so a dropped record cannot inflate
/// the average. An edge whose endpoints are not both logged at a tick (or
/// whose state vectors differ in length) is skipped; a tick at which no edge
/// could be evaluated is left out of the series rather than reported as 0,
/// because 0 would read as "consensus reached". If a (tick, vessel) pair is
/// logged twice, the later row wins.
pub fn disagreement_series(records: &[TrajectoryRecord], graph: &Graph) -> Vec<(u64, f64)> {
    let fleet_size = graph.vessel_count();
    if fleet_size == 0 {
        return Vec::new();
    }
    states_by_tick(records)
        .into_iter()
        .filter_map(|(tick, states)| {
            weighted_edge_sum(&states, graph).map(|sum| (tick, sum / fleet_size as f64))
        })
        .collect()
}

/// Groups state vectors by tick then vessel, in ascending tick order.
fn states_by_tick(records: &[TrajectoryRecord]) -> BTreeMap<u64, BTreeMap<u16, &[f64]>> {
    let mut by_tick: BTreeMap<u64, BTreeMap<u16, &[f64]>> = BTreeMap::new();
    for rec in records {
        by_tick
            .entry(rec.tick)
            .or_default()
            .insert(rec.vessel, rec.state.as_slice());
    }
    by_tick
}

/// `sum_i sum_{j in N_i} a_ij ||x_i - x_j||`, or `None` if no edge had both
/// endpoints present at this tick.
fn weighted_edge_sum(states: &BTreeMap<u16, &[f64]>, graph: &Graph) -> Option<f64> {
    let mut sum = 0.0;
    let mut evaluated = false;
    for (i, edges) in &graph.neighbours {
        let Some(xi) = states.get(i) else { continue };
        for (j, weight) in edges {
            let Some(xj) = states.get(j) else { continue };
            if let Some(dist) = euclidean_distance(xi, xj) {
                sum += weight * dist;
                evaluated = true;
            }
        }
    }
    evaluated.then_some(sum)
}

/// `||a - b||_2`, or `None` when the vectors are not comparable.
fn euclidean_distance(a: &[f64], b: &[f64]) -> Option<f64> {
    (a.len() == b.len()).then(|| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    })
}

/// Settling tick: the first tick from which the series stays strictly below
/// `level` through its last sample; `None` if the last sample is not below.
///
/// This is deliberately "stays below", not "first crosses below": a protocol
/// that dips under the level and then oscillates back above has not settled.
/// `series` must be in ascending tick order (as [`disagreement_series`]
/// returns it). A NaN sample counts as not below.
pub fn first_tick_staying_below(series: &[(u64, f64)], level: f64) -> Option<u64> {
    let is_below = |v: f64| v < level;
    let first_below = match series.iter().rposition(|&(_, v)| !is_below(v)) {
        Some(last_not_below) => last_not_below + 1,
        None => 0,
    };
    series.get(first_below).map(|&(tick, _)| tick)
}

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

    fn graph(edges: &[(u16, u16, f64)]) -> Graph {
        let mut neighbours: BTreeMap<u16, Vec<(u16, f64)>> = BTreeMap::new();
        for &(i, j, w) in edges {
            neighbours.entry(i).or_default().push((j, w));
        }
        Graph { neighbours }
    }

    fn assert_close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn two_vessels_one_apart_give_disagreement_one() {
        let g = graph(&[(1, 2, 1.0), (2, 1, 1.0)]);
        let records = [
            rec(0, 1, vec![0.0, 0.0], vec![]),
            rec(0, 2, vec![1.0, 0.0], vec![]),
        ];
        assert_eq!(disagreement_series(&records, &g), vec![(0, 1.0)]);
    }

    #[test]
    fn disagreement_uses_weights_euclidean_norm_and_fleet_size() {
        // Path 1-2-3, weights 2 on (1,2) and 0.5 on (2,3), both directions.
        let g = graph(&[(1, 2, 2.0), (2, 1, 2.0), (2, 3, 0.5), (3, 2, 0.5)]);
        let records = [
            rec(0, 1, vec![0.0, 0.0], vec![]),
            rec(0, 2, vec![3.0, 4.0], vec![]), // ||x1-x2|| = 5
            rec(0, 3, vec![3.0, 6.0], vec![]), // ||x2-x3|| = 2
        ];
        // (2*5 + 2*5 + 0.5*2 + 0.5*2) / 3 = 22 / 3
        let d = disagreement_series(&records, &g);
        assert_eq!(d.len(), 1);
        assert_close(d[0].1, 22.0 / 3.0);
    }

    #[test]
    fn disagreement_is_sorted_by_tick_and_zero_at_consensus() {
        let g = graph(&[(1, 2, 1.0), (2, 1, 1.0)]);
        let records = [
            rec(1, 1, vec![5.0], vec![]),
            rec(1, 2, vec![5.0], vec![]),
            rec(0, 2, vec![2.0], vec![]),
            rec(0, 1, vec![0.0], vec![]),
        ];
        assert_eq!(disagreement_series(&records, &g), vec![(0, 2.0), (1, 0.0)]);
    }

    #[test]
    fn disagreement_skips_missing_vessels_and_empty_ticks() {
        let g = graph(&[(1, 2, 1.0), (2, 1, 1.0), (2, 3, 1.0), (3, 2, 1.0)]);
        let records = [
            // tick 0: vessel 3 missing -> only edges 1<->2 count, M stays 3
            rec(0, 1, vec![0.0], vec![]),
            rec(0, 2, vec![3.0], vec![]),
            // tick 1: only vessel 1 logged -> no edge, tick omitted
            rec(1, 1, vec![0.0], vec![]),
            // tick 2: mismatched state length between 2 and 3 -> skipped
            rec(2, 1, vec![0.0], vec![]),
            rec(2, 2, vec![1.5], vec![]),
            rec(2, 3, vec![1.0, 1.0], vec![]),
        ];
        assert_eq!(disagreement_series(&records, &g), vec![(0, 2.0), (2, 1.0)]);
    }

    #[test]
    fn disagreement_counts_directed_edges_once_and_leader_in_fleet_size() {
        // Vessel 2 follows leader 1; 1 has no neighbours but is in the fleet.
        let g = graph(&[(2, 1, 1.0)]);
        assert_eq!(g.vessel_count(), 2);
        let records = [rec(0, 1, vec![0.0], vec![]), rec(0, 2, vec![4.0], vec![])];
        assert_eq!(disagreement_series(&records, &g), vec![(0, 2.0)]);
    }

    #[test]
    fn disagreement_of_empty_graph_or_log_is_empty() {
        let records = [rec(0, 1, vec![0.0], vec![])];
        assert!(disagreement_series(&records, &Graph::default()).is_empty());
        assert!(disagreement_series(&[], &graph(&[(1, 2, 1.0)])).is_empty());
    }

    #[test]
    fn settling_requires_staying_below_to_the_end() {
        let series = [(0, 5.0), (1, 0.5), (2, 2.0), (3, 0.5), (4, 0.1)];
        // Dips below 1 at tick 1 but comes back up: settles at tick 3.
        assert_eq!(first_tick_staying_below(&series, 1.0), Some(3));
        assert_eq!(first_tick_staying_below(&series, 10.0), Some(0));
        assert_eq!(first_tick_staying_below(&series, 0.1), None); // strict
        assert_eq!(first_tick_staying_below(&[], 1.0), None);
    }

    #[test]
    fn settling_treats_nan_as_not_below() {
        let series = [(0, 0.0), (1, f64::NAN), (2, 0.0)];
        assert_eq!(first_tick_staying_below(&series, 1.0), Some(2));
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
