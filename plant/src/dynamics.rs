//! Vessel dynamics. Continuous models are integrated with classic RK4 at a sub-step of the
//! sampling period, the input and disturbance held over the period (zero-order hold). The
//! Chapter 3 oscillator is discrete and stepped with the shared `models::Oscillator`, the same
//! function the agents predict with.

use std::sync::Arc;

use models::{Oscillator, VesselModel};
use msgs::auv::AuvParams;
use msgs::coordinator_to_all::ModelSetup;
use msgs::tube_platoon::SurgeParams;
use nalgebra::DVector;

/// A model setup the plant cannot step.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsError {
    #[error("model kind `{0}` is not in this build's registry")]
    UnknownKind(String),
    #[error(transparent)]
    Build(#[from] kind::ModelBuildError),
    #[error("the {kind} model has dimensions {built:?}, the setup says {setup:?}")]
    Dimensions {
        kind: String,
        built: (usize, usize),
        setup: (usize, usize),
    },
}

#[derive(Debug, Clone)]
pub enum Dynamics {
    /// `x+ = f(x, u, d)` with `d = [w, v]` (thesis Section 3.5); `T` is the `dt` of [`Self::step`].
    Oscillator {
        mass: f64,
        stiffness: f64,
        damping: f64,
    },
    /// Thesis (6.2); see [`crate::models::surge`].
    Surge { params: SurgeParams, substeps: u32 },
    /// The Chapter 5 AUV, see [`crate::models::auv`].
    Auv3Dof { params: AuvParams, substeps: u32 },
    /// A model kind from the registry.
    Model(Arc<dyn VesselModel>),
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
            } => {
                let name = model.kind.as_str();
                let kind = kinds
                    .model(name)
                    .ok_or_else(|| DynamicsError::UnknownKind(name.to_string()))?;
                let built = kind.build(&model.params, sampling_period_s)?;
                let dims = (built.states().len(), built.inputs().len());
                let setup = (*state_dim as usize, *input_dim as usize);
                if dims != setup {
                    return Err(DynamicsError::Dimensions {
                        kind: name.to_string(),
                        built: dims,
                        setup,
                    });
                }
                Self::Model(Arc::from(built))
            }
            ModelSetup::Oscillator {
                mass,
                stiffness,
                damping,
            } => Self::Oscillator {
                mass: *mass,
                stiffness: *stiffness,
                damping: *damping,
            },
            ModelSetup::Surge { params, substeps } => Self::Surge {
                params: *params,
                substeps: (*substeps).max(1),
            },
            ModelSetup::Auv3Dof { params, substeps } => Self::Auv3Dof {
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
            Self::Oscillator {
                mass,
                stiffness,
                damping,
            } => {
                let model = Oscillator {
                    mass: *mass,
                    stiffness: *stiffness,
                    damping: *damping,
                    sampling_period_s: dt,
                };
                // Shapes come from the validated setup (n = 2, m = 1, d = [w, v]); a short
                // vector reads as zero rather than panicking.
                let at = |v: &DVector<f64>, i: usize| v.get(i).copied().unwrap_or(0.0);
                let next = model.step([at(x, 0), at(x, 1)], at(u, 0), [at(w, 0), at(w, 1)]);
                DVector::from_column_slice(&next)
            }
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
            Self::Auv3Dof { params, substeps } => {
                // An additive disturbance is not meaningful for the AUV; the ocean current is
                // handled by `Vessel::advance`. A zero `w` here is the nominal model.
                crate::models::auv::step(params, *substeps, x, u, 0.0, dt, false).0
            }
        }
    }

    /// Whether a state has left the region where a run still means anything.
    pub fn diverged(&self, state: &DVector<f64>) -> bool {
        match self {
            Self::Auv3Dof { .. } => crate::models::auv::diverged(state),
            Self::Model(model) => model.diverged(state),
            _ => state
                .iter()
                .any(|x| !x.is_finite() || x.abs() > models::DIVERGENCE_BOUND),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oscillator_steps_the_shared_model_with_d_equal_w_v() {
        let setup = ModelSetup::Oscillator {
            mass: 1.0,
            stiffness: 0.33,
            damping: 1.1,
        };
        let dynamics = Dynamics::from_setup(&setup, 0.3, &kinds::REGISTRY).expect("built in");
        let (x, u, d) = ([1.5, 0.7], -0.4, [0.15, 0.1]);
        let next = dynamics.step(
            &DVector::from_column_slice(&x),
            &DVector::from_element(1, u),
            &DVector::from_column_slice(&d),
            0.3,
        );
        // By hand: x1+ = 1.5 + 0.3 * 0.7; x2+ = 0.7 - 0.3 (0.33 e^-1.5 1.5 + 1.1 * 0.7 + 0.4
        // + 0.1 * 0.7 - 0.15).
        let force = 0.33 * (-1.5f64).exp() * 1.5 + 0.77 + 0.4 + 0.07 - 0.15;
        assert!((next[0] - 1.71).abs() < 1e-12, "{}", next[0]);
        assert!((next[1] - (0.7 - 0.3 * force)).abs() < 1e-12, "{}", next[1]);
        let expected = Oscillator::thesis().step(x, u, d);
        assert_eq!(next.as_slice(), &expected);
    }
}
