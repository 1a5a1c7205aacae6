//! The built-in thesis controllers, behind the plug-in API's [`Controller`] trait (crate
//! `kind`): Chapters 3, 5 and 6 here, Chapter 4's from its crate (`controllers/consensus`),
//! until each moves behind `kind::ControllerKind`.

use kind::checks as linalg;
use numerics::status;

mod dlmpc;
mod minmax;
mod tube;

pub use consensus::{
    assumed_trajectory, assumed_trajectory_into, BaselineParams, Bounded, CondensedProgram,
    CondensedShape, ConicProgram, DenseNotSolved, IntervalQp, PlanMemory, PolytopicError,
    Predesigned, RobustConsensus, RobustConsensusParams, SolveOptions, SolvePaths,
};
pub use dlmpc::{Dlmpc, DlmpcParams};
pub use minmax::{MinMaxParams, TriggerCost};
pub use tube::{TubePlatoon, TubePlatoonParams};

pub use kind::controller::{
    Controller, ControllerError, Fallback, NeighbourInfo, SolveStatus, StepContext, StepOutcome,
};

/// Which controller to build, with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerParams {
    RobustConsensus(RobustConsensusParams),
    Predesigned(BaselineParams),
    Bounded(BaselineParams),
    TubePlatoon(Box<TubePlatoonParams>),
    /// Self-triggered min-max DMPC (Chapter 3).
    MinMax(MinMaxParams),
    Dlmpc(Box<DlmpcParams>),
}

/// Builds the controller described by `spec`.
pub fn build(spec: &ControllerParams) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(match spec {
        ControllerParams::RobustConsensus(p) => Box::new(RobustConsensus::new(p)?),
        ControllerParams::Predesigned(p) => Box::new(Predesigned::new(p)?),
        ControllerParams::Bounded(p) => Box::new(Bounded::new(p)?),
        ControllerParams::TubePlatoon(p) => Box::new(TubePlatoon::new(p)?),
        ControllerParams::MinMax(p) => Box::new(minmax::MinMax::new(p)?),
        ControllerParams::Dlmpc(p) => Box::new(Dlmpc::new(p)?),
    })
}
