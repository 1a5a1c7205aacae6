//! What an agent takes from the plant's tick message.
//!
//! The tick carries every vessel's state, and every agent receives it. Decoding it whole cost
//! each agent an allocation and a pass per vessel: at 1000 vessels, a sixth of the fleet's CPU
//! (HISTORY.md 3.6). The agent reads it in place instead, from shared memory
//! ([`PlantTickView`], validated whole, once for all the agents of a process), and copies out
//! only its own state and, when it rejoins a run, its neighbours'.

use msgs::plant_to_agent::PlantTickView;
use msgs::VesselId;
use nalgebra::DVector;

use crate::runtime::Agent;

/// One measurement, as much of it as this agent uses.
#[derive(Debug, Clone)]
pub(crate) struct MeasuredTick {
    pub tick: u64,
    /// The plant's instant of the tick (`PlantTick::instant_ns`).
    pub instant_ns: u64,
    /// This vessel's state; `None` if the plant did not send it (logged when used).
    pub own_state: Option<DVector<f64>>,
    /// The neighbours' states, filled only while the agent is rejoining ([`Agent::rejoining`]).
    pub neighbour_states: Vec<(VesselId, DVector<f64>)>,
}

impl MeasuredTick {
    pub fn neighbour_state(&self, neighbour: VesselId) -> Option<&DVector<f64>> {
        self.neighbour_states
            .iter()
            .find(|(id, _)| *id == neighbour)
            .map(|(_, state)| state)
    }
}

impl Agent {
    /// This agent's part of a measurement (the group reads the message once, in place, and
    /// validated whole).
    pub(crate) fn take_from(&mut self, view: &PlantTickView<'_>) -> MeasuredTick {
        let state_of = |vessel: VesselId| {
            view.states
                .state_of(vessel)
                .map(|state| DVector::from_iterator(state.len(), state))
        };
        let neighbour_states = if self.rejoining() {
            self.neighbours
                .iter()
                .filter_map(|n| Some((n.id, state_of(n.id)?)))
                .collect()
        } else {
            Vec::new()
        };
        // Into the last tick's vector, if the loop gave it back (`Agent::spare_state`).
        let own_state = view.states.state_of(self.setup.id).map(|state| {
            let mut vector = match self.spare_state.take() {
                Some(vector) if vector.len() == state.len() => vector,
                _ => DVector::zeros(state.len()),
            };
            for (slot, value) in vector.iter_mut().zip(state) {
                *slot = value;
            }
            vector
        });
        MeasuredTick {
            tick: view.tick,
            instant_ns: view.instant_ns,
            own_state,
            neighbour_states,
        }
    }
}
