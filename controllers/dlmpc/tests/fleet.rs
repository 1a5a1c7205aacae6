//! Chapter 5 end to end, each run a fleet of real processes (coordinator, plant, three AUV
//! agents) over iceoryx2. Cost: ten fleet runs of 150 ticks (DLMPC runs take 1-3 s of wall
//! time each on two cores, auxiliary-law runs well under a second), plus one that diverges at
//! its first tick; the five tests run in parallel, about 15 s in all on two cores once the
//! binaries are built (the first test builds them in release mode).
//!
//! What the thesis states and this implementation does NOT reproduce is checked as measured,
//! and said so where it happens (docs/ch5.md): without the collision cost AUVs 2 and 3 do not
//! come closer than 2R here, and neither "without ESO" variant diverges under (5.31).

use std::collections::BTreeMap;
use std::path::Path;

use fleet_tests::{
    assert_no_leftovers, check, csv, read_summary, run_completed, run_scenario, scenario,
    unique_prefix, Scratch,
};
use serde_json::Value;

/// `2R`, R = 0.25 m.
const SAFETY_DISTANCE: f64 = 0.5;
const TAU_MAX: f64 = 1000.0;

fn metric(summary: &Value, key: &str) -> f64 {
    summary["controller"]["metrics"][key]
        .as_f64()
        .unwrap_or_else(|| {
            panic!(
                "metric {key} is a number: {}",
                summary["controller"]["metrics"]
            )
        })
}

fn mse(summary: &Value) -> [f64; 3] {
    ["mse_x", "mse_y", "mse_psi"].map(|k| metric(summary, k))
}

fn authors_mse(summary: &Value) -> [f64; 3] {
    ["mse_authors_x", "mse_authors_y", "mse_authors_psi"].map(|k| metric(summary, k))
}

/// The companion's plotting formula by hand from `trajectories.csv`: per tick the sum over the
/// AUVs of the squared error to `x_r = 0.5 t`, `y_r = sin(0.5 t + pi/2)`, `psi_r =
/// atan2(0.5 cos(0.5 t + pi/2), 0.5)` shifted by `d_1r = (0, 1)`, `d_2r = (0, -1)`,
/// `d_3r = (-1, 0)`, heading not wrapped; then the mean over the ticks.
fn authors_mse_by_hand(out: &Path) -> ([f64; 3], usize) {
    let offsets = [(0.0, 1.0), (0.0, -1.0), (-1.0, 0.0)];
    let mut by_tick: BTreeMap<u64, [f64; 3]> = BTreeMap::new();
    for row in csv(&out.join("trajectories.csv")) {
        let t = number(&row, "time_s");
        let vessel: usize = row["vessel"].parse().expect("vessel");
        let (dx, dy) = offsets[vessel - 1];
        let reference = [
            0.5 * t + dx,
            (0.5 * t + std::f64::consts::FRAC_PI_2).sin() + dy,
            (0.5 * (0.5 * t + std::f64::consts::FRAC_PI_2).cos()).atan2(0.5),
        ];
        let sums = by_tick
            .entry(row["tick"].parse().expect("tick"))
            .or_default();
        for (axis, key) in ["x", "y", "psi"].iter().enumerate() {
            sums[axis] += (number(&row, key) - reference[axis]).powi(2);
        }
    }
    let n = by_tick.len();
    let mean =
        std::array::from_fn(|axis| by_tick.values().map(|s| s[axis]).sum::<f64>() / n as f64);
    (mean, n)
}

fn number(row: &BTreeMap<String, String>, key: &str) -> f64 {
    row[key].parse().expect("a number")
}

/// Every input the plant applied, from `trajectories.csv` (columns X, Y, N).
fn max_applied_input(out: &Path) -> f64 {
    csv(&out.join("trajectories.csv"))
        .iter()
        .flat_map(|r| ["X", "Y", "N"].map(|k| number(r, k).abs()))
        .fold(0.0, f64::max)
}

/// `sum_i V_i,2` per tick from `lyapunov.csv`.
fn lyapunov_sum(out: &Path) -> Vec<f64> {
    let mut by_tick: BTreeMap<u64, f64> = BTreeMap::new();
    for row in csv(&out.join("lyapunov.csv")) {
        *by_tick
            .entry(row["tick"].parse().expect("tick"))
            .or_default() += number(&row, "lyapunov");
    }
    by_tick.into_values().collect()
}

#[test]
fn dlmpc_with_eso_tracks_better_than_the_auxiliary_law_and_its_lyapunov_function_falls_faster() {
    let prefix = unique_prefix("ch5eso");
    let scratch = Scratch::new("ch5eso");
    let (dlmpc, dlmpc_out) = run_completed("ch5-test2-dlmpc-eso", &prefix, &scratch);
    let (aux, aux_out) = run_completed("ch5-test2-aux-eso", &prefix, &scratch);

    // Table 5.1 (thesis: 0.0611 / 0.0551 / 0.3650 vs 0.1063 / 0.1235 / 1.2374).
    let (m, a) = (mse(&dlmpc), mse(&aux));
    for axis in 0..3 {
        assert!(
            m[axis] < a[axis],
            "axis {axis}: DLMPC {m:?} vs auxiliary {a:?}"
        );
    }
    // ||tau||_inf <= 1000 at every tick the plant applied (the solver's bound is exact after
    // clamping, so no tolerance is needed).
    for out in [&dlmpc_out, &aux_out] {
        let max = max_applied_input(out);
        assert!(max <= TAU_MAX, "{}: applied input {max}", out.display());
    }
    // (5.25e) at every step of the DLMPC, as the agents report it.
    assert_eq!(metric(&dlmpc, "stability_constraint_violations"), 0.0);
    // Figure 5.12: same V(0); under DLMPC V ends lower and is lower on average over the run.
    let (v_mpc, v_aux) = (lyapunov_sum(&dlmpc_out), lyapunov_sum(&aux_out));
    assert_eq!(v_mpc.len(), 150);
    assert!((v_mpc[0] - v_aux[0]).abs() < 1e-9 * v_aux[0]);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        v_mpc[149] < v_aux[149] && mean(&v_mpc) < mean(&v_aux),
        "V(T) {} vs {}, mean {} vs {}",
        v_mpc[149],
        v_aux[149],
        mean(&v_mpc),
        mean(&v_aux)
    );
    let below_tenth = |v: &[f64]| v.iter().position(|x| *x <= 0.1 * v[0]);
    assert!(below_tenth(&v_mpc) < below_tenth(&v_aux).or(Some(usize::MAX)));
    // Solve times are reported per agent (median and p99).
    for agent in dlmpc["agents"].as_array().expect("agents") {
        assert!(agent["solve_time_us"]["p99"].as_u64().is_some());
    }
    assert_no_leftovers(&prefix);
}

#[test]
fn collision_cost_keeps_two_r_with_and_without_the_current() {
    let prefix = unique_prefix("ch5ca");
    let scratch = Scratch::new("ch5ca");
    let (ca, ca_out) = run_completed("ch5-test1-ca", &prefix, &scratch);
    let (ca_dist, _) = run_completed("ch5-test1-ca-dist", &prefix, &scratch);
    let (no_ca, _) = run_completed("ch5-test1-no-ca", &prefix, &scratch);
    for (name, s) in [("ca", &ca), ("ca-dist", &ca_dist)] {
        let d = metric(s, "min_pair_distance_m");
        assert!(d >= SAFETY_DISTANCE, "{name}: min distance {d}");
        assert_eq!(metric(s, "collision_ticks"), 0.0, "{name}");
    }
    // The thesis has AUVs 2 and 3 collide at 0.6-0.7 s without the collision cost; here they
    // pass at 0.645 m (not reproduced, docs/ch5.md). What holds: the cost keeps them farther
    // apart than without it.
    let pair = |s: &Value| {
        s["controller"]["metrics"]["min_distance_by_pair_m"]["2-3"]
            .as_f64()
            .expect("2-3")
    };
    assert!(
        pair(&no_ca) < pair(&ca),
        "{} vs {}",
        pair(&no_ca),
        pair(&ca)
    );
    assert!(max_applied_input(&ca_out) <= TAU_MAX);
    assert_no_leftovers(&prefix);
}

/// The book companion's test 1 (`I_1.m`, `I_2.m`) on the scripts' own settings, each run a
/// fleet of processes. What a fleet shows is asserted as measured (docs/ch5.md): see the
/// numbers there and `tests/peer_loop.rs` for the scripts' sequential loop in one process.
#[test]
fn companion_test_1_on_the_scripts_settings() {
    let prefix = unique_prefix("ch5peer");
    let scratch = Scratch::new("ch5peer");
    let (no_ca, no_ca_out) = run_completed("ch5-peer-test1-no-ca", &prefix, &scratch);
    let (ca, ca_out) = run_completed("ch5-peer-test1-ca", &prefix, &scratch);
    for s in [&no_ca, &ca] {
        assert_eq!(metric(s, "safety_distance_m"), 0.6);
    }
    let closest = |s: &Value| {
        let pair = &s["controller"]["metrics"]["closest_approach_by_pair"]["2-3"];
        (
            pair["distance_m"].as_f64().expect("distance"),
            pair["ticks_below_safety_distance"].as_u64().expect("ticks"),
        )
    };
    let ((d_no_ca, below_no_ca), (d_ca, below_ca)) = (closest(&no_ca), closest(&ca));
    eprintln!("2-3 closest: without the cost {d_no_ca} m ({below_no_ca} ticks < 0.6 m), with {d_ca} m ({below_ca})");
    // What the companion code shows on its settings: without the cost AUVs 2 and 3 come closer
    // than 2R = 0.6 m, with it never.
    assert!(
        d_no_ca < 0.6 && below_no_ca > 0,
        "without the cost: {d_no_ca} m"
    );
    assert!(d_ca >= 0.6 && below_ca == 0, "with the cost: {d_ca} m");
    assert_eq!(metric(&ca, "collision_ticks"), 0.0);
    // The summary's authors' MSE is the formula computed by hand from the plant's log.
    for (s, out) in [(&no_ca, &no_ca_out), (&ca, &ca_out)] {
        let (by_hand, samples) = authors_mse_by_hand(out);
        // The plant logs the 150 ticks t = 0..14.9 s (the script's 151 samples add t = 15 s).
        assert_eq!(samples, 150);
        assert_eq!(metric(s, "mse_authors_samples"), 150.0);
        let reported = authors_mse(s);
        for axis in 0..3 {
            assert!(
                (reported[axis] - by_hand[axis]).abs() <= 1e-9 * by_hand[axis].max(1e-12),
                "axis {axis}: {reported:?} vs {by_hand:?}"
            );
        }
        assert!(max_applied_input(out) <= TAU_MAX);
    }
    assert_no_leftovers(&prefix);
}

#[test]
fn runs_without_eso_end_cleanly_and_the_auxiliary_law_tracks_worse() {
    let prefix = unique_prefix("ch5noeso");
    let scratch = Scratch::new("ch5noeso");
    let (aux_noeso, _) = run_completed("ch5-test2-aux-noeso", &prefix, &scratch);
    let (dlmpc_noeso, out) = run_completed("ch5-test2-dlmpc-noeso", &prefix, &scratch);
    let (aux_eso, _) = run_completed("ch5-test2-aux-eso", &prefix, &scratch);
    // The thesis reports both as unstable / NaN; under (5.31) and the Falcon's quadratic
    // damping neither diverges here (docs/ch5.md). The verdict is reported, not assumed.
    for s in [&aux_noeso, &dlmpc_noeso] {
        assert!(s["controller"]["metrics"]["diverged"].is_boolean());
    }
    let (without, with) = (mse(&aux_noeso), mse(&aux_eso));
    assert!(
        without[0] > with[0] && without[1] > with[1],
        "{without:?} vs {with:?}"
    );
    assert!(max_applied_input(&out) <= TAU_MAX);
    assert_no_leftovers(&prefix);
}

/// A diverging run is a result: the plant stops it at the stated bound (|x|, |y| <= 1 km),
/// `fleet` exits 1 naming the cause, `summary.json` says `"diverged": true`, and nothing
/// non-finite was applied.
#[test]
fn a_diverging_run_stops_cleanly_with_diverged_true() {
    let prefix = unique_prefix("ch5div");
    let scratch = Scratch::new("ch5div");
    let base = scenario("ch5-test2-dlmpc-noeso");
    let vessel = |id: u16, x: f64, y: f64, psi: f64, neighbours: &str| {
        format!(
            "[[vessel]]\nid = {id}\ninitial_state = [{x}, {y}, {psi}, 0.5, 0.0, 0.0]\n\
             neighbours = {neighbours}\ndisturbance = {{ kind = \"ocean_current_5_31\" }}\n\n"
        )
    };
    let text = format!(
        "base = {:?}\nname = \"ch5-diverge\"\n\n{}{}{}",
        base.display().to_string(),
        vessel(1, 0.0, 2.0, 1.57, "[3]"),
        vessel(2, -0.5, -0.5, 2.36, "[3]"),
        vessel(3, 1500.0, 1.1, -1.57, "[1, 2]"),
    );
    let path = scratch.path.join("ch5-diverge.toml");
    std::fs::write(&path, text).expect("scenario written");
    let out = scratch.path.join("diverge");
    let output = run_scenario(&prefix, &path, &out);
    check!(
        output.status.code() == Some(1),
        &out,
        output,
        "a diverged run exits 1"
    );
    let summary = read_summary(&out);
    assert_eq!(
        summary["controller"]["metrics"]["diverged"], true,
        "{summary}"
    );
    assert_eq!(summary["completed"], false);
    assert!(summary["end_reason"]
        .as_str()
        .is_some_and(|r| r.contains("diverged")));
    let rows = csv(&out.join("trajectories.csv"));
    assert!(!rows.is_empty());
    assert!(rows
        .iter()
        .all(|r| ["X", "Y", "N"].iter().all(|k| number(r, k).is_finite())));
    assert_no_leftovers(&prefix);
}
