//! Vessel dynamics. Continuous models are integrated with classic RK4 at a sub-step of the
//! sampling period, the input and disturbance held over the period (zero-order hold). A
//! registry model steps itself, with the same function its controller kind predicts with.

use std::sync::Arc;

use models::{ModelShape, VesselModel};
use msgs::coordinator_to_all::{DisturbanceSetup, ModelSetup};
use msgs::tube_platoon::SurgeParams;
use nalgebra::DVector;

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

#[derive(Debug, Clone)]
pub enum Dynamics {
    /// Thesis (6.2); see [`crate::models::surge`].
    Surge { params: SurgeParams, substeps: u32 },
    /// A model kind from the registry.
    Model(Arc<dyn VesselModel>),
}

/// A disturbance the model is to evaluate itself must be one its kind names.
pub fn check_disturbance(
    model: &ModelSetup,
    disturbance: &DisturbanceSetup,
    kinds: &kind::Registry,
) -> Result<(), DynamicsError> {
    let DisturbanceSetup::Model { name } = disturbance else {
        return Ok(());
    };
    let owned = match model {
        ModelSetup::Plugin { model, .. } => kinds
            .model(model.kind.as_str())
            .is_some_and(|k| k.own_disturbances().contains(&name.as_str())),
        _ => false,
    };
    if owned {
        Ok(())
    } else {
        Err(DynamicsError::NotOwnDisturbance {
            disturbance: name.as_str().to_string(),
        })
    }
}

impl Dynamics {
    /// The dynamics of a vessel's model, stepped at `sampling_period_s`; a plug-in model is
    /// built by its kind from `kinds`.
    pub fn from_setup(
        model: &ModelSetup,
        sampling_period_s: f64,
        kinds: &kind::Registry,
    ) -> Result<Self, DynamicsError> {
        Ok(match model {
            ModelSetup::Plugin {
                model,
                state_dim,
                input_dim,
                disturbance_dim,
            } => {
                let name = model.kind.as_str();
                let kind = kinds
                    .model(name)
                    .ok_or_else(|| DynamicsError::UnknownKind(name.to_string()))?;
                let built = kind.build(&model.params, sampling_period_s)?;
                let shape = ModelShape::of(built.as_ref());
                let dims = (shape.state_dim, shape.input_dim, shape.disturbance_dim());
                let setup = (
                    *state_dim as usize,
                    *input_dim as usize,
                    *disturbance_dim as usize,
                );
                if dims != setup {
                    return Err(DynamicsError::Dimensions {
                        kind: name.to_string(),
                        built: dims,
                        setup,
                    });
                }
                Self::Model(Arc::from(built))
            }
            ModelSetup::Surge { params, substeps } => Self::Surge {
                params: *params,
                substeps: (*substeps).max(1),
            },
        })
    }

    /// The state one sampling period `dt` later, with input `u` and disturbance `w` held.
    pub fn step(
        &self,
        x: &DVector<f64>,
        u: &DVector<f64>,
        w: &DVector<f64>,
        dt: f64,
    ) -> DVector<f64> {
        match self {
            Self::Model(model) => model.step(x, u, w, dt),
            Self::Surge { params, substeps } => {
                let forcing = crate::models::surge::Forcing {
                    u_bar: u[0],
                    plan: None,
                };
                let held = |_: f64| [w[0], w[1]];
                let (q, _) = crate::models::surge::advance(
                    params,
                    *substeps,
                    [x[0], x[1]],
                    (0.0, dt),
                    forcing,
                    &held,
                );
                DVector::from_column_slice(&q)
            }
        }
    }

    /// Whether a state has left the region where a run still means anything.
    pub fn diverged(&self, state: &DVector<f64>) -> bool {
        match self {
            Self::Model(model) => model.diverged(state),
            _ => state
                .iter()
                .any(|x| !x.is_finite() || x.abs() > models::DIVERGENCE_BOUND),
        }
    }
}
