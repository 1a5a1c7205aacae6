//! The controller a kind builds for each agent, and what it sees and returns each step.
//!
//! The agent runtime calls [`Controller::step`] once per tick at which the agent computes. It
//! hands over the measured state and the latest *delivered* broadcast of every neighbour (the
//! runtime's inbox already applied the communication delay); the controller returns the inputs
//! to apply and the predicted trajectory to broadcast. Pure library code: no IPC, no clocks
//! other than the step-time measurement and the step's deadline.
//!
//! # The compute budget
//!
//! A scenario may give each step a compute budget (`[controller] step_budget_ms`, or a
//! vessel's own `step_budget_ms`). The runtime then hands the controller the instant by which
//! the step must have returned ([`StepContext::deadline`]). A controller that honours it stops
//! its solver in time (Clarabel's `time_limit`, a check between the iterations of a sequential
//! convex programme, [`StepContext::expired`] before an expensive stage), returns what its kind
//! documents for a step cut short (its usual [`Fallback`] with `fallback: Some(..)`, or the best
//! feasible iterate found so far) with a status such as [`SolveStatus::MaxTime`], and sets
//! [`StepOutcome::budget_missed`]. The runtime also marks a step that took longer than its
//! budget, whatever the controller says, so a controller that ignores the deadline is still
//! counted; without a budget the deadline is `None` and nothing changes.

use std::time::{Duration, Instant};

use nalgebra::DVector;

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
    /// When the step must have returned (its compute budget after its start), `None` without a
    /// budget. See the module documentation for what a controller does with it.
    pub deadline: Option<Instant>,
}

impl StepContext<'_> {
    /// Time left until [`Self::deadline`] (zero once it has passed); `None` without a budget.
    pub fn remaining(&self) -> Option<Duration> {
        remaining(self.deadline)
    }

    /// Whether the deadline has passed (never without a budget).
    pub fn expired(&self) -> bool {
        expired(self.deadline)
    }
}

/// Time left until `deadline` (zero once it has passed); `None` without one. For the parts of
/// a controller that keep the deadline apart from the [`StepContext`].
pub fn remaining(deadline: Option<Instant>) -> Option<Duration> {
    deadline.map(|at| at.saturating_duration_since(Instant::now()))
}

/// Whether `deadline` has passed (never when there is none).
pub fn expired(deadline: Option<Instant>) -> bool {
    deadline.is_some_and(|at| Instant::now() >= at)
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
    /// Robust MPC: the ancillary law the plant applies over this tick's interval, around the
    /// nominal `inputs[0]` (`models::ancillary`).
    pub ancillary: Option<msgs::agent_to_plant::AncillaryPlan>,
    /// Ticks the plan covers before the agent computes again: 1 for periodic controllers, the
    /// chosen triggering interval for self-triggered ones.
    pub hold_ticks: u64,
    /// Whether a constraint that keeps the plan close to the last broadcast (a consistency
    /// constraint) was active in the applied plan.
    pub consistency_active: bool,
    /// Whether the step was cut short by its deadline ([`StepContext::deadline`]): the
    /// controller sets it when it returned because of the budget; the runtime also sets it
    /// when the step took longer than its budget. Always false without a budget.
    pub budget_missed: bool,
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
    /// What the controller alone knows about its last step (a Lyapunov value, an observer's
    /// estimate), as its kind's own bytes (`kind::encode_params`); the runtime sends them to the
    /// coordinator after the step report, and the kind's metrics read them back
    /// (`RunView::diagnostics`). None by default.
    fn diagnostics(&self) -> Option<Vec<u8>> {
        None
    }
    /// Most nominal points of the ancillary plans the controller sends (to size the agent's
    /// answer port); `None` when it sends none.
    fn ancillary_points(&self) -> Option<usize> {
        None
    }
    /// Whether a neighbour whose broadcast has aged out (see `agent::step_core::age_out_ticks`) may be
    /// left out of the problem. A follower in a chain cannot drop its predecessor: it keeps the
    /// extension of the last broadcast instead.
    fn drops_aged_neighbours(&self) -> bool {
        true
    }
}

/// The fleet's model section as the agent's setup carries it, decoded as the model kind `model`
/// reads it (`P`, its `Params`): for a controller kind that predicts with the model it ships.
pub fn model_section<P: crate::Section>(
    agent: &msgs::coordinator_to_all::AgentSetup,
    model: &str,
) -> Result<P, ControllerError> {
    let setup = &agent.model.model;
    if setup.kind.as_str() != model {
        return Err(ControllerError::invalid(
            "model.kind",
            format!("needs the `{model}` model, not `{}`", setup.kind),
        ));
    }
    msgs::decode_section(&setup.params).map_err(|e| ControllerError::invalid("model", e))
}

/// A vessel's own table of the model's parameters (`ModelKind::Vessel`, `V`) from its bytes:
/// the agent's own ([`msgs::coordinator_to_all::ModelSetup::vessel`]) or a neighbour's.
pub fn vessel_table<V: crate::Section>(bytes: &[u8]) -> Result<V, ControllerError> {
    msgs::decode_section(bytes).map_err(|e| ControllerError::invalid("vessel", e))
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
    #[error("the neighbour weights sum to {0}, an average needs a positive sum")]
    NonPositiveWeightSum(f64),
    #[error("solver setup failed: {0}")]
    SolverSetup(String),
}

impl ControllerError {
    /// [`ControllerError::InvalidParameter`] with any displayable reason.
    pub fn invalid(name: &'static str, reason: impl std::fmt::Display) -> Self {
        Self::InvalidParameter {
            name,
            reason: reason.to_string(),
        }
    }
}
