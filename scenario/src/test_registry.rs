//! The registry the crate's unit tests validate against: the linear models and the probe
//! controller kind (`kind::testing`), so the scenario's rules are tested without a real kind.

use kind::{ControllerPlugin, ModelPlugin, Registry};

pub(crate) static REGISTRY: Registry = Registry {
    controllers: &[&ControllerPlugin::<kind::testing::ProbeKind>::NEW],
    models: &[
        &ModelPlugin::<linear::LinearDiscreteKind>::NEW,
        &ModelPlugin::<linear::LinearContinuousKind>::NEW,
    ],
};
