//! The consensus kinds' `[controller]` rules as a user meets them: a valid three-vessel ring is
//! edited by one textual substitution, and the error must name the field and the reason.

use std::path::Path;

const VALID: &str = r#"
name = "ring3"
seed = 7
sampling_period_s = 1.0
duration_ticks = 80

[model]
kind = "linear_discrete"
a = [[0.0, 1.0], [-1.15, 0.0]]
b = [[0.5], [0.5]]

[input_bound]
inf_norm = 0.3

[communication.delay]
kind = "uniform"
min_ticks = 1
max_ticks = 3

[[vessel]]
id = 1
initial_state = [1.0, 0.0]
neighbours = [2, 3]

[[vessel]]
id = 3
initial_state = [0.0, 1.0]
neighbours = [1, 2]
weights = [0.25, 0.75]

[[vessel]]
id = 2
initial_state = [-1.0, 0.5]
neighbours = [3, 1]

[controller]
kind = "robust_consensus"
horizon = 10
gain_k = [[-0.2, -0.4]]
eta = 0.3
epsilon_squared = 60.0
terminal_weight_s = [[2.0, 0.5], [0.5, 1.0]]
cost_weight_p = [[1.0]]
"#;

fn load(text: &str) -> Result<scenario::Scenario, scenario::ScenarioError> {
    scenario::load_str(text, Path::new("test.toml"), None, &kinds::REGISTRY)
}

/// VALID with `from` replaced by `to` (exactly once, so typos in tests fail loudly).
fn edited(from: &str, to: &str) -> String {
    assert_eq!(VALID.matches(from).count(), 1, "{from:?} must occur once");
    VALID.replacen(from, to, 1)
}

fn fails(from: &str, to: &str, field: &str, reason: &str) {
    let err = load(&edited(from, to)).expect_err("edited document must be rejected");
    assert_eq!(err.field, field, "{err}");
    assert!(err.reason.contains(reason), "{err}");
}

/// VALID with its `[controller]` replaced by `section`.
fn with_controller(section: &str) -> String {
    let head = VALID.split("[controller]").next().unwrap_or_default();
    format!("{head}[controller]\n{section}")
}

#[test]
fn the_ring_loads_with_its_section() {
    let s = load(VALID).expect("valid");
    assert_eq!(s.controller.kind_name(), "robust_consensus");
    let c: consensus::kinds::RobustConsensusSection =
        kind::decode_params(&s.controller.params).expect("its own bytes");
    assert!(c.horizon == 10 && c.eta == 0.3, "{c:?}");
    assert_eq!(
        s.summary_line(),
        "ring3: 3 vessels, n=2, m=1, 80 ticks of 1 s, robust_consensus N=10"
    );
}

#[test]
fn gain_k_shape() {
    fails(
        "gain_k = [[-0.2, -0.4]]",
        "gain_k = [[-0.2], [-0.4]]",
        "controller.gain_k",
        "is 2x1, expected m x n = 1x2",
    );
}

#[test]
fn horizon_range() {
    fails("horizon = 10", "horizon = 0", "controller.horizon", ">= 1");
    fails(
        "horizon = 10",
        "horizon = 501",
        "controller.horizon",
        "at most 500",
    );
}

#[test]
fn horizon_must_exceed_max_delay() {
    fails(
        "horizon = 10",
        "horizon = 3",
        "controller.horizon",
        "tau_max < N",
    );
    assert!(load(&edited("horizon = 10", "horizon = 4")).is_ok());
}

#[test]
fn eta_and_epsilon_positive() {
    fails("eta = 0.3", "eta = 0.0", "controller.eta", "> 0");
    fails(
        "epsilon_squared = 60.0",
        "epsilon_squared = -1.0",
        "controller.epsilon_squared",
        "> 0",
    );
}

#[test]
fn terminal_weight_shape_symmetry_definiteness() {
    let s = "terminal_weight_s = [[2.0, 0.5], [0.5, 1.0]]";
    fails(
        s,
        "terminal_weight_s = [[2.0]]",
        "controller.terminal_weight_s",
        "expected n x n = 2x2",
    );
    fails(
        s,
        "terminal_weight_s = [[2.0, 0.5], [0.4, 1.0]]",
        "controller.terminal_weight_s",
        "symmetric",
    );
    fails(
        s,
        "terminal_weight_s = [[1.0, 2.0], [2.0, 1.0]]",
        "controller.terminal_weight_s",
        "positive definite",
    );
}

#[test]
fn cost_weight_shape_and_definiteness() {
    let p = "cost_weight_p = [[1.0]]";
    fails(
        p,
        "cost_weight_p = [[1.0, 0.0], [0.0, 1.0]]",
        "controller.cost_weight_p",
        "expected m x m = 1x1",
    );
    fails(
        p,
        "cost_weight_p = [[0.0]]",
        "controller.cost_weight_p",
        "positive definite",
    );
}

#[test]
fn the_baselines_load() {
    for kind in ["predesigned", "bounded"] {
        let text = with_controller(&format!("kind = \"{kind}\"\ngain_k = [[-0.2, -0.4]]\n"));
        let s = load(&text).expect("valid");
        assert_eq!(s.controller.kind_name(), kind);
        assert!(s.summary_line().ends_with(kind));
    }
}

#[test]
fn every_consensus_kind_needs_an_undirected_graph() {
    let one_way = |section: &str| {
        with_controller(section).replace(
            "neighbours = [1, 2]\nweights = [0.25, 0.75]",
            "neighbours = [2]",
        )
    };
    let robust = VALID.split("[controller]\n").nth(1).unwrap_or_default();
    for section in [
        robust.to_string(),
        "kind = \"bounded\"\ngain_k = [[-0.2, -0.4]]\n".to_string(),
        "kind = \"predesigned\"\ngain_k = [[-0.2, -0.4]]\n".to_string(),
    ] {
        let err = load(&one_way(&section)).expect_err("directed");
        assert_eq!(err.field, "vessel[0].neighbours", "{section}: {err}");
    }
}
