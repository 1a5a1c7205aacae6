//! The built-in thesis controllers that have not moved into kind crates yet, behind the plug-in
//! API's [`Controller`] trait (crate `kind`), until each moves into a crate of its own behind
//! `kind::ControllerKind`.

use kind::checks as linalg;
use numerics::status;

mod tube;

pub use tube::{TubePlatoon, TubePlatoonParams};

pub use kind::controller::{
    Controller, ControllerError, Fallback, NeighbourInfo, SolveStatus, StepContext, StepOutcome,
};

/// Which controller to build, with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerParams {
    TubePlatoon(Box<TubePlatoonParams>),
}

/// Builds the controller described by `spec`.
pub fn build(spec: &ControllerParams) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(match spec {
        ControllerParams::TubePlatoon(p) => Box::new(TubePlatoon::new(p)?),
    })
}
