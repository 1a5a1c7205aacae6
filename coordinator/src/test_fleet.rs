//! A fleet for the coordinator's own tests that names no real controller kind: the linear
//! models and the probe kind (`kind::testing`).

use kind::{ControllerPlugin, ModelPlugin, Registry};

pub(crate) static REGISTRY: Registry = Registry {
    controllers: &[&ControllerPlugin::<kind::testing::ProbeKind>::NEW],
    models: &[&ModelPlugin::<linear::LinearDiscreteKind>::NEW],
};

/// Three vessels on a ring, two states and one input each.
pub(crate) const THREE_VESSELS: &str = r#"
name = "three"
description = "three vessels on a ring"
seed = 7
sampling_period_s = 0.5
duration_ticks = 10

[model]
kind = "linear_discrete"
a = [[1.0, 0.5], [0.0, 1.0]]
b = [[0.1], [0.5]]

[input_bound]
inf_norm = 1.0

[communication.delay]
kind = "fixed"
ticks = 1

[controller]
kind = "probe"
horizon = 5
gain = 0.5

[[vessel]]
id = 1
initial_state = [1.0, 0.0]
neighbours = [2, 3]
disturbance = { kind = "none" }

[[vessel]]
id = 2
initial_state = [0.0, 1.0]
neighbours = [1, 3]
disturbance = { kind = "none" }

[[vessel]]
id = 3
initial_state = [-1.0, 0.0]
neighbours = [1, 2]
disturbance = { kind = "none" }
"#;
