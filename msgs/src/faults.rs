//! Faults injected into a run on purpose, as they travel between processes: the scripted ones
//! the plant pauses for (lockstep), and the link faults the coordinator hands an agent.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, ValidationError};
use crate::ids::VesselId;

/// What happens to one agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FaultKind {
    /// SIGKILL: the process dies without cleaning up, as a crashed computer would.
    Kill,
    /// SIGSTOP, then SIGCONT after `for_s` simulated seconds (real time: scaled wall time;
    /// lockstep: once the fleet, running on without the agent, has advanced that many
    /// seconds of ticks), as a frozen computer would.
    Stall { for_s: f64 },
    /// A new agent process for a vessel whose agent is down.
    Restart,
    /// Every message out of the agent leaves `extra_ticks` later, for `for_ticks` ticks.
    Delay { extra_ticks: u32, for_ticks: u64 },
    /// A `fraction` of the agent's outgoing messages is lost, for `for_ticks` ticks.
    Drop { fraction: f64, for_ticks: u64 },
}

impl FaultKind {
    /// The name used in scenario files, on the command line and in `summary.json`.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::Kill => "kill",
            FaultKind::Stall { .. } => "stall",
            FaultKind::Restart => "restart",
            FaultKind::Delay { .. } => "delay",
            FaultKind::Drop { .. } => "drop",
        }
    }

    /// The link fault an agent applies itself, if this is one.
    pub fn link_fault(&self) -> Option<(LinkFault, u64)> {
        match *self {
            FaultKind::Delay {
                extra_ticks,
                for_ticks,
            } => Some((LinkFault::Delay { extra_ticks }, for_ticks)),
            FaultKind::Drop {
                fraction,
                for_ticks,
            } => Some((LinkFault::Drop { fraction }, for_ticks)),
            _ => None,
        }
    }

    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        match *self {
            FaultKind::Stall { for_s } if !(for_s.is_finite() && for_s > 0.0) => Err(
                ValidationError::new("fault.for_s", "must be finite and positive"),
            ),
            FaultKind::Drop { fraction, .. } => LinkFault::Drop { fraction }.check(),
            _ => Ok(()),
        }
    }
}

/// A fault of the scenario's `[[fault]]` list, at its tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScriptedFault {
    /// Position in the scenario's list (names the fault in events and replies).
    pub index: u32,
    pub tick: u64,
    pub agent: VesselId,
    pub kind: FaultKind,
    /// Every agent it acts on: for a process fault (kill, stall, restart) those of `agent`'s
    /// process (several when agents are grouped per process), for a link fault `agent` alone.
    pub agents: Vec<VesselId>,
}

/// What an agent does to its own outgoing trajectories while a link fault lasts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LinkFault {
    /// Each message is held back `extra_ticks` ticks before it is published.
    Delay { extra_ticks: u32 },
    /// Each message is dropped with probability `fraction` (a seeded stream per agent).
    Drop { fraction: f64 },
}

impl LinkFault {
    /// As `summary.json` and `[[fault]]` name it.
    pub fn name(&self) -> &'static str {
        match self {
            LinkFault::Delay { .. } => "delay",
            LinkFault::Drop { .. } => "drop",
        }
    }

    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        if let LinkFault::Drop { fraction } = *self {
            check_finite("fault.fraction", [fraction])?;
            if !(0.0..=1.0).contains(&fraction) {
                return Err(ValidationError::new(
                    "fault.fraction",
                    format!("{fraction} is not in [0, 1]"),
                ));
            }
        }
        Ok(())
    }
}
