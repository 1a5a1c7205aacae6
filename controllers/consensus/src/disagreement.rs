//! The disagreement `D(t)` of thesis Section 4.6 and its settling ticks: the consensus kinds'
//! metrics (`summary.json`'s `disagreement_*`), `disagreement.csv` and `disagreement.png`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use kind::{KindError, RunView, TrajectoryRecord};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

/// Levels, relative to `D(0)`, of the settling ticks reported.
pub const SETTLING_LEVELS: [f64; 3] = [1e-1, 1e-2, 1e-3];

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

/// The fleet's graph as the scenario gives it (kept for the metric even when agents do not
/// communicate).
pub fn graph(run: &RunView<'_>) -> Graph {
    Graph {
        neighbours: run
            .fleet
            .vessels
            .iter()
            .map(|v| (v.id, v.neighbours.clone()))
            .collect(),
    }
}

/// `D(0)`, `D(end)`, their ratio and the settling ticks, for `summary.json`'s `metrics`.
pub fn metrics(run: &RunView<'_>) -> Map<String, Value> {
    let disagreement = disagreement_series(run.trajectories, &graph(run));
    let initial = disagreement.first().map_or(0.0, |p| p.1);
    let final_value = disagreement.last().map_or(0.0, |p| p.1);
    let settling: BTreeMap<String, Option<u64>> = SETTLING_LEVELS
        .iter()
        .map(|&level| {
            (
                format!("{level:e}"),
                first_tick_staying_below(&disagreement, level * initial),
            )
        })
        .collect();
    let metrics = json!({
        "disagreement_initial": initial,
        "disagreement_final": final_value,
        "disagreement_ratio_final": if initial > 0.0 { final_value / initial } else { 0.0 },
        "disagreement_settling_tick": settling,
    });
    match metrics {
        Value::Object(map) => map,
        _ => Map::new(),
    }
}

/// `disagreement.csv` into `dir` and `disagreement.png` into `dir/figures`.
pub fn write_files(run: &RunView<'_>, dir: &Path) -> Result<(), KindError> {
    let disagreement = disagreement_series(run.trajectories, &graph(run));
    let period_s = run.fleet.sampling_period_s;
    let rows = disagreement
        .iter()
        .map(|&(tick, value)| (tick, tick as f64 * period_s, value));
    let header = ["tick", "time_s", "disagreement"];
    kind::write_csv(&dir.join("disagreement.csv"), &header, rows)?;
    let series = figures::Series {
        label: run.name.to_string(),
        points: disagreement
            .iter()
            .map(|&(tick, d)| (tick as f64 * period_s, d))
            .collect(),
    };
    let drawn = figures::plot_series_log(
        &dir.join("figures").join("disagreement.png"),
        &format!("{}: disagreement D(t)", run.name),
        "time [s]",
        "D(t)",
        &[series],
    );
    if let Err(error) = drawn {
        tracing::warn!(%error, "figure not drawn");
    }
    Ok(())
}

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
}
