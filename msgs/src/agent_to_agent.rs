//! Predicted trajectories that an agent broadcasts to its neighbours.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;
use crate::packed::{numbers, LeNumber};

/// Longest trajectory accepted (states), far beyond any horizon a scenario allows.
pub const MAX_TRAJECTORY_STATES: usize = 100_000;

/// The sender's predicted states `x(k | sent_tick)`, k = 0, 1, ..., flattened row by row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub sender: VesselId,
    pub sent_tick: u64,
    /// When the sender published it: its host's monotonic clock (`CLOCK_MONOTONIC`), in
    /// nanoseconds. A real-time receiver delays the message from this instant, so it need not
    /// look at its queues while it waits (docs/REALTIME.md); lockstep ignores it.
    pub published_ns: u64,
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
        validate_states(self.state_dim, self.states.iter().copied())
    }
}

/// The checks both readings of a trajectory make: a positive state dimension, a positive whole
/// number of states, not too many, every value finite.
fn validate_states(
    state_dim: u32,
    values: impl ExactSizeIterator<Item = f64>,
) -> Result<(), ValidationError> {
    let n = state_dim as usize;
    if n == 0 {
        return Err(ValidationError::new("state_dim", "zero"));
    }
    let count = values.len();
    if count == 0 || !count.is_multiple_of(n) {
        return Err(ValidationError::new(
            "states",
            format!("{count} values is not a positive multiple of state_dim {n}"),
        ));
    }
    if count / n > MAX_TRAJECTORY_STATES {
        return Err(ValidationError::new("states", "too many states"));
    }
    check_finite("states", values)
}

/// [`Trajectory`] read in place from a received message (the same bytes decode as either):
/// decoding it allocates nothing, and a receiver copies the states straight into its own
/// vectors ([`TrajectoryStates::copy_state`]).
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct TrajectoryView<'a> {
    pub sender: VesselId,
    pub sent_tick: u64,
    pub published_ns: u64,
    pub state_dim: u32,
    states: &'a [u8],
}

impl Validate for TrajectoryView<'_> {
    fn validate(&self) -> Result<(), ValidationError> {
        let values = numbers::<f64>(self.states).ok_or_else(|| {
            ValidationError::new("states", "a byte string's length is not a multiple of 8")
        })?;
        validate_states(self.state_dim, values)
    }
}

/// What a receiver reads of a trajectory, whether it holds the message ([`Trajectory`]) or
/// reads it in place ([`TrajectoryView`]).
pub trait TrajectoryStates {
    fn sent_tick(&self) -> u64;
    /// How many states, and how many values each has.
    fn shape(&self) -> (usize, usize);
    /// Copies state `k` (below the shape's count) into `out`, as long as a state.
    fn copy_state(&self, k: usize, out: &mut [f64]);
}

impl TrajectoryStates for Trajectory {
    fn sent_tick(&self) -> u64 {
        self.sent_tick
    }
    fn shape(&self) -> (usize, usize) {
        (self.len(), self.state_dim as usize)
    }
    fn copy_state(&self, k: usize, out: &mut [f64]) {
        out.copy_from_slice(self.state(k));
    }
}

impl TrajectoryStates for TrajectoryView<'_> {
    fn sent_tick(&self) -> u64 {
        self.sent_tick
    }
    fn shape(&self) -> (usize, usize) {
        let dim = self.state_dim as usize;
        (self.states.len() / (f64::BYTES * dim.max(1)), dim)
    }
    fn copy_state(&self, k: usize, out: &mut [f64]) {
        let bytes = f64::BYTES * self.state_dim as usize;
        let state = self
            .states
            .get(k * bytes..(k + 1) * bytes)
            .unwrap_or_default();
        for (value, number) in out
            .iter_mut()
            .zip(numbers::<f64>(state).into_iter().flatten())
        {
            *value = number;
        }
    }
}
