//! Start-up: the plant waits until every agent has said it is ready, or is reported gone.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use bus::Bus;
use msgs::agent_to_plant::AgentToPlant;
use msgs::coordinator_to_all::{PlantSetup, RunControl};
use msgs::VesselId;

use crate::lockstep::{PlantError, Ports};

/// Until every agent of `setup` is `Ready` or reported down by the coordinator (its process
/// ended during start-up: the run goes on without it), at most the start-up timeout. Returns
/// the agents reported down. Invalid messages are dropped and counted in `dropped`.
pub(crate) fn wait_for_ready(
    bus: &Bus,
    ports: &Ports,
    setup: &PlantSetup,
    dropped: &mut u64,
) -> Result<Vec<VesselId>, PlantError> {
    let mut waiting: BTreeSet<VesselId> = setup.vessels.iter().map(|v| v.id).collect();
    let mut gone = Vec::new();
    let start = Instant::now();
    let timeout = Duration::from_millis(setup.startup_timeout_ms);
    while !waiting.is_empty() {
        while let Some(received) = ports.answers.receive::<AgentToPlant>()? {
            match received {
                Ok(AgentToPlant::Ready { agent }) => {
                    waiting.remove(&agent);
                }
                Ok(other) => tracing::debug!(?other, "answer before start ignored"),
                Err(error) => count_invalid(dropped, &error),
            }
        }
        while let Some(received) = ports.control.receive::<RunControl>()? {
            match received {
                Ok(RunControl::AgentDown { agent }) if waiting.remove(&agent) => {
                    tracing::warn!(%agent, "agent gone before it was ready; starting without it");
                    gone.push(agent);
                }
                Ok(_) => {}
                Err(error) => count_invalid(dropped, &error),
            }
        }
        if start.elapsed() > timeout {
            let missing = waiting.iter().map(|id| id.get()).collect();
            return Err(PlantError::AgentsNotReady {
                missing,
                waited_ms: setup.startup_timeout_ms,
            });
        }
        bus.wait(Duration::from_millis(1))?;
    }
    Ok(gone)
}

/// A message that did not decode: dropped, counted, logged.
pub(crate) fn count_invalid(dropped: &mut u64, error: &msgs::DecodeError) {
    *dropped += 1;
    tracing::warn!(%error, "dropped an invalid message");
}
