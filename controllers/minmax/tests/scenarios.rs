//! The Chapter 3 scenarios load with the values Section 3.5 prints, and the five Table 3.1
//! variants differ only where the table says.

use std::path::Path;

use minmax::{MinMaxSection, OscillatorParams};
use scenario::{DelaySpec, DisturbanceSpec};

/// The `min_max` section of `s`, as its kind reads it.
fn min_max(s: &scenario::Scenario) -> MinMaxSection {
    let plugged = &s.controller;
    assert_eq!(plugged.kind.name(), "min_max");
    kind::decode_params(&plugged.params).expect("its own bytes")
}

fn chapter_3(name: &str) -> scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    scenario::load(&path, &kinds::REGISTRY).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn chapter_3_scenarios_load_with_the_printed_values() {
    let s = chapter_3("ch3-st-dmpc-d");
    let model = &s.model.model;
    assert_eq!(model.kind.name(), "oscillator");
    let oscillator: OscillatorParams = kind::decode_params(&model.params).expect("its own bytes");
    assert_eq!(
        oscillator,
        OscillatorParams {
            mass: 1.0,
            stiffness: 0.33,
            damping: 1.1
        }
    );
    assert_eq!((s.state_dim, s.input_dim), (2, 1));
    assert_eq!(s.model.disturbance_dim(), 2);
    assert_eq!((s.sampling_period_s, s.duration_ticks), (0.3, 50));
    assert_eq!(s.input_bound_inf, 4.0);
    let c = min_max(&s);
    assert_eq!((c.horizon, c.max_interval), (5, 4));
    assert_eq!(c.terminal_level_squared, 6.0);
    assert_eq!(c.terminal_weight_p[1][0], 2.90);
    assert_eq!(c.terminal_gain[0][1], -1.04);
    assert_eq!((c.h_bar, c.consistency_bound), (1.1, 3.58));
    assert_eq!((c.position_max, c.w_bound, c.v_bound), (1.95, 0.1, 0.15));
    assert!(c.coupled);
    // The digraph N_1 = {2}, N_2 = {1, 5}, N_3 = {2, 4}, N_4 = {3}, N_5 = {2}: seven links.
    assert_eq!(s.links.len(), 7);
    assert!(s.link(2, 1).is_some() && s.link(1, 2).is_some() && s.link(4, 3).is_some());
    assert!(s.link(3, 4).is_some() && s.link(2, 3).is_some() && s.link(5, 2).is_some());
    assert!(
        s.link(1, 5).is_none(),
        "N_1 = {{2}}: 5 does not listen to 1"
    );
    assert!(s.links.iter().all(|l| l.delay
        == DelaySpec::Uniform {
            min_ticks: 1,
            max_ticks: 3
        }));
    // w = 0.15 cos(t/(3 pi)) as a shifted sine, v = 0.1 sin(t/(4 pi)) (THESIS-NOTES 1).
    let Some(DisturbanceSpec::Sine {
        amplitude,
        angular_frequency,
        phase,
    }) = s.vessel(3).map(|v| v.disturbance.clone())
    else {
        panic!("sine disturbance expected")
    };
    let pi = std::f64::consts::PI;
    assert_eq!(amplitude.as_slice(), &[0.15, 0.1]);
    assert!((angular_frequency[0] - 1.0 / (3.0 * pi)).abs() < 1e-15);
    assert!((angular_frequency[1] - 1.0 / (4.0 * pi)).abs() < 1e-15);
    assert!((phase[0] - pi / 2.0).abs() < 1e-15 && phase[1] == 0.0);
    assert_eq!(
        s.vessel(3).map(|v| v.initial_state.as_slice().to_vec()),
        Some(vec![-2.0, 0.5])
    );
}

#[test]
fn chapter_3_variants_differ_only_where_table_3_1_says() {
    let expect = [
        ("ch3-p-dmpc", 1, true, 1),
        ("ch3-st-dmpc", 4, true, 1),
        ("ch3-st-dmpc-d", 4, true, 3),
        ("ch3-p-dempc", 1, false, 1),
        ("ch3-st-dempc", 4, false, 1),
    ];
    for (name, interval, coupled, max_delay) in expect {
        let s = chapter_3(name);
        let c = min_max(&s);
        assert_eq!((c.max_interval, c.coupled), (interval, coupled), "{name}");
        assert_eq!(s.max_delay_ticks(), max_delay, "{name}");
        assert_eq!(s.vessels.len(), 5, "{name}");
    }
}
