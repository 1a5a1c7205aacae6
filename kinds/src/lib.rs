//! The registry: every plug-in controller kind and vessel model kind this build runs, and the
//! one place that names them. A new kind is a crate (see `docs/EXTENDING.md`) and a line here.

use kind::{ControllerPlugin, ModelPlugin, Registry};

/// The kinds of this build, as the scenario, the coordinator, the plant and the agents look
/// them up.
pub static REGISTRY: Registry = Registry {
    controllers: &[
        &ControllerPlugin::<consensus::kinds::RobustConsensusKind>::NEW,
        &ControllerPlugin::<consensus::kinds::PredesignedKind>::NEW,
        &ControllerPlugin::<consensus::kinds::BoundedKind>::NEW,
        &ControllerPlugin::<formation::FormationKind>::NEW,
        &ControllerPlugin::<minmax::MinMaxKind>::NEW,
        &ControllerPlugin::<dlmpc::DlmpcKind>::NEW,
        &ControllerPlugin::<platoon::TubePlatoonKind>::NEW,
        &ControllerPlugin::<platoon::NominalPlatoonKind>::NEW,
    ],
    models: &[
        &ModelPlugin::<linear::LinearDiscreteKind>::NEW,
        &ModelPlugin::<linear::LinearContinuousKind>::NEW,
        &ModelPlugin::<formation::DoubleIntegratorKind>::NEW,
        &ModelPlugin::<minmax::OscillatorKind>::NEW,
        &ModelPlugin::<dlmpc::AuvKind>::NEW,
        &ModelPlugin::<platoon::SurgeKind>::NEW,
    ],
};
