//! Per-agent consensus controllers (thesis Chapter 4).
//!
//! The agent runtime calls [`Controller::step`] once per tick at which the agent computes. It
//! hands over the measured state and the latest *delivered* broadcast of every neighbour (the
//! runtime's inbox already applied the communication delay); the controller returns the inputs
//! to apply and the predicted trajectory to broadcast. Pure library code: no IPC, no clocks
//! other than the step-time measurement.
//!
//! Implementations:
//! - [`RobustConsensus`]: the robust DMPC consensus protocol of Section 4.4, problem (4.16),
//!   solved as a second-order cone program with Clarabel;
//! - [`Predesigned`]: the unconstrained protocol of \[68\] on raw delayed neighbour states;
//! - [`Bounded`]: the saturated protocol of \[169\] (thesis Example 1) on the same information.
//!
//! Sign convention (THESIS-NOTES note 5): `u = K sum_j a_ij (x_i - x_j) + c`, the `+` form, for
//! which the printed gains satisfy Lemma 4.1.

use nalgebra::{DMatrix, DVector};

mod assumed;
mod baselines;
mod box_qp;
mod cholesky;
mod condensed_cones;
mod cone_qp;
mod dlmpc;
mod input_relaxation;
mod kernels;
mod law_feasible;
mod linalg;
mod minmax;
mod polytopic;
mod qp_layout;
mod robust_consensus;
mod status;
mod terminal_multiplier;
mod terminal_reach;
mod tube;

#[cfg(test)]
mod tests;

pub use assumed::{assumed_trajectory, assumed_trajectory_into};
pub use baselines::{Bounded, Predesigned};
pub use condensed_cones::{CondensedProgram, CondensedShape};
pub use cone_qp::NotSolved as DenseNotSolved;
pub use dlmpc::{Dlmpc, DlmpcParams};
pub use minmax::{MinMaxParams, TriggerCost};
pub use polytopic::{ConicProgram, IntervalQp, PolytopicError};
pub use robust_consensus::{PlanMemory, RobustConsensus, SolveOptions, SolvePaths};
pub use tube::{TubePlatoon, TubePlatoonParams};

/// What an agent knows about one neighbour at the current tick.
#[derive(Debug, Clone, Copy)]
pub struct NeighbourInfo<'a> {
    /// Neighbour agent id.
    pub id: u16,
    /// Edge weight `a_ij`.
    pub weight: f64,
    /// Tick at which the neighbour computed and sent `states`.
    pub sent_tick: u64,
    /// The neighbour's broadcast predicted trajectory: `states[k] = x_j(k | sent_tick)`.
    pub states: &'a [DVector<f64>],
}

/// Everything a controller needs for one step.
#[derive(Debug, Clone, Copy)]
pub struct StepContext<'a> {
    /// Current tick `t`.
    pub tick: u64,
    /// Measured state `x_i(t)`.
    pub state: &'a DVector<f64>,
    /// Latest delivered broadcast of every neighbour (delay already applied by the inbox).
    pub neighbours: &'a [NeighbourInfo<'a>],
}

/// Outcomes and fallbacks are the ones the agent reports on the wire: one definition serves both.
/// `SolveStatus::Skipped` is the runtime's (no computation at this tick); a controller never
/// returns it.
pub use msgs::agent_to_coordinator::{FallbackKind as Fallback, SolveStatus};

/// Result of one controller step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    /// Inputs to apply from this tick on; `inputs[0]` is applied now.
    pub inputs: Vec<DVector<f64>>,
    /// Trajectory to broadcast, `broadcast[0] = x_i(t)`.
    pub broadcast: Vec<DVector<f64>>,
    pub status: SolveStatus,
    /// Cost (4.15) of the returned plan, `sum_k c(k)' P c(k)` (0 for the baselines).
    pub cost: f64,
    /// `Some` when the solver gave no usable solution.
    pub fallback: Option<Fallback>,
    /// Wall-clock time of the whole step, microseconds.
    pub solve_time_us: u64,
    /// Chapter 6: the ancillary plan the plant applies over this tick's interval.
    pub ancillary: Option<msgs::tube_platoon::AncillaryPlan>,
    /// Ticks the plan covers before the agent computes again: 1 for periodic controllers, the
    /// chosen triggering interval `H*` for self-triggered ones (Algorithm 1 step 14).
    pub hold_ticks: u64,
    /// Whether a consistency constraint (Chapter 3, (3.4d)) was active in the applied plan.
    pub consistency_active: bool,
}

/// A per-agent controller called by the agent runtime.
pub trait Controller: Send {
    /// Trajectory neighbours assume for an agent before its first broadcast (thesis Algorithm 2:
    /// `{x(0), A x(0), ..., A^{N-1} x(0)}`, and beyond), given that agent's initial state. The
    /// runtime seeds each neighbour's slot with it at tick 0 (Assumption 4.3: `tau(0) = 0`).
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>>;
    /// One control step at `ctx.tick`.
    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError>;
    /// Short name for logs and result files.
    fn name(&self) -> &'static str;
    /// Takes a step's outcome back once the runtime is done with it, so that the next step
    /// can fill its vectors instead of allocating new ones (a fleet's agents step thousands of
    /// times a second, and the allocator was about 6 % of a 100-agent fleet's samples). A
    /// controller that does not reuse them drops them.
    fn recycle(&mut self, outcome: StepOutcome) {
        drop(outcome);
    }
    /// Values per broadcast state (the state dimension unless the controller sends more).
    fn broadcast_dim(&self, state_dim: usize) -> usize {
        state_dim
    }
    /// What the controller alone knows about its last step (Chapter 5: Lyapunov value, ESO
    /// estimate), sent to the coordinator after the step report. None by default.
    fn diagnostics(&self) -> Option<msgs::agent_to_coordinator::StepDiagnostics> {
        None
    }
    /// Whether a neighbour whose broadcast has aged out (see `runtime::age_out_ticks`) may be
    /// left out of the problem. A platoon follower cannot drop its predecessor: it keeps the
    /// extension of the last broadcast instead.
    fn drops_aged_neighbours(&self) -> bool {
        true
    }
}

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

/// Programming or data errors. A solver status other than `Solved` is not an error.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("dimension mismatch in {what}: expected {expected:?}, found {found:?}")]
    DimensionMismatch {
        what: &'static str,
        expected: (usize, usize),
        found: (usize, usize),
    },
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    #[error("non-finite values in {what}")]
    NonFinite { what: &'static str },
    #[error("neighbour {id}: empty broadcast")]
    EmptyBroadcast { id: u16 },
    #[error(
        "neighbour {id}: broadcast sent at tick {sent_tick}, after the current tick {now_tick}"
    )]
    BroadcastFromFuture {
        id: u16,
        sent_tick: u64,
        now_tick: u64,
    },
    #[error("the neighbour weights sum to {0}, consensus needs a positive sum")]
    NonPositiveWeightSum(f64),
    #[error("solver setup failed: {0}")]
    SolverSetup(String),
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
