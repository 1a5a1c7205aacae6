//! The book companion scripts' loop (MPC4AMVs `CH6/I_1.m`, `I_2.m`) beside the fleet's: which
//! information each AUV solves with, and which of the scripts' settings, decide how close AUVs
//! 2 and 3 come.
//!
//! A fleet is parallel: at tick `k` every agent solves with its neighbours' broadcasts of tick
//! `k - 1` (one tick is the smallest delay the runtime has), and before their first broadcast
//! with their zero-input drift. The in-process runner (`inproc`) runs exactly that loop from the
//! same libraries, so it stands for a fleet here (tests/fleet.rs runs the real processes). The
//! scripts are sequential: AUV 1 solves with 2's and 3's plans of the previous step, AUV 2 with
//! 1's of this step and 3's of the previous one, AUV 3 with 1's and 2's of this step; before a
//! first plan the buffer is zeros, which in the scripts' frame (`p_j - d_jr`) is the neighbour at
//! its formation point `d_jr`, at rest. [`sequential`] steps the kind's own controllers that way.
//! The variants put one of the scripts' settings back to the thesis's at a time. Cost: about
//! 15 runs of 150 steps in one process, a few seconds.

use std::path::Path;

use dlmpc::auv::AuvState;
use dlmpc::{AuvSection, Dlmpc, DlmpcParams, DlmpcSection};
use fleet_tests::{variant, Scratch};
use kind::controller::{Controller, NeighbourInfo, StepContext};
use nalgebra::DVector;

/// AUV 2-3's closest approach over the run's ticks and the ticks they were closer than 2R.
#[derive(Debug, Clone, Copy)]
struct Closest {
    distance_m: f64,
    below: usize,
}

fn closest(samples: impl IntoIterator<Item = [AuvState; 3]>, two_r: f64) -> Closest {
    let mut c = Closest {
        distance_m: f64::INFINITY,
        below: 0,
    };
    for x in samples {
        let d = ((x[1][0] - x[2][0]).powi(2) + (x[1][1] - x[2][1]).powi(2)).sqrt();
        c.distance_m = c.distance_m.min(d);
        c.below += usize::from(d < two_r);
    }
    c
}

fn sections(s: &scenario::Scenario) -> (DlmpcSection, AuvSection) {
    (
        kind::decode_params(&s.controller.params).expect("dlmpc"),
        kind::decode_params(&s.model.model.params).expect("auv_3dof"),
    )
}

/// The fleet's loop: the scenario in the in-process runner.
fn parallel(s: &scenario::Scenario) -> Closest {
    let mut fleet = inproc::InProcessFleet::from_scenario(s, &kinds::REGISTRY).expect("fleet");
    let records = fleet.run().expect("runs");
    let samples = records
        .iter()
        .map(|r| std::array::from_fn(|i| std::array::from_fn(|k| r.rows[i].state[k])));
    closest(samples, 2.0 * sections(s).0.safety_radius)
}

/// The scripts' loop on the scenario's settings: AUVs 1, 2, 3 in turn with the newest plans,
/// the scenario's plant integrator, no current.
fn sequential(s: &scenario::Scenario) -> Closest {
    let (section, auv) = sections(s);
    let (params, substeps) = auv.params().expect("valid");
    let setup = dlmpc::problem_for(&section, &auv, s.input_bound_inf, 0).expect("setup");
    let dt = s.sampling_period_s;
    let mut controllers: Vec<Dlmpc> = s
        .vessels
        .iter()
        .map(|v| {
            let params = DlmpcParams {
                setup: setup.clone(),
                agent: v.id,
                sampling_period_s: dt,
            };
            Dlmpc::new(&params).expect("builds")
        })
        .collect();
    let mut x: Vec<AuvState> = s
        .vessels
        .iter()
        .map(|v| std::array::from_fn(|i| v.initial_state[i]))
        .collect();
    let mut plans: Vec<(u64, Vec<DVector<f64>>)> = section
        .offsets()
        .iter()
        .map(|(_, [dx, dy])| {
            let at_rest = DVector::from_vec(vec![*dx, *dy, 0.0, 0.0, 0.0, 0.0]);
            (0, vec![at_rest; section.horizon + 1])
        })
        .collect();
    let mut samples = Vec::new();
    for tick in 0..s.duration_ticks {
        samples.push([x[0], x[1], x[2]]);
        let mut inputs = [[0.0; 3]; 3];
        for (i, vessel) in s.vessels.iter().enumerate() {
            let views: Vec<NeighbourInfo<'_>> = vessel
                .neighbours
                .iter()
                .map(|&(id, weight)| {
                    let (sent_tick, states) = &plans[usize::from(id) - 1];
                    NeighbourInfo {
                        id,
                        weight,
                        sent_tick: *sent_tick,
                        states,
                    }
                })
                .collect();
            let state = DVector::from_column_slice(&x[i]);
            let context = StepContext {
                tick,
                state: &state,
                neighbours: &views,
                deadline: None,
            };
            let outcome = controllers[i].step(&context).expect("step");
            inputs[i] = std::array::from_fn(|k| outcome.inputs[0][k]);
            plans[i] = (tick, outcome.broadcast);
        }
        let t = tick as f64 * dt;
        for (x, tau) in x.iter_mut().zip(&inputs) {
            *x = params.advance(auv.integrator, x, tau, (t, dt), substeps, |_, _| [0.0; 3]);
        }
    }
    closest(samples, 2.0 * section.safety_radius)
}

fn load(path: &Path) -> scenario::Scenario {
    scenario::load(path, &kinds::REGISTRY).expect("valid")
}

fn shipped(name: &str) -> scenario::Scenario {
    load(&fleet_tests::scenario(name))
}

/// The three AUVs as the scripts start them, AUVs 2 and 3 at `speeds`, hearing `neighbours`.
fn vessels(speeds: [f64; 2], neighbours: [&str; 3]) -> String {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    let states = [
        format!("[0.0, 2.0, {FRAC_PI_2}, 0.4, 0.0, 0.0]"),
        format!("[-0.5, -0.5, {}, {}, 0.0, 0.0]", 3.0 * FRAC_PI_4, speeds[0]),
        format!("[-0.1, 0.1, {}, {}, 0.0, 0.0]", -FRAC_PI_2, speeds[1]),
    ];
    (0..3)
        .map(|i| {
            format!(
                "[[vessel]]\nid = {}\ninitial_state = {}\nneighbours = {}\n\n",
                i + 1,
                states[i],
                neighbours[i]
            )
        })
        .collect()
}

/// Each of `variants` (name, TOML over `base`) run the fleet's way.
fn variants(base: &str, variants: &[(&str, String)]) -> Vec<Closest> {
    let scratch = Scratch::new("ch5peervariants");
    variants
        .iter()
        .enumerate()
        .map(|(i, (what, extra))| {
            let s = load(&variant(&scratch, base, &format!("v{i}"), extra));
            let c = parallel(&s);
            eprintln!(
                "{base} / {what}: AUV 2-3 closest {:.4} m, {} ticks < 2R",
                c.distance_m, c.below
            );
            c
        })
        .collect()
}

/// Both loops show what the companion code shows: without the cost AUVs 2 and 3 come closer
/// than 2R = 0.6 m, with it never; their closest approaches differ by under a centimetre.
#[test]
fn the_scripts_sequential_loop_shows_what_the_fleet_shows() {
    for (name, collides) in [("ch5-peer-test1-no-ca", true), ("ch5-peer-test1-ca", false)] {
        let s = shipped(name);
        let (fleet, scripts) = (parallel(&s), sequential(&s));
        eprintln!("{name}: fleet's loop {fleet:?}, scripts' loop {scripts:?}");
        for c in [&fleet, &scripts] {
            assert_eq!(c.distance_m < 0.6, collides, "{name}: {c:?}");
            assert_eq!(c.below > 0, collides, "{name}: {c:?}");
        }
        assert!((fleet.distance_m - scripts.distance_m).abs() < 0.01);
    }
}

/// Which of `I_1.m`'s settings the collision without the cost needs: only the starting speeds.
/// At the printed 0.4 m/s AUVs 2 and 3 stay beyond 0.6 m; every other setting put back alone
/// leaves them closer than 0.6 m.
#[test]
fn the_collision_without_the_cost_needs_the_scripts_starting_speeds() {
    let all = ["[2, 3]", "[1, 3]", "[1, 2]"];
    let found = variants(
        "ch5-peer-test1-no-ca",
        &[
            ("the scripts' settings", String::new()),
            ("RK4 plant and predictions", "[model]\nintegrator = \"rk4\"\nsubsteps = 10\n[controller]\nmodel_integrator = \"rk4\"\nmodel_substeps = 5\n".into()),
            ("N = 6", "[controller]\nhorizon = 6\n".into()),
            ("AUVs 2 and 3 at 0.4 m/s", vessels([0.4, 0.4], all)),
            ("N_1 = N_2 = {3}, N_3 = {1, 2}", vessels([0.6, 0.7], ["[3]", "[3]", "[1, 2]"])),
            ("the printed weights", "[controller]\nweight_formation = [1.0e4, 1.0e4, 1.0e3, 10.0, 10.0, 10.0]\nweight_input = [1.0e-3, 1.0e-3, 1.0e-3]\n".into()),
            ("shifted assumed trajectories", "[controller]\nassumed_trajectory = \"shifted\"\n".into()),
        ],
    );
    for (i, c) in found.iter().enumerate() {
        assert_eq!(c.distance_m >= 0.6, i == 3, "variant {i}: {found:?}");
    }
}

/// Which of `I_2.m`'s settings keep AUVs 2 and 3 beyond 0.6 m: the cost against I_2.m's
/// position weight 1e3. Without the cost, or against I_1.m's 1e4, they come closer.
#[test]
fn the_avoidance_needs_the_cost_and_the_lower_position_weight() {
    let found = variants(
        "ch5-peer-test1-ca",
        &[
            ("I_2.m's settings", String::new()),
            ("without the cost", "[controller]\ncollision_avoidance = false\n".into()),
            ("I_1.m's weights (position 1e4)", "[controller]\nweight_tracking = [1.0e4, 1.0e4, 1.0e3, 1.0e2, 1.0e2, 1.0e2]\nweight_formation = [1.0e4, 1.0e4, 0.0, 0.0, 0.0, 0.0]\nweight_formation_terminal = [1.0e4, 1.0e4, 0.0, 0.0, 0.0, 0.0]\n".into()),
            ("the printed k = 8, R = 0.25 m", "[controller]\ncollision_smoothness = 8.0\nsafety_radius = 0.25\n".into()),
            ("the cost at the last predicted state too", "[controller]\ncollision_at_terminal = true\n".into()),
        ],
    );
    assert!(found[0].distance_m >= 0.6, "{found:?}");
    assert!(
        found[1].distance_m < 0.6 && found[2].distance_m < 0.6,
        "{found:?}"
    );
}

/// The auxiliary law alone (the scripts' `AUVa` runs) on the scripts' settings, at their
/// starting speeds and at the printed 0.4 m/s: it brings AUVs 2 and 3 closer than 0.6 m at both
/// (0.30 m at 0.4 m/s, where the companion code run under Octave gave 0.300 m, issue 27).
#[test]
fn the_auxiliary_law_alone_on_the_scripts_settings() {
    let all = ["[2, 3]", "[1, 3]", "[1, 2]"];
    let found = variants(
        "ch5-peer-test1-no-ca",
        &[
            (
                "auxiliary law",
                "[controller]\nmode = \"auxiliary\"\n".into(),
            ),
            (
                "auxiliary law, AUVs 2 and 3 at 0.4 m/s",
                format!(
                    "{}[controller]\nmode = \"auxiliary\"\n",
                    vessels([0.4, 0.4], all)
                ),
            ),
        ],
    );
    assert!(found.iter().all(|c| c.distance_m < 0.6), "{found:?}");
}
