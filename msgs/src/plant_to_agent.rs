//! The plant's clock: every tick it publishes each vessel's measured state.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasuredState {
    pub vessel: VesselId,
    pub state: Vec<f64>,
}

/// Whether the run goes on. `Finished` is sent once after the last tick: agents exit on it.
/// `Aborted` likewise, when the run cannot go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RunPhase {
    Running,
    Finished,
    /// The run was cut short (the coordinator died): agents exit without waiting for anyone.
    Aborted,
}

/// Tick `tick` has started: these are the states at time `time_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantTick {
    pub tick: u64,
    pub time_s: f64,
    pub phase: RunPhase,
    pub states: Vec<MeasuredState>,
}

impl PlantTick {
    /// The state measured for `vessel`, if the plant has it.
    pub fn state_of(&self, vessel: VesselId) -> Option<&[f64]> {
        self.states
            .iter()
            .find(|s| s.vessel == vessel)
            .map(|s| s.state.as_slice())
    }
}

impl Validate for PlantTick {
    fn validate(&self) -> Result<(), ValidationError> {
        if !self.time_s.is_finite() {
            return Err(ValidationError::new("time_s", "not finite"));
        }
        for measured in &self.states {
            if measured.state.is_empty() {
                return Err(ValidationError::new("states", "empty state"));
            }
            check_finite("states", &measured.state)?;
        }
        Ok(())
    }
}
