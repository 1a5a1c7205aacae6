//! What an agent tells the plant: that it is ready, and its answer to each tick.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;

/// Most points an ancillary plan may carry for one interval.
pub const MAX_PLAN_POINTS: usize = 1_000;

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
        /// When the agent sent it, on its host's monotonic clock (`CLOCK_MONOTONIC`, ns): a
        /// real-time plant times the answer from this, not from when it happened to look.
        sent_ns: u64,
        inputs: Vec<Vec<f64>>,
        /// Robust MPC: the ancillary law for this tick's interval (`inputs[0]` is `u_bar`).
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

/// What the plant applies over one sampling interval `[t_k, t_k + T)` besides `u_bar =
/// inputs[0]`: `u(t) = u_bar - gain (q(t) - q_bar(t))`, `q_bar` interpolated linearly between
/// `nominal_states`, which are evenly spaced over the interval, first at `t_k`, last at
/// `t_k + T` (robust MPC's ancillary law; the model evaluates it at its integrator's stages,
/// `models::ancillary`). A zero gain makes the plant apply `u_bar` and only measure the deviation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AncillaryPlan {
    pub nominal_states: Vec<Vec<f64>>,
    /// `m x n`, row by row.
    pub gain: Vec<Vec<f64>>,
}

impl AncillaryPlan {
    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        let points = self.nominal_states.len();
        if !(2..=MAX_PLAN_POINTS).contains(&points) {
            return Err(ValidationError::new(
                "ancillary.nominal_states",
                format!("{points} points, need 2..={MAX_PLAN_POINTS}"),
            ));
        }
        let n = self.nominal_states[0].len();
        if n == 0 || self.nominal_states.iter().any(|s| s.len() != n) {
            return Err(ValidationError::new(
                "ancillary.nominal_states",
                "states of unequal or zero length",
            ));
        }
        if self.gain.is_empty() || self.gain.iter().any(|row| row.len() != n) {
            return Err(ValidationError::new(
                "ancillary.gain",
                "rows must have the state's length",
            ));
        }
        self.nominal_states
            .iter()
            .chain(&self.gain)
            .try_for_each(|v| check_finite("ancillary", v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_plans_are_refused() {
        let good = AncillaryPlan {
            nominal_states: vec![vec![0.0, 1.0], vec![0.1, 1.0]],
            gain: vec![vec![10.0, 20.0]],
        };
        assert!(good.check().is_ok());
        let mut one_point = good.clone();
        one_point.nominal_states.pop();
        assert!(one_point.check().is_err());
        let mut ragged = good.clone();
        ragged.gain[0].pop();
        assert!(ragged.check().is_err());
        let mut nan = good;
        nan.nominal_states[1][0] = f64::NAN;
        assert!(nan.check().is_err());
    }
}
