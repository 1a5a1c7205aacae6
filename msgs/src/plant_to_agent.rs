//! The plant's clock: every tick it publishes each vessel's measured state.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;
use crate::packed::{number_at, numbers, LeNumber};

/// Every vessel's measured state, stored flat: vessel `vessels[i]`'s state is
/// `values[ends[i - 1]..ends[i]]` (from 0 for the first). All three travel as byte strings, so
/// that an agent can read the one or few states it needs in place ([`MeasuredStatesView`])
/// instead of decoding every vessel's: at 1000 vessels the decoding of the whole tick was a
/// sixth of the fleet's CPU (HISTORY.md 3.6).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MeasuredStates {
    #[serde(with = "crate::packed::u16s")]
    vessels: Vec<u16>,
    #[serde(with = "crate::packed::u32s")]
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
        self.vessels.push(vessel.get());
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
        (0..self.len()).filter_map(|i| {
            let vessel = VesselId::new(u64::from(self.vessels[i])).ok()?;
            Some((vessel, self.state_at(i)?))
        })
    }

    /// The state measured for `vessel`, if there is one.
    pub fn state_of(&self, vessel: VesselId) -> Option<&[f64]> {
        let index = self.vessels.iter().position(|&v| v == vessel.get())?;
        self.state_at(index)
    }

    /// `None` only for a layout that [`Validate`] rejects.
    fn state_at(&self, index: usize) -> Option<&[f64]> {
        let (start, end) = state_range(|i| self.ends.get(i).copied(), index)?;
        self.values.get(start..end)
    }
}

/// Where the state at `index` lies among the values, given where each state ends.
fn state_range(end_of: impl Fn(usize) -> Option<u32>, index: usize) -> Option<(usize, usize)> {
    let start = match index.checked_sub(1) {
        Some(previous) => end_of(previous)? as usize,
        None => 0,
    };
    Some((start, end_of(index)? as usize))
}

impl Validate for MeasuredStates {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_layout(
            self.vessels.iter().copied(),
            self.ends.iter().copied(),
            self.values.iter().copied(),
        )
    }
}

/// The checks of a tick's states, owned or borrowed: one valid id per state, states in order
/// and not empty, every value covered, every value finite.
fn validate_layout(
    vessels: impl ExactSizeIterator<Item = u16>,
    ends: impl ExactSizeIterator<Item = u32>,
    values: impl ExactSizeIterator<Item = f64>,
) -> Result<(), ValidationError> {
    if ends.len() != vessels.len() {
        return Err(ValidationError::new(
            "states",
            format!("{} vessels but {} state ends", vessels.len(), ends.len()),
        ));
    }
    for vessel in vessels {
        VesselId::new(u64::from(vessel))
            .map_err(|error| ValidationError::new("states", error.to_string()))?;
    }
    let mut start = 0u32;
    for end in ends {
        if end <= start {
            return Err(ValidationError::new("states", "empty or unordered state"));
        }
        start = end;
    }
    let count = values.len();
    if start as usize != count {
        return Err(ValidationError::new(
            "states",
            format!("states end at {start} but {count} values came"),
        ));
    }
    check_finite("states", values)
}

/// [`MeasuredStates`] read in place from a received message: decoding it allocates nothing and
/// costs one pass over the bytes to validate them, and a state is read only when asked for.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct MeasuredStatesView<'a> {
    vessels: &'a [u8],
    ends: &'a [u8],
    values: &'a [u8],
}

impl<'a> MeasuredStatesView<'a> {
    /// The state measured for `vessel` (its numbers, in order), if there is one.
    pub fn state_of(&self, vessel: VesselId) -> Option<impl ExactSizeIterator<Item = f64> + 'a> {
        let index = numbers::<u16>(self.vessels)?.position(|v| v == vessel.get())?;
        let (start, end) = state_range(|i| number_at::<u32>(self.ends, i), index)?;
        numbers::<f64>(self.values.get(start * f64::BYTES..end * f64::BYTES)?)
    }

    pub fn len(&self) -> usize {
        self.vessels.len() / u16::BYTES
    }

    pub fn is_empty(&self) -> bool {
        self.vessels.is_empty()
    }
}

impl Validate for MeasuredStatesView<'_> {
    fn validate(&self) -> Result<(), ValidationError> {
        let lengths = (
            numbers::<u16>(self.vessels),
            numbers::<u32>(self.ends),
            numbers::<f64>(self.values),
        );
        let (Some(vessels), Some(ends), Some(values)) = lengths else {
            return Err(ValidationError::new(
                "states",
                "a byte string's length is not a multiple of its numbers' size",
            ));
        };
        validate_layout(vessels, ends, values)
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
    /// The tick's instant on the plant host's monotonic clock (`CLOCK_MONOTONIC`, ns): in real
    /// time `start + tick T / S`, whenever it went out, so an agent's own clock starts from
    /// the plant's rather than from when it happened to be woken; in lockstep the publication.
    pub instant_ns: u64,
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

/// [`PlantTick`] read in place from a received message (see [`MeasuredStatesView`]); the same
/// bytes decode as either.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct PlantTickView<'a> {
    pub tick: u64,
    pub instant_ns: u64,
    pub time_s: f64,
    pub phase: RunPhase,
    #[serde(borrow)]
    pub states: MeasuredStatesView<'a>,
}

impl Validate for PlantTickView<'_> {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_time(self.time_s)?;
        self.states.validate()
    }
}

fn validate_time(time_s: f64) -> Result<(), ValidationError> {
    if time_s.is_finite() {
        Ok(())
    } else {
        Err(ValidationError::new("time_s", "not finite"))
    }
}

impl Validate for PlantTick {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_time(self.time_s)?;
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

    fn two_states() -> MeasuredStates {
        let mut states = MeasuredStates::default();
        states.push(id(1), &[1.0, 2.0]);
        states.push(id(2), &[3.0]);
        states
    }

    /// [`two_states`] broken in each way [`Validate`] must catch.
    fn broken_layouts() -> Vec<MeasuredStates> {
        let good = two_states();
        let mut short = good.clone();
        short.values.pop();
        let mut unordered = good.clone();
        unordered.ends = vec![2, 2];
        let mut missing_end = good.clone();
        missing_end.ends.pop();
        let mut not_finite = good.clone();
        not_finite.values[1] = f64::NAN;
        let mut zero_id = good;
        zero_id.vessels[1] = 0;
        vec![short, unordered, missing_end, not_finite, zero_id]
    }

    #[test]
    fn inconsistent_layouts_are_rejected() {
        for bad in broken_layouts() {
            assert!(bad.validate().is_err(), "{bad:?} accepted");
        }
    }

    fn tick_of(states: MeasuredStates) -> PlantTick {
        PlantTick {
            tick: 7,
            instant_ns: 123,
            time_s: 0.7,
            phase: RunPhase::Running,
            states,
        }
    }

    #[test]
    fn a_view_reads_the_states_the_owned_tick_holds() {
        let mut states = MeasuredStates::default();
        states.push(id(3), &[1.0, -2.5]);
        states.push(id(300), &[3.0]);
        states.push(id(2), &[4.0, 5.0, 6.0]);
        let bytes = crate::encode(&tick_of(states.clone()));
        let view: PlantTickView = crate::decode(&bytes).expect("decodes in place");
        assert_eq!(
            (view.tick, view.time_s, view.phase),
            (7, 0.7, RunPhase::Running)
        );
        assert_eq!(view.states.len(), 3);
        for (vessel, state) in states.iter() {
            let read: Vec<f64> = view.states.state_of(vessel).expect("present").collect();
            assert_eq!(read, state);
        }
        assert!(view.states.state_of(id(4)).is_none());
        let owned: PlantTick = crate::decode(&bytes).expect("decodes owned");
        assert_eq!(owned.states, states);
    }

    #[test]
    fn a_view_rejects_what_the_owned_tick_rejects() {
        for bad in broken_layouts() {
            let bytes = crate::encode(&tick_of(bad.clone()));
            assert!(
                crate::decode::<PlantTickView>(&bytes).is_err(),
                "{bad:?} accepted"
            );
            assert!(
                crate::decode::<PlantTick>(&bytes).is_err(),
                "{bad:?} accepted"
            );
        }
        // A byte string whose length is not a whole number of ids.
        let mut bytes = crate::encode(&tick_of(two_states()));
        let ids_at = bytes.len() - (1 + 2 * 2) - (1 + 2 * 4) - (1 + 3 * 8);
        bytes[ids_at] = 3;
        bytes.remove(ids_at + 4);
        assert!(crate::decode::<PlantTickView>(&bytes).is_err());
        assert!(crate::decode::<PlantTick>(&bytes).is_err());
    }
}
