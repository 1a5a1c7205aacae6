//! The services of a run: their names and their iceoryx2 limits.

use msgs::{RunId, VesselId};

use crate::FleetSizing;

/// Every service a run uses. Its direction is in its name, as in `msgs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// coordinator -> every process: each one's part of the scenario (kept as history, so a
    /// process that starts late or restarts still gets it).
    Setup,
    /// coordinator -> every process: run control (the coordinator has collected everything, so
    /// processes may exit without their last messages being lost).
    Control,
    /// plant -> agents: the measured states, once per tick.
    PlantTick,
    /// agents -> plant: ready, and the answer (inputs) to each tick. One service per
    /// [`Shard`] of the fleet, with one bell for all of them.
    AgentToPlant(Shard),
    /// one agent -> its neighbours: its predicted trajectory.
    Trajectory(VesselId),
    /// agents -> coordinator: per-tick reports and final totals. One service per [`Shard`].
    AgentReport(Shard),
    /// plant -> coordinator: per-tick log of states, inputs, disturbances, late agents.
    PlantLog,
}

/// Agents whose answers and reports share one service ([`Shard`]).
pub(crate) const SHARD_VESSELS: u16 = 64;

/// A group of up to 64 vessels (by id) whose agents send their answers and reports on a service
/// of their own. One subscriber over every agent of a large fleet made each receive scan a
/// thousand connections: iceoryx2's receive looks at the connections in order from the first
/// until one has data, so draining a tick's answers cost the plant (and the reports the
/// coordinator) about half a million looks (HISTORY.md 3.8). The plant and the
/// coordinator subscribe to every shard ([`crate::Subscriber::over`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Shard(u16);

impl Shard {
    pub fn of(vessel: VesselId) -> Self {
        Self((vessel.get() - 1) / SHARD_VESSELS)
    }

    /// The shards of a fleet, in order, each once.
    pub fn covering(vessels: impl IntoIterator<Item = VesselId>) -> Vec<Self> {
        let mut shards: Vec<Self> = vessels.into_iter().map(Self::of).collect();
        shards.sort_unstable();
        shards.dedup();
        shards
    }

    /// Its wake-up's event id.
    pub(crate) fn index(self) -> usize {
        usize::from(self.0)
    }
}

/// Processes reading their setup at the same time (see [`Topic::Setup`]'s limits).
const SETUP_SUBSCRIBERS: usize = 64;

pub(crate) struct Limits {
    pub publishers: usize,
    pub subscribers: usize,
    pub buffer: usize,
    pub history: usize,
    pub safe_overflow: bool,
    /// A bell rings when a message is sent: it wakes the subscribers that wait (see
    /// [`crate::Bus::wait_for_message`]), and its ring count tells a receive whether anything
    /// came since its queue was last found empty.
    pub wakes: bool,
    /// The publisher's shared memory may grow past the size it was made with. iceoryx2 then
    /// reserves, in every connection, room to track samples of up to 255 segments: 255 times
    /// the connection's memory and set-up work, most of a 200-agent fleet's start-up
    /// (HISTORY.md "From 3.2"). Only for the plant's log, which has one publisher and one
    /// subscriber and whose messages are not all sized in advance (a reason string).
    pub resizable: bool,
}

impl Topic {
    /// Name of a waking topic's bell (one for all the shards of a sharded topic).
    pub(crate) fn bell_name(&self, run: &RunId) -> String {
        match self {
            Topic::AgentToPlant(_) => format!("dmpc/{run}/agent-to-plant/answer/wake"),
            _ => format!("{}/wake", self.service_name(run)),
        }
    }

    /// The shard of a sharded topic.
    pub(crate) fn shard(&self) -> Option<Shard> {
        match self {
            Topic::AgentToPlant(shard) | Topic::AgentReport(shard) => Some(*shard),
            _ => None,
        }
    }

    pub fn service_name(&self, run: &RunId) -> String {
        match self {
            Topic::Setup => format!("dmpc/{run}/coordinator-to-all/setup"),
            Topic::Control => format!("dmpc/{run}/coordinator-to-all/control"),
            Topic::PlantTick => format!("dmpc/{run}/plant-to-agent/tick"),
            Topic::AgentToPlant(shard) => format!("dmpc/{run}/agent-to-plant/answer/{}", shard.0),
            Topic::Trajectory(id) => format!("dmpc/{run}/agent-to-agent/trajectory/{id}"),
            Topic::AgentReport(shard) => {
                format!("dmpc/{run}/agent-to-coordinator/report/{}", shard.0)
            }
            Topic::PlantLog => format!("dmpc/{run}/plant-to-coordinator/log"),
        }
    }

    pub(crate) fn limits(&self, sizing: FleetSizing) -> Limits {
        let processes = sizing.vessels + 1;
        let spare = FleetSizing::SPARE;
        match self {
            // History holds every process's setup; a subscriber's buffer must hold it all.
            // Every connection's shared memory grows with the publisher's sample count, which
            // is subscribers x buffer: with a subscriber per process that is cubic in the fleet
            // (1.2 GB of connections at 200 agents, out of memory at 1000). Processes only
            // subscribe until they have their setup, so a few at a time are served and the
            // others wait for a free slot (`ServiceHandle::subscriber_waiting`).
            Topic::Setup => Limits {
                publishers: 1,
                subscribers: (processes + spare).min(SETUP_SUBSCRIBERS),
                buffer: processes,
                history: processes,
                safe_overflow: true,
                wakes: false,
                resizable: false,
            },
            // History: a process that subscribes late still sees the decision (delivered with
            // the coordinator's next send, whose ring makes the subscriber look).
            // Depth: fault notices come in bursts between two reads of a busy process.
            // Wakes: every process looks at control once a tick; the bell's ring count spares
            // it the look when nothing was sent, and the end's wait for `Collected` wakes.
            Topic::Control => Limits {
                publishers: 1,
                subscribers: processes + spare,
                buffer: 64,
                history: 1,
                safe_overflow: true,
                wakes: true,
                resizable: false,
            },
            // Lockstep: the plant never runs more than one tick ahead of an agent that answers.
            Topic::PlantTick => Limits {
                publishers: 1,
                subscribers: sizing.vessels + spare,
                buffer: 8,
                history: 0,
                safe_overflow: true,
                wakes: true,
                resizable: false,
            },
            // Overflow drops the oldest answer rather than blocking the agent: a lockstep agent
            // sends at most two per tick, so only a plant that is stalled or dead lets 16 pile
            // up, and then the newest plan is the one that matters.
            Topic::AgentToPlant(_) => Limits {
                publishers: sizing.shard_vessels() + spare,
                subscribers: 1 + spare,
                buffer: 16,
                history: 0,
                safe_overflow: true,
                wakes: true,
                resizable: false,
            },
            // Overflow drops the oldest: a stalled or dead neighbour must never block the sender
            // (iceoryx2 otherwise retries until delivered). No history: a restarted agent
            // assumes its neighbours from the plant's measurement instead (deterministically).
            // Wakes: nobody waits on a trajectory, but the ring count spares each neighbour's
            // drain its last, empty receive.
            Topic::Trajectory(_) => Limits {
                publishers: 1 + spare,
                subscribers: sizing.max_degree + spare,
                buffer: 64,
                history: 0,
                safe_overflow: true,
                wakes: true,
                resizable: false,
            },
            // Per connection (one per agent). The coordinator drains continuously; the depth
            // absorbs a slow moment of hundreds of ticks.
            Topic::AgentReport(_) => Limits {
                publishers: sizing.shard_vessels() + spare,
                subscribers: 1 + spare,
                buffer: 256,
                history: 0,
                safe_overflow: false,
                wakes: false,
                resizable: false,
            },
            Topic::PlantLog => Limits {
                publishers: 1 + spare,
                subscribers: 1 + spare,
                buffer: 1024,
                history: 0,
                safe_overflow: false,
                wakes: false,
                resizable: true,
            },
        }
    }
}
