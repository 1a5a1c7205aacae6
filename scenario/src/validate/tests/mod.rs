//! One test per validation rule: a valid document is edited by a single
//! textual substitution and the resulting error must name the right field.

use std::path::Path;

mod clock;
mod document;
mod fleet_and_controller;
mod step_budget;

use crate::{load_str, DelaySpec, DisturbanceSpec, ScenarioError};

pub(super) const VALID: &str = r#"
name = "ring3"
description = "three vessels on a ring"
seed = 7
sampling_period_s = 1.0
duration_ticks = 80

[clock]
mode = "lockstep"
tick_deadline_ms = 5000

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

[[communication.link]]
from = 1
to = 2
delay = { kind = "fixed", ticks = 2 }

[[vessel]]
id = 1
initial_state = [1.0, 0.0]
neighbours = [2, 3]
disturbance = { kind = "none" }

[[vessel]]
id = 3
initial_state = [0.0, 1.0]
neighbours = [1, 2]
weights = [0.25, 0.75]
disturbance = { kind = "uniform", bound = [0.01, 0.01] }

[[vessel]]
id = 2
initial_state = [-1.0, 0.5]
neighbours = [3, 1]
disturbance = { kind = "sine", amplitude = [0.1, 0.0], angular_frequency = [0.5, 0.5], phase = [0.0, 1.0] }

[controller]
kind = "probe"
horizon = 10
gain = 0.3
undirected_graph = true
"#;

pub(super) fn load(text: &str) -> Result<crate::Scenario, ScenarioError> {
    load_str(
        text,
        Path::new("test.toml"),
        None,
        &crate::test_registry::REGISTRY,
    )
}

/// VALID with `from` replaced by `to` (exactly once, so typos in tests fail loudly).
pub(super) fn edited(from: &str, to: &str) -> String {
    assert_eq!(
        VALID.matches(from).count(),
        1,
        "pattern {from:?} must occur exactly once"
    );
    VALID.replacen(from, to, 1)
}

/// Asserts that the edit fails on `field` with a reason containing `reason`.
pub(super) fn fails(from: &str, to: &str, field: &str, reason: &str) {
    let err = load(&edited(from, to)).expect_err("edited document must be rejected");
    assert_eq!(err.field, field, "{err}");
    assert!(err.reason.contains(reason), "{err}");
}

#[test]
fn valid_document_loads() {
    let s = load(VALID).expect("valid");
    assert_eq!((s.state_dim, s.input_dim), (2, 1));
    assert_eq!(
        s.vessels.iter().map(|v| v.id).collect::<Vec<_>>(),
        vec![1, 2, 3]
    );
    assert_eq!(
        s.vessel(1).map(|v| v.neighbours.clone()),
        Some(vec![(2, 0.5), (3, 0.5)])
    );
    assert_eq!(
        s.vessel(3).map(|v| v.neighbours.clone()),
        Some(vec![(1, 0.25), (2, 0.75)])
    );
    let pairs: Vec<(u16, u16)> = s.links.iter().map(|l| (l.from, l.to)).collect();
    assert_eq!(pairs, vec![(2, 1), (3, 1), (1, 2), (3, 2), (1, 3), (2, 3)]);
    assert_eq!(
        s.link(1, 2).map(|l| l.delay),
        Some(DelaySpec::Fixed { ticks: 2 })
    );
    assert_eq!(
        s.link(2, 1).map(|l| l.delay),
        Some(DelaySpec::Uniform {
            min_ticks: 1,
            max_ticks: 3
        })
    );
    assert_eq!(s.max_delay_ticks(), 3);
    assert!(matches!(
        s.vessel(2).map(|v| &v.disturbance),
        Some(DisturbanceSpec::Sine { .. })
    ));
    assert_eq!(s.controller.kind_name(), "probe");
    assert_eq!(
        s.summary_line(),
        "ring3: 3 vessels, n=2, m=1, 80 ticks of 1 s, probe N=10"
    );
}

#[test]
fn resolved_toml_round_trips() {
    let s = load(VALID).expect("valid");
    let again = load(&s.resolved_toml).expect("resolved document is valid");
    assert_eq!(s, again);
}

#[test]
fn seed_override_replaces_seed_and_is_recorded() {
    let s = load_str(
        VALID,
        Path::new("t.toml"),
        Some(99),
        &crate::test_registry::REGISTRY,
    )
    .expect("valid");
    assert_eq!(s.seed, 99);
    assert!(s.resolved_toml.contains("seed = 99"), "{}", s.resolved_toml);
}

#[test]
fn defaults_apply_when_optional_parts_are_omitted() {
    let text = edited("description = \"three vessels on a ring\"\n", "")
        .replace(
            "[clock]\nmode = \"lockstep\"\ntick_deadline_ms = 5000\n",
            "",
        )
        .replace(
            "[communication.delay]\nkind = \"uniform\"\nmin_ticks = 1\nmax_ticks = 3\n",
            "",
        )
        .replace("weights = [0.25, 0.75]\n", "");
    let s = load(&text).expect("valid");
    assert_eq!(s.description, "");
    assert_eq!(s.clock.tick_deadline_ms, 5000);
    assert_eq!(
        s.link(2, 1).map(|l| l.delay),
        Some(DelaySpec::Fixed { ticks: 1 })
    );
    assert_eq!(
        s.vessel(3).map(|v| v.neighbours.clone()),
        Some(vec![(1, 0.5), (2, 0.5)])
    );
}

#[test]
fn a_continuous_model_loads_without_substeps() {
    let s = load(&edited("linear_discrete", "linear_continuous")).expect("valid");
    assert_eq!(s.model.kind_name(), "linear_continuous");
}
