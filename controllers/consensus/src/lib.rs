//! Thesis Chapter 4: the robust DMPC consensus protocol and its two baselines, one crate.
//!
//! - [`RobustConsensus`]: the robust DMPC consensus protocol of Section 4.4, problem (4.16),
//!   solved as a second-order cone program (the dense condensed form by `numerics::cone_qp`
//!   where it applies, else Clarabel);
//! - [`Predesigned`]: the unconstrained protocol of \[68\] on raw delayed neighbour states;
//! - [`Bounded`]: the saturated protocol of \[169\] (thesis Example 1) on the same information.
//!
//! Compute budget (`step_budget_ms`, `kind::StepContext::deadline`): [`RobustConsensus`] still
//! takes its exact shortcuts after the deadline (`c = 0`, the input relaxation, the proof of
//! infeasibility: microseconds each, and their answer is the optimum), skips the condensed
//! problem and Clarabel once the deadline has passed, and gives Clarabel the time left as its
//! `time_limit`; out of time it returns the shifted previous solution (4.19), or the predesigned
//! law before any, with status `MaxTime`. The baselines have no solver and nothing to cut.
//!
//! Sign convention (THESIS-NOTES note 5): `u = K sum_j a_ij (x_i - x_j) + c`, the `+` form, for
//! which the printed gains satisfy Lemma 4.1.
//!
//! The three controller kinds ([`kinds`]) read their `[controller]` section and predict with the
//! fleet's linear model (crate `linear`); their runs report the disagreement `D(t)`
//! ([`disagreement`]); `fleet reproduce ch4` is [`experiment`]; [`scale`] generates the fleets
//! of any size `fleet bench scale` runs.

use kind::checks as linalg;
use nalgebra::DMatrix;
use numerics::{box_qp, cholesky, cone_qp, status};

mod assumed;
mod baselines;
mod condensed_cones;
pub mod disagreement;
pub mod experiment;
mod input_relaxation;
pub mod kinds;
mod law_feasible;
mod polytopic;
mod qp_layout;
mod robust_consensus;
pub mod scale;
mod terminal_multiplier;
mod terminal_reach;

#[cfg(test)]
mod tests;

pub use assumed::{assumed_trajectory, assumed_trajectory_into};
pub use baselines::{Bounded, Predesigned};
pub use condensed_cones::{CondensedProgram, CondensedShape};
pub use cone_qp::NotSolved as DenseNotSolved;
pub use polytopic::{ConicProgram, IntervalQp, PolytopicError};
pub use robust_consensus::{PlanMemory, RobustConsensus, SolveOptions, SolvePaths};

pub use kind::controller::{
    Controller, ControllerError, Fallback, NeighbourInfo, SolveStatus, StepContext, StepOutcome,
};

/// Which of the three controllers, with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum ConsensusParams {
    RobustConsensus(RobustConsensusParams),
    Predesigned(BaselineParams),
    Bounded(BaselineParams),
}

/// Parameters of the robust DMPC consensus controller (Section 4.4).
#[derive(Debug, Clone, PartialEq)]
pub struct RobustConsensusParams {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Predesigned consensus gain `K` (m x n), `+` sign convention.
    pub gain_k: DMatrix<f64>,
    /// Prediction horizon `N`.
    pub horizon: usize,
    /// Radius of the estimation error set `Delta` (tube (4.16e)).
    pub eta: f64,
    /// `epsilon^2` of the terminal set (4.14).
    pub epsilon_squared: f64,
    /// `S` of the terminal set (4.14), positive definite.
    pub terminal_weight_s: DMatrix<f64>,
    /// `P_i` of the cost (4.15), positive definite.
    pub cost_weight_p: DMatrix<f64>,
    /// Input bound: `||u||_inf <= u_max`.
    pub u_max: f64,
    /// `M` in (4.14).
    pub fleet_size: usize,
    /// Extra predicted states broadcast beyond `x(N)` (= largest delay on this agent's outgoing
    /// links), so a neighbour can shift by the delay without running out.
    pub broadcast_extension: usize,
}

/// Parameters of the baseline protocols.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineParams {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Consensus gain (`K` for \[68\], `K'` for \[169\]), `+` sign convention.
    pub gain_k: DMatrix<f64>,
    /// Input bound used by the saturated protocol (ignored by the predesigned one).
    pub u_max: f64,
}

/// Builds the controller described by `spec`.
pub fn build(spec: &ConsensusParams) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(match spec {
        ConsensusParams::RobustConsensus(p) => Box::new(RobustConsensus::new(p)?),
        ConsensusParams::Predesigned(p) => Box::new(Predesigned::new(p)?),
        ConsensusParams::Bounded(p) => Box::new(Bounded::new(p)?),
    })
}
