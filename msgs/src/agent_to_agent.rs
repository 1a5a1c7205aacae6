//! Predicted trajectories that an agent broadcasts to its neighbours.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;

/// Longest trajectory accepted (states), far beyond any horizon a scenario allows.
pub const MAX_TRAJECTORY_STATES: usize = 100_000;

/// The sender's predicted states `x(k | sent_tick)`, k = 0, 1, ..., flattened row by row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub sender: VesselId,
    pub sent_tick: u64,
    pub state_dim: u32,
    #[serde(with = "crate::packed::f64s")]
    pub states: Vec<f64>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.states.len() / self.state_dim.max(1) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The k-th predicted state.
    pub fn state(&self, k: usize) -> &[f64] {
        let n = self.state_dim as usize;
        &self.states[k * n..(k + 1) * n]
    }
}

impl Validate for Trajectory {
    fn validate(&self) -> Result<(), ValidationError> {
        let n = self.state_dim as usize;
        if n == 0 {
            return Err(ValidationError::new("state_dim", "zero"));
        }
        if self.states.is_empty() || !self.states.len().is_multiple_of(n) {
            return Err(ValidationError::new(
                "states",
                format!(
                    "{} values is not a positive multiple of state_dim {n}",
                    self.states.len()
                ),
            ));
        }
        if self.states.len() / n > MAX_TRAJECTORY_STATES {
            return Err(ValidationError::new("states", "too many states"));
        }
        check_finite("states", &self.states)
    }
}
