//! Chapter 5 results: formation-tracking MSE both ways ([`crate::mse`]), inter-AUV distances
//! (closest approach per pair and when, ticks below the safety distance `2R`), divergence, and
//! the series only the agents know (Lyapunov function, ESO estimate) next to what only the
//! plant knows (the true current), as CSVs and figures.

use std::collections::BTreeMap;
use std::path::Path;

use figures::Series;
use kind::{KindError, RunView, TrajectoryRecord};
use serde_json::{json, Map, Value};

use crate::diagnostics::{decode_all, Reported};
use crate::mse::{authors_mse, mse, tracking_errors};
use crate::params::DlmpcSection;

/// Per tick, the distance of every pair of AUVs: `(tick, (i, j), distance)`.
fn pair_distances(rows: &[TrajectoryRecord]) -> Vec<(u64, (u16, u16), f64)> {
    let mut by_tick: BTreeMap<u64, Vec<&TrajectoryRecord>> = BTreeMap::new();
    for row in rows {
        by_tick.entry(row.tick).or_default().push(row);
    }
    let mut out = Vec::new();
    for (tick, vessels) in by_tick {
        for (a, ra) in vessels.iter().enumerate() {
            for rb in &vessels[a + 1..] {
                let d = ((ra.state[0] - rb.state[0]).powi(2) + (ra.state[1] - rb.state[1]).powi(2))
                    .sqrt();
                out.push((
                    tick,
                    (ra.vessel.min(rb.vessel), ra.vessel.max(rb.vessel)),
                    d,
                ));
            }
        }
    }
    out
}

/// Per pair `"i-j"`: the closest approach, the first tick it happened at, and how many ticks
/// the pair was closer than `safety_m`.
fn closest_approaches(
    distances: &[(u64, (u16, u16), f64)],
    safety_m: f64,
    dt: f64,
) -> BTreeMap<String, Value> {
    let mut by_pair: BTreeMap<(u16, u16), (f64, u64, usize)> = BTreeMap::new();
    for &(tick, pair, d) in distances {
        let entry = by_pair.entry(pair).or_insert((f64::INFINITY, tick, 0));
        if d < entry.0 {
            (entry.0, entry.1) = (d, tick);
        }
        entry.2 += usize::from(d < safety_m);
    }
    by_pair
        .into_iter()
        .map(|((i, j), (d, tick, below))| {
            let value = json!({
                "distance_m": d,
                "tick": tick,
                "time_s": tick as f64 * dt,
                "ticks_below_safety_distance": below,
            });
            (format!("{i}-{j}"), value)
        })
        .collect()
}

/// The Chapter 5 entries of `summary.json`'s `metrics`.
pub fn metrics(spec: &DlmpcSection, run: &RunView<'_>) -> Map<String, Value> {
    let rows = run.trajectories;
    let dt = run.fleet.sampling_period_s;
    let (diagnostics, _) = decode_all(run.diagnostics);
    let [mse_x, mse_y, mse_psi] = mse(spec, rows);
    let authors = authors_mse(spec, rows, &diagnostics, dt);
    let distances = pair_distances(rows);
    let two_r = 2.0 * spec.safety_radius;
    let min_distance = distances.iter().map(|d| d.2).fold(f64::INFINITY, f64::min);
    let mut close_ticks: Vec<u64> = distances
        .iter()
        .filter(|d| d.2 < two_r)
        .map(|d| d.0)
        .collect();
    close_ticks.dedup();
    let mut by_pair: BTreeMap<String, f64> = BTreeMap::new();
    for (_, (i, j), d) in &distances {
        let entry = by_pair.entry(format!("{i}-{j}")).or_insert(f64::INFINITY);
        *entry = entry.min(*d);
    }
    let plant_diverged = run.plant_stopped.is_some_and(|r| r.contains("diverged"));
    let agent_diverged = diagnostics.iter().any(|d| d.values.diverged);
    let violations = diagnostics
        .iter()
        .map(|d| &d.values)
        .filter(|d| {
            d.lyapunov_rate_applied
                > d.lyapunov_rate_auxiliary + 1e-6 * d.lyapunov_rate_auxiliary.abs().max(1.0)
        })
        .count();
    let sums = lyapunov_sums(&diagnostics);
    let metrics = json!({
        "mse_x": mse_x,
        "mse_y": mse_y,
        "mse_psi": mse_psi,
        "mse_authors_x": authors.value[0],
        "mse_authors_y": authors.value[1],
        "mse_authors_psi": authors.value[2],
        "mse_authors_samples": authors.samples,
        "mse_authors_scores": authors.scored.label(),
        "closest_approach_by_pair": closest_approaches(&distances, two_r, dt),
        "min_pair_distance_m": if min_distance.is_finite() { min_distance } else { 0.0 },
        "min_distance_by_pair_m": by_pair,
        "collision_ticks": close_ticks.len(),
        "first_collision_tick": close_ticks.first(),
        "safety_distance_m": two_r,
        "diverged": plant_diverged || agent_diverged,
        "diverged_in_plant": plant_diverged,
        "diverged_in_agent": agent_diverged,
        "stability_constraint_violations": violations,
        "lyapunov_sum_first": sums.first().map(|p| p.1),
        "lyapunov_sum_last": sums.last().map(|p| p.1),
    });
    match metrics {
        Value::Object(map) => map,
        _ => Map::new(),
    }
}

/// `V = sum_i V_i,2` per tick (ticks where every agent reported), summed in agent order: the
/// reports arrive in whichever order the agents answered, and a float sum depends on its order.
pub fn lyapunov_sums(diagnostics: &[Reported]) -> Vec<(u64, f64)> {
    let mut in_order: Vec<&Reported> = diagnostics.iter().collect();
    in_order.sort_by_key(|d| (d.tick, d.agent));
    let mut by_tick: BTreeMap<u64, (usize, f64)> = BTreeMap::new();
    for d in in_order {
        let e = by_tick.entry(d.tick).or_default();
        e.0 += 1;
        e.1 += d.values.lyapunov;
    }
    let agents = diagnostics
        .iter()
        .map(|d| d.agent)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    by_tick
        .into_iter()
        .filter(|(_, (n, _))| *n == agents)
        .map(|(t, (_, v))| (t, v))
        .collect()
}

/// `lyapunov.csv` and `observer.csv` (true current from the plant log, estimate from the
/// agent, error), plus the figures.
pub fn write_files(spec: &DlmpcSection, run: &RunView<'_>, dir: &Path) -> Result<(), KindError> {
    let rows = run.trajectories;
    let dt = run.fleet.sampling_period_s;
    let (diagnostics, _) = decode_all(run.diagnostics);
    let truth: BTreeMap<(u64, u16), &Vec<f64>> = rows
        .iter()
        .map(|r| ((r.tick, r.vessel), &r.disturbance))
        .collect();
    let mut lyapunov = Vec::new();
    let mut observer = Vec::new();
    let mut error_series: BTreeMap<u16, Vec<(f64, f64)>> = BTreeMap::new();
    let mut v_series: BTreeMap<u16, Vec<(f64, f64)>> = BTreeMap::new();
    for Reported {
        agent,
        tick,
        values,
    } in &diagnostics
    {
        let (d, id) = (values, *agent);
        let t = *tick as f64 * dt;
        lyapunov.push((
            *tick,
            t,
            id,
            d.lyapunov,
            d.lyapunov_rate_applied,
            d.lyapunov_rate_auxiliary,
            d.iterations,
            d.diverged,
        ));
        v_series.entry(id).or_default().push((t, d.lyapunov));
        if let Some(w) = truth.get(&(*tick, id)).filter(|w| w.len() == 3) {
            let e = &d.disturbance_estimate;
            let norm = (0..3).map(|i| (w[i] - e[i]).powi(2)).sum::<f64>().sqrt();
            observer.push((*tick, t, id, w[0], w[1], w[2], e[0], e[1], e[2], norm));
            error_series.entry(id).or_default().push((t, norm));
        }
    }
    let header = [
        "tick",
        "time_s",
        "vessel",
        "lyapunov",
        "rate_applied",
        "rate_auxiliary",
        "scp_iterations",
        "diverged",
    ];
    kind::write_csv(&dir.join("lyapunov.csv"), &header, lyapunov)?;
    let header = [
        "tick",
        "time_s",
        "vessel",
        "w_x",
        "w_y",
        "w_psi",
        "w_hat_x",
        "w_hat_y",
        "w_hat_psi",
        "error_norm",
    ];
    kind::write_csv(&dir.join("observer.csv"), &header, observer)?;
    let name = run.name;
    let series = |m: BTreeMap<u16, Vec<(f64, f64)>>| -> Vec<Series> {
        m.into_iter()
            .map(|(id, points)| Series {
                label: format!("vessel {id}"),
                points,
            })
            .collect()
    };
    let figures_dir = dir.join("figures");
    let errors = tracking_errors(spec, rows);
    let results = [
        figures::plot_states(
            &figures_dir.join("tracking_errors.png"),
            &format!("{name}: tracking errors x~, y~ [m], psi~ [rad] (x1, x2, x3)"),
            &errors,
        ),
        figures::plot_series_log(
            &figures_dir.join("lyapunov.png"),
            &format!("{name}: Lyapunov function V_i,2"),
            "time [s]",
            "V",
            &series(v_series),
        ),
        figures::plot_series_log(
            &figures_dir.join("observer_error.png"),
            &format!("{name}: ESO estimation error |w - w_hat|"),
            "time [s]",
            "error [m/s^2]",
            &series(error_series),
        ),
        crate::xy::plot_xy(
            &figures_dir.join("xy.png"),
            &format!("{name}: X-Y trajectories (circles: safety radius)"),
            rows,
            spec.safety_radius,
        ),
    ];
    for error in results.into_iter().filter_map(Result::err) {
        tracing::warn!(%error, "figure not drawn");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnostics::DlmpcDiagnostics;

    fn report(agent: u16, tick: u64, lyapunov: f64) -> Reported {
        Reported {
            agent,
            tick,
            values: DlmpcDiagnostics {
                lyapunov,
                disturbance_estimate: vec![0.0; 3],
                position_estimate: vec![0.0; 3],
                lyapunov_rate_applied: 0.0,
                lyapunov_rate_auxiliary: 0.0,
                iterations: 0,
                diverged: false,
            },
        }
    }

    /// Three values whose float sum depends on the order they are added in.
    #[test]
    fn the_lyapunov_sum_does_not_depend_on_the_order_the_reports_arrived_in() {
        let values = [(1, 0.1), (2, 1e16), (3, -1e16)];
        let forward: Vec<_> = values.iter().map(|&(a, v)| report(a, 0, v)).collect();
        let backward: Vec<_> = forward.iter().rev().cloned().collect();
        assert_ne!(
            (0.1 + 1e16) - 1e16,
            0.1 + (1e16 - 1e16),
            "the values must expose the order"
        );
        assert_eq!(lyapunov_sums(&forward), lyapunov_sums(&backward));
        assert_eq!(lyapunov_sums(&forward), vec![(0, (0.1 + 1e16) - 1e16)]);
    }
}
