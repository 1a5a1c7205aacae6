//! What each agent reports to the coordinator: one record per tick, and totals when it leaves.

use serde::{Deserialize, Serialize};

use crate::codec::{Validate, ValidationError};
use crate::ids::VesselId;

/// The outcome of the agent's controller at one tick, as named in `agents.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum SolveStatus {
    Solved,
    AlmostSolved,
    MaxIterations,
    MaxTime,
    PrimalInfeasible,
    DualInfeasible,
    NumericalError,
    InsufficientProgress,
    /// The controller has no optimisation (a baseline law).
    NotSolved,
    /// The agent did not compute at this tick (between self-triggered instants).
    Skipped,
}

impl SolveStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::AlmostSolved => "almost_solved",
            Self::MaxIterations => "max_iterations",
            Self::MaxTime => "max_time",
            Self::PrimalInfeasible => "primal_infeasible",
            Self::DualInfeasible => "dual_infeasible",
            Self::NumericalError => "numerical_error",
            Self::InsufficientProgress => "insufficient_progress",
            Self::NotSolved => "not_solved",
            Self::Skipped => "skipped",
        }
    }

    /// Whether the solver's primal solution is used as is.
    pub fn is_usable(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }

    /// Whether this status means the optimiser failed (and a fallback was needed).
    pub fn is_failure(self) -> bool {
        !matches!(
            self,
            Self::Solved | Self::AlmostSolved | Self::NotSolved | Self::Skipped
        )
    }
}

/// The documented fallback an agent applied instead of an optimal solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum FallbackKind {
    /// The previous solution shifted by one step, extended with the predesigned law.
    ShiftedCandidate,
    /// No previous solution: the predesigned law, saturated to the input bound.
    PredesignedSaturated,
    /// The controller's own auxiliary law, saturated to the input bound (one that satisfies the
    /// controller's stability constraint by construction).
    AuxiliaryLaw,
}

impl FallbackKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::ShiftedCandidate => "shifted_candidate",
            Self::PredesignedSaturated => "predesigned_saturated",
            Self::AuxiliaryLaw => "auxiliary_law",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    pub agent: VesselId,
    pub tick: u64,
    pub triggered: bool,
    pub solve_time_us: u64,
    pub status: SolveStatus,
    pub cost: f64,
    pub fallback: Option<FallbackKind>,
    /// Ticks the plan computed here covers (`H*` of a self-triggered controller, 1 for a
    /// periodic one); 0 at a skipped tick.
    pub hold_ticks: u32,
    /// Whether the consistency constraint (3.4d) was active in the applied plan; false at a
    /// skipped tick.
    pub consistency_active: bool,
    /// Whether the step missed its compute budget (took longer, or returned its fallback
    /// because of it); false without a budget and at a skipped tick.
    pub budget_missed: bool,
}

/// Counters an agent keeps over its whole life.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentTotals {
    pub trajectories_sent: u64,
    pub trajectories_delivered: u64,
    pub dropped_invalid: u64,
    /// Own trajectories lost to a `drop` fault.
    pub dropped_by_fault: u64,
    /// Own trajectories held back by a `delay` fault.
    pub delayed_by_fault: u64,
    /// Neighbour trajectories left out of a step because they had aged out.
    pub aged_out: u64,
    /// Tick messages skipped because a newer one was already there (after a stall).
    pub ticks_skipped: u64,
    /// Steps that missed the agent's compute budget (`StepReport::budget_missed`).
    pub budget_misses: u64,
    /// The agent process's CPU time until it finished.
    pub cpu: crate::clock::CpuTime,
}

/// What only the controller knows about its step (a Lyapunov value, an observer's estimate), as
/// its kind's own bytes: only the kind decodes them, in its metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepDiagnostics {
    pub agent: VesselId,
    pub tick: u64,
    pub payload: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum AgentReport {
    Step(StepReport),
    Diagnostics(StepDiagnostics),
    Finished {
        agent: VesselId,
        pid: u32,
        totals: AgentTotals,
    },
}

impl Validate for AgentReport {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            // A cost may legitimately be +inf only if a controller says so; we do not allow NaN.
            AgentReport::Step(step) if step.cost.is_nan() => {
                Err(ValidationError::new("cost", "NaN"))
            }
            _ => Ok(()),
        }
    }
}
