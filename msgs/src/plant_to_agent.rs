//! The plant's clock: every tick it publishes each vessel's measured state.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;

/// Every vessel's measured state, stored flat: vessel `vessels[i]`'s state is
/// `values[ends[i - 1]..ends[i]]` (from 0 for the first). Every agent decodes the whole tick,
/// so the layout decides what a tick costs the fleet: with one vector per vessel, each agent
/// made a hundred allocations per tick in a hundred-vessel fleet (the allocator took a fifth of
/// the agents' CPU); flat, a tick is three allocations whatever the fleet's size.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MeasuredStates {
    vessels: Vec<VesselId>,
    ends: Vec<u32>,
    #[serde(with = "crate::packed::f64s")]
    values: Vec<f64>,
}

impl MeasuredStates {
    /// Room for `vessels` states of `values` numbers in all.
    pub fn with_capacity(vessels: usize, values: usize) -> Self {
        Self {
            vessels: Vec::with_capacity(vessels),
            ends: Vec::with_capacity(vessels),
            values: Vec::with_capacity(values),
        }
    }

    /// Appends `vessel`'s state.
    pub fn push(&mut self, vessel: VesselId, state: &[f64]) {
        self.values.extend_from_slice(state);
        self.vessels.push(vessel);
        // A tick of more than 4 billion numbers does not fit in a message anyway.
        self.ends
            .push(u32::try_from(self.values.len()).unwrap_or(u32::MAX));
    }

    pub fn len(&self) -> usize {
        self.vessels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vessels.is_empty()
    }

    /// Each vessel with its state, in the order they were pushed.
    pub fn iter(&self) -> impl Iterator<Item = (VesselId, &[f64])> + '_ {
        (0..self.len()).filter_map(|i| Some((self.vessels[i], self.state_at(i)?)))
    }

    /// The state measured for `vessel`, if there is one.
    pub fn state_of(&self, vessel: VesselId) -> Option<&[f64]> {
        let index = self.vessels.iter().position(|v| *v == vessel)?;
        self.state_at(index)
    }

    /// `None` only for a layout that [`Validate`] rejects.
    fn state_at(&self, index: usize) -> Option<&[f64]> {
        let start = match index.checked_sub(1) {
            Some(previous) => *self.ends.get(previous)? as usize,
            None => 0,
        };
        let end = *self.ends.get(index)? as usize;
        self.values.get(start..end)
    }
}

impl Validate for MeasuredStates {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.ends.len() != self.vessels.len() {
            return Err(ValidationError::new(
                "states",
                format!(
                    "{} vessels but {} state ends",
                    self.vessels.len(),
                    self.ends.len()
                ),
            ));
        }
        let mut start = 0u32;
        for &end in &self.ends {
            if end <= start {
                return Err(ValidationError::new("states", "empty or unordered state"));
            }
            start = end;
        }
        if start as usize != self.values.len() {
            return Err(ValidationError::new(
                "states",
                format!(
                    "states end at {start} but {} values came",
                    self.values.len()
                ),
            ));
        }
        check_finite("states", &self.values)
    }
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
    pub states: MeasuredStates,
}

impl PlantTick {
    /// The state measured for `vessel`, if the plant has it.
    pub fn state_of(&self, vessel: VesselId) -> Option<&[f64]> {
        self.states.state_of(vessel)
    }
}

impl Validate for PlantTick {
    fn validate(&self) -> Result<(), ValidationError> {
        if !self.time_s.is_finite() {
            return Err(ValidationError::new("time_s", "not finite"));
        }
        self.states.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(value: u64) -> VesselId {
        VesselId::new(value).expect("valid id")
    }

    #[test]
    fn states_are_found_by_vessel() {
        let mut states = MeasuredStates::default();
        states.push(id(3), &[1.0, 2.0]);
        states.push(id(1), &[3.0]);
        states.push(id(2), &[4.0, 5.0, 6.0]);
        assert_eq!(states.state_of(id(1)), Some(&[3.0][..]));
        assert_eq!(states.state_of(id(2)), Some(&[4.0, 5.0, 6.0][..]));
        assert_eq!(states.state_of(id(3)), Some(&[1.0, 2.0][..]));
        assert_eq!(states.state_of(id(4)), None);
        assert!(states.validate().is_ok());
        let listed: Vec<u16> = states.iter().map(|(v, _)| v.get()).collect();
        assert_eq!(listed, [3, 1, 2]);
    }

    #[test]
    fn inconsistent_layouts_are_rejected() {
        let good = {
            let mut states = MeasuredStates::default();
            states.push(id(1), &[1.0, 2.0]);
            states.push(id(2), &[3.0]);
            states
        };
        let mut short = good.clone();
        short.values.pop();
        let mut unordered = good.clone();
        unordered.ends = vec![2, 2];
        let mut missing_end = good.clone();
        missing_end.ends.pop();
        let mut not_finite = good.clone();
        not_finite.values[1] = f64::NAN;
        for bad in [short, unordered, missing_end, not_finite] {
            assert!(bad.validate().is_err(), "{bad:?} accepted");
        }
    }
}
