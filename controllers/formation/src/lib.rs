//! Controller kind `formation`: distributed MPC formation of double-integrator vehicles.
//!
//! Each vehicle is a point mass in 1 to 3 axes (model kind `double_integrator`, [`model`]) and
//! its agent keeps its place `c_i` in a formation that moves at a reference velocity: it
//! minimises, over its next `N` accelerations within the input bound, its distance to where its
//! neighbours' broadcast trajectories put it, its velocity's disagreement with theirs and with
//! the reference, and its effort ([`params::FormationParams`]). The neighbours' trajectories
//! arrive delayed; each is shifted by its age, and moved on at constant velocity past its end.
//! One condensed QP per agent, built once, solved by Clarabel with only its linear term
//! changing ([`program`]).
//!
//! Results: `formation.csv`, `figures/formation_error.png`, and the formation and velocity
//! errors in `summary.json` ([`metrics`]). The scenario is `scenarios/formation-4.toml` in this
//! crate's folder; `README.md` beside it says what the run shows.
//!
//! This crate is the worked example of `docs/EXTENDING.md`: it names nothing of the runtime
//! but the plug-in API (`kind`) and the wire's types.

pub mod controller;
pub mod experiment;
pub mod metrics;
pub mod model;
pub mod params;
pub mod program;

use std::path::Path;

use kind::{Controller, ControllerError, ControllerKind, FieldError, Fleet, KindError, RunView};
use msgs::coordinator_to_all::AgentSetup;
use serde_json::{Map, Value};

pub use model::{DoubleIntegrator, DoubleIntegratorKind};
pub use params::FormationParams;

/// The controller kind.
#[derive(Debug)]
pub struct FormationKind;

impl ControllerKind for FormationKind {
    const NAME: &'static str = "formation";
    type Params = FormationParams;

    fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError> {
        params::validate(params, fleet)
    }

    fn build(
        params: &Self::Params,
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError> {
        Ok(Box::new(controller::FormationMpc::new(params, agent)?))
    }

    fn describe(params: &Self::Params) -> String {
        format!("N={}", params.horizon)
    }

    fn metrics(params: &Self::Params, run: &RunView<'_>) -> Map<String, Value> {
        metrics::metrics(params, run)
    }

    fn write_results(
        params: &Self::Params,
        run: &RunView<'_>,
        dir: &Path,
    ) -> Result<(), KindError> {
        metrics::write_results(params, run, dir)
    }

    fn experiments() -> &'static [kind::Experiment] {
        &[experiment::DELAYS]
    }
}
