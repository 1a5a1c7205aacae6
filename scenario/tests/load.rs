//! Loading valid files from disk: the fixture, base layering, seed override,
//! base-chain limits.

use std::path::{Path, PathBuf};

use scenario::{ControllerSpec, DelaySpec, DisturbanceSpec, ModelSpec};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// A fresh directory per test under cargo's integration-test tmpdir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("scenario-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// The `robust_consensus` section of `s`, as its kind reads it.
fn robust_consensus(s: &scenario::Scenario) -> consensus::kinds::RobustConsensusSection {
    let ControllerSpec::Plugin(plugged) = &s.controller else {
        panic!("a registry kind: {:?}", s.controller)
    };
    assert_eq!(plugged.kind.name(), "robust_consensus");
    kind::decode_params(&plugged.params).expect("its own bytes")
}

#[test]
fn ring3_fixture_loads() {
    let s = scenario::load(&fixture("ring3.toml"), &kinds::REGISTRY).expect("fixture is valid");
    assert_eq!(s.name, "ring3");
    assert_eq!(s.seed, 7);
    assert_eq!((s.state_dim, s.input_dim), (2, 1));
    let ModelSpec::Plugin { model, .. } = &s.model else {
        panic!("a registry model: {:?}", s.model)
    };
    let (a, _) = linear::matrices(model.kind.name(), &model.params).expect("a linear model");
    assert_eq!(a[(1, 0)], -1.15);
    assert_eq!(s.vessels.len(), 3);
    assert_eq!(s.links.len(), 6);
    assert_eq!(
        s.link(1, 2).map(|l| l.delay),
        Some(DelaySpec::Fixed { ticks: 2 })
    );
    assert_eq!(s.link(3, 2).map(|l| l.delay.max_ticks()), Some(3));
    assert_eq!(
        s.vessel(1).map(|v| v.disturbance.clone()),
        Some(DisturbanceSpec::None)
    );
    let c = robust_consensus(&s);
    assert!(c.horizon == 10 && c.eta == 0.3, "{c:?}");
    assert_eq!(
        s.summary_line(),
        "ring3: 3 vessels, n=2, m=1, 80 ticks of 1 s, robust_consensus N=10"
    );
}

#[test]
fn resolved_toml_reloads_to_the_same_scenario() {
    let s = scenario::load(&fixture("ring3-child.toml"), &kinds::REGISTRY).expect("valid");
    assert!(!s.resolved_toml.contains("base"), "{}", s.resolved_toml);
    let again = scenario::load_str(
        &s.resolved_toml,
        Path::new("resolved.toml"),
        None,
        &kinds::REGISTRY,
    )
    .expect("valid");
    assert_eq!(s, again);
}

#[test]
fn child_overrides_base_deeply_and_replaces_arrays() {
    let s = scenario::load(&fixture("ring3-child.toml"), &kinds::REGISTRY).expect("valid");
    assert_eq!(s.name, "ring3-child");
    assert_eq!(s.seed, 11);
    assert_eq!(s.duration_ticks, 40);
    assert_eq!(s.sampling_period_s, 1.0, "inherited from the base");
    assert_eq!(
        s.vessels.len(),
        2,
        "vessel array replaced, not concatenated"
    );
    let c = robust_consensus(&s);
    assert_eq!(c.horizon, 5);
    assert_eq!(c.epsilon_squared, 60.0, "other controller keys inherited");
}

#[test]
fn seed_override() {
    let s = scenario::load_with_seed(&fixture("ring3.toml"), Some(1234), &kinds::REGISTRY)
        .expect("valid");
    assert_eq!(s.seed, 1234);
    let reloaded = scenario::load_str(
        &s.resolved_toml,
        Path::new("r.toml"),
        None,
        &kinds::REGISTRY,
    )
    .expect("valid");
    assert_eq!(reloaded.seed, 1234);
    let s =
        scenario::load_with_seed(&fixture("ring3.toml"), None, &kinds::REGISTRY).expect("valid");
    assert_eq!(s.seed, 7);
}

#[test]
fn missing_file_is_a_file_error() {
    let err =
        scenario::load(Path::new("/nonexistent/x.toml"), &kinds::REGISTRY).expect_err("missing");
    assert_eq!(err.field, "(file)");
    assert_eq!(err.file, PathBuf::from("/nonexistent/x.toml"));
}

#[test]
fn self_referencing_base_is_a_cycle() {
    let dir = scratch("self-cycle");
    std::fs::write(dir.join("a.toml"), "base = \"a.toml\"\n").expect("write");
    let err = scenario::load(&dir.join("a.toml"), &kinds::REGISTRY).expect_err("cycle");
    assert_eq!(err.field, "base");
    assert!(err.reason.contains("cycle"), "{err}");
}

#[test]
fn base_chain_of_eight_is_allowed_nine_is_not() {
    let dir = scratch("deep");
    let ring = std::fs::read_to_string(fixture("ring3.toml")).expect("fixture");
    std::fs::write(dir.join("b8.toml"), ring).expect("write");
    for level in (0..8).rev() {
        let text = format!("base = \"b{}.toml\"\n", level + 1);
        std::fs::write(dir.join(format!("b{level}.toml")), text).expect("write");
    }
    // b0 -> b1 -> ... -> b8: eight bases.
    scenario::load(&dir.join("b0.toml"), &kinds::REGISTRY).expect("eight bases are allowed");
    std::fs::write(dir.join("top.toml"), "base = \"b0.toml\"\n").expect("write");
    let err = scenario::load(&dir.join("top.toml"), &kinds::REGISTRY).expect_err("nine bases");
    assert_eq!(err.field, "base");
    assert!(err.reason.contains("deeper than 8"), "{err}");
}

fn chapter_3(name: &str) -> scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    scenario::load(&path, &kinds::REGISTRY).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn chapter_3_scenarios_load_with_the_printed_values() {
    let s = chapter_3("ch3-st-dmpc-d");
    assert_eq!(
        s.model,
        ModelSpec::Oscillator {
            mass: 1.0,
            stiffness: 0.33,
            damping: 1.1
        }
    );
    assert_eq!((s.state_dim, s.input_dim), (2, 1));
    assert_eq!(s.model.disturbance_dim(), 2);
    assert_eq!((s.sampling_period_s, s.duration_ticks), (0.3, 50));
    assert_eq!(s.input_bound_inf, 4.0);
    let ControllerSpec::MinMax(c) = &s.controller else {
        panic!("min_max expected")
    };
    assert_eq!((c.horizon, c.max_interval), (5, 4));
    assert!((c.terminal_level - 6.0f64.sqrt()).abs() < 1e-15);
    assert_eq!(c.terminal_weight_p[(1, 0)], 2.90);
    assert_eq!(c.terminal_gain[(0, 1)], -1.04);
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
        let ControllerSpec::MinMax(c) = &s.controller else {
            panic!("{name}: min_max expected")
        };
        assert_eq!((c.max_interval, c.coupled), (interval, coupled), "{name}");
        assert_eq!(s.max_delay_ticks(), max_delay, "{name}");
        assert_eq!(s.vessels.len(), 5, "{name}");
    }
}
