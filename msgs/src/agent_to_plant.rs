//! What an agent tells the plant: that it is ready, and its answer to each tick.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;
use crate::tube_platoon::AncillaryPlan;

/// Longest input sequence accepted.
pub const MAX_INPUT_SEQUENCE: usize = 10_000;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum AgentToPlant {
    /// The agent has its setup and its subscriptions; the plant may start ticking.
    Ready { agent: VesselId },
    /// The agent is done with `tick`. `inputs` is the sequence to apply from this tick on
    /// (`inputs[0]` now, the rest at the following ticks until the agent sends another);
    /// empty when the agent did not compute at this tick and the plant keeps its last sequence.
    Done {
        agent: VesselId,
        tick: u64,
        inputs: Vec<Vec<f64>>,
        /// Chapter 6: the ancillary law for this tick's interval (`inputs[0]` is `u_bar`).
        ancillary: Option<AncillaryPlan>,
    },
}

impl Validate for AgentToPlant {
    fn validate(&self) -> Result<(), ValidationError> {
        let AgentToPlant::Done {
            inputs, ancillary, ..
        } = self
        else {
            return Ok(());
        };
        if let Some(plan) = ancillary {
            plan.check()?;
            if inputs.is_empty() {
                return Err(ValidationError::new(
                    "ancillary",
                    "an ancillary plan needs the nominal input inputs[0]",
                ));
            }
        }
        if inputs.len() > MAX_INPUT_SEQUENCE {
            return Err(ValidationError::new("inputs", "sequence too long"));
        }
        let Some(first) = inputs.first() else {
            return Ok(());
        };
        if first.is_empty() || inputs.iter().any(|u| u.len() != first.len()) {
            return Err(ValidationError::new(
                "inputs",
                "inputs of unequal or zero length",
            ));
        }
        inputs.iter().try_for_each(|u| check_finite("inputs", u))
    }
}
