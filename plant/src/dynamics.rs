//! Vessel dynamics: a registry model kind's model, which steps itself with the same function
//! its controller kind predicts with (`models::VesselModel`).

use std::sync::Arc;

use models::{ModelShape, VesselModel};
use msgs::coordinator_to_all::{DisturbanceSetup, ModelSetup};

/// A model setup the plant cannot step.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsError {
    #[error("model kind `{0}` is not in this build's registry")]
    UnknownKind(String),
    #[error(transparent)]
    Build(#[from] kind::ModelBuildError),
    #[error("disturbance `{disturbance}` is not one the vessel's model evaluates itself")]
    NotOwnDisturbance { disturbance: String },
    #[error(
        "the {kind} model has (state, input, disturbance) dimensions {built:?}, the setup says {setup:?}"
    )]
    Dimensions {
        kind: String,
        built: (usize, usize, usize),
        setup: (usize, usize, usize),
    },
}

/// A vessel's dynamics: a model kind's model, shared by the vessels that have the same.
pub type Dynamics = Arc<dyn VesselModel>;

/// A disturbance the model is to evaluate itself must be one its kind names.
pub fn check_disturbance(
    model: &ModelSetup,
    disturbance: &DisturbanceSetup,
    kinds: &kind::Registry,
) -> Result<(), DynamicsError> {
    let DisturbanceSetup::Model { name } = disturbance else {
        return Ok(());
    };
    let owned = kinds
        .model(model.model.kind.as_str())
        .is_some_and(|k| k.own_disturbances().contains(&name.as_str()));
    if owned {
        Ok(())
    } else {
        Err(DynamicsError::NotOwnDisturbance {
            disturbance: name.as_str().to_string(),
        })
    }
}

/// The dynamics of a vessel's model, stepped at `sampling_period_s`, built by its kind from
/// `kinds`.
pub fn from_setup(
    setup: &ModelSetup,
    sampling_period_s: f64,
    kinds: &kind::Registry,
) -> Result<Dynamics, DynamicsError> {
    let name = setup.model.kind.as_str();
    let kind = kinds
        .model(name)
        .ok_or_else(|| DynamicsError::UnknownKind(name.to_string()))?;
    let built = kind.build(&setup.model.params, &setup.vessel, sampling_period_s)?;
    let shape = ModelShape::of(built.as_ref());
    let dims = (
        shape.state_dim(),
        shape.input_dim(),
        shape.disturbance_dim(),
    );
    let expected = (
        setup.state_dim as usize,
        setup.input_dim as usize,
        setup.disturbance_dim as usize,
    );
    if dims != expected {
        return Err(DynamicsError::Dimensions {
            kind: name.to_string(),
            built: dims,
            setup: expected,
        });
    }
    Ok(Arc::from(built))
}
