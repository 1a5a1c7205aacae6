//! Which agents the plant waits for, and what it tells the coordinator about them.
//!
//! An agent is *up* while the plant waits for its answer at every tick. It goes *down* when it
//! misses a tick's deadline or when the coordinator reports its process dead (iceoryx2's
//! dead-node detection): the plant then stops waiting for it, so one dead or frozen vessel
//! computer costs the fleet at most one deadline, and its vessel gets the fallback input (the
//! rest of its last sequence, then zero). It comes back *up* as soon as it is heard again: a
//! `Ready` (a restarted process) or any answer (a resumed one).

use std::collections::BTreeMap;

use msgs::plant_to_coordinator::PlantEvent;
use msgs::VesselId;

#[derive(Debug)]
pub(crate) struct Roster {
    /// `Some(tick)`: waited for from `tick` on; `None`: down.
    up: BTreeMap<VesselId, Option<u64>>,
    /// Events not yet sent, with the tick they belong to.
    events: Vec<(u64, PlantEvent)>,
}

impl Roster {
    pub fn new(ids: impl IntoIterator<Item = VesselId>) -> Self {
        Self {
            up: ids.into_iter().map(|id| (id, Some(0))).collect(),
            events: Vec::new(),
        }
    }

    /// The agents the plant waits for at `tick`.
    pub fn up_at(&self, tick: u64) -> impl Iterator<Item = VesselId> + '_ {
        self.up
            .iter()
            .filter(move |(_, from)| from.is_some_and(|from| from <= tick))
            .map(|(id, _)| *id)
    }

    /// Stops waiting for `id` from `tick` on; true if it was up.
    pub fn mark_down(&mut self, id: VesselId, tick: u64) -> bool {
        match self.up.get_mut(&id) {
            Some(state @ Some(_)) => {
                *state = None;
                tracing::warn!(agent = %id, tick, "agent down: the plant stops waiting for it");
                self.events
                    .push((tick, PlantEvent::AgentDown { agent: id }));
                true
            }
            _ => false,
        }
    }

    /// Waits for `id` again from `tick` on; true if it was down.
    pub fn mark_up(&mut self, id: VesselId, tick: u64) -> bool {
        match self.up.get_mut(&id) {
            Some(state @ None) => {
                *state = Some(tick);
                tracing::info!(agent = %id, tick, "agent up again");
                self.events.push((tick, PlantEvent::AgentUp { agent: id }));
                true
            }
            _ => false,
        }
    }

    pub fn take_events(&mut self) -> Vec<(u64, PlantEvent)> {
        std::mem::take(&mut self.events)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(value: u64) -> VesselId {
        VesselId::new(value).expect("valid id")
    }

    #[test]
    fn down_and_up_are_recorded_once_each() {
        let mut roster = Roster::new([id(1), id(2)]);
        assert_eq!(roster.up_at(0).count(), 2);
        assert!(roster.mark_down(id(2), 20));
        assert!(!roster.mark_down(id(2), 21), "already down");
        assert_eq!(roster.up_at(30).collect::<Vec<_>>(), vec![id(1)]);
        assert!(roster.mark_up(id(2), 41));
        assert_eq!(roster.up_at(40).count(), 1, "waited for from tick 41 only");
        assert_eq!(roster.up_at(41).count(), 2);
        assert!(!roster.mark_up(id(3), 41), "unknown agents are ignored");
        assert_eq!(
            roster.take_events(),
            vec![
                (20, PlantEvent::AgentDown { agent: id(2) }),
                (41, PlantEvent::AgentUp { agent: id(2) }),
            ]
        );
        assert!(roster.take_events().is_empty());
    }
}
