//! The agents of one process (docs/ARCHITECTURE.md "Agents grouped per process").
//!
//! A process runs one agent by default, or `k` of them (`[processes] agents_per_process`,
//! `fleet run --group k`). They share the process's node, its subscription to the plant's ticks
//! and to run control, and one loop: at a tick each agent steps in turn, in the group's order.
//! Each keeps its own controller, ports, delay lines, outbox and totals, so what an agent
//! computes, sends and reports is what it would alone: in lockstep a neighbour's broadcast of
//! tick `k` is used at `k + 1` at the earliest (delays are at least a tick), so the order of the
//! steps within a tick changes nothing.

use std::time::Duration;

use bus::Bus;
use msgs::agent_to_coordinator::{AgentReport, AgentTotals};
use msgs::agent_to_plant::AgentToPlant;
use msgs::clock::CpuTime;
use msgs::coordinator_to_all::{AgentSetup, RunControl};
use msgs::plant_to_agent::{PlantTickView, RunPhase};

use kind::Registry;

use crate::ports::{open_inputs, Inputs};
use crate::runtime::{prepare, Agent, AgentError, Ports, Start};
use crate::tick::MeasuredTick;

/// How long a process waits, after its agents' totals, for the coordinator to confirm
/// collection.
const COLLECT_TIMEOUT: Duration = Duration::from_secs(15);

/// One agent of the group and its own ports.
pub(crate) struct Member {
    pub(crate) agent: Agent,
    pub(crate) ports: Ports,
}

/// The agents of a process and the inputs they share.
pub(crate) struct Group {
    pub(crate) members: Vec<Member>,
    pub(crate) inputs: Inputs,
}

/// What a tick message said to the group as a whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// A measurement, handed to every member.
    Running,
    Finished,
    Aborted,
}

impl Group {
    /// Builds every member's controller and ports, then says `Ready` for each.
    pub(crate) fn prepare(
        bus: &Bus,
        setups: Vec<AgentSetup>,
        start: Start,
        kinds: &Registry,
    ) -> Result<Self, AgentError> {
        let inputs = open_inputs(bus)?;
        let members = setups
            .into_iter()
            .map(|setup| {
                let (agent, ports) = prepare(bus, setup, start, kinds)?;
                Ok(Member { agent, ports })
            })
            .collect::<Result<Vec<_>, AgentError>>()?;
        Ok(Self { members, inputs })
    }

    /// `Ready` again for every member, and the connections that appeared since (the answer
    /// service keeps no history: the plant may have subscribed after the first `Ready`).
    pub(crate) fn say_ready(&mut self) -> Result<(), AgentError> {
        for member in &mut self.members {
            member.ports.answers.send(&AgentToPlant::Ready {
                agent: member.agent.setup.id,
            })?;
            member.agent.connect(&member.ports)?;
        }
        self.inputs.control.update_connections()?;
        self.inputs.ticks.update_connections()?;
        Ok(())
    }

    /// Run control during the run: link faults on the members, and the end of a broken run.
    pub(crate) fn read_control(&mut self) -> Result<(), AgentError> {
        while let Some(received) = self.inputs.control.receive::<RunControl>()? {
            match received {
                Ok(RunControl::Abort) => return Err(AgentError::Aborted),
                Ok(RunControl::LinkFault {
                    agent,
                    fault,
                    from_tick,
                    until_tick,
                }) => {
                    let target = self.members.iter_mut().find(|m| m.agent.setup.id == agent);
                    if let Some(member) = target {
                        member.agent.link_fault(fault, (from_tick, until_tick));
                    }
                }
                Ok(_) => {}
                Err(error) => {
                    // Each member would have dropped it on its own.
                    for member in &mut self.members {
                        member.agent.totals.dropped_invalid += 1;
                    }
                    tracing::warn!(%error, "dropped an invalid control message");
                }
            }
        }
        Ok(())
    }

    /// The next valid tick message, if any; a measurement is read once, in place, and each
    /// member's part handed to `take` with the member's index. Invalid messages are counted
    /// (by every member, as each would alone), logged and skipped.
    pub(crate) fn receive_tick(
        &mut self,
        mut take: impl FnMut(usize, &mut Agent, MeasuredTick),
    ) -> Result<Option<Phase>, AgentError> {
        while let Some(payload) = self.inputs.ticks.receive_payload()? {
            match payload.decode::<PlantTickView>() {
                Ok(view) => {
                    return Ok(Some(match view.phase {
                        RunPhase::Finished => Phase::Finished,
                        RunPhase::Aborted => Phase::Aborted,
                        RunPhase::Running => {
                            for (index, member) in self.members.iter_mut().enumerate() {
                                let measured = member.agent.take_from(&view);
                                take(index, &mut member.agent, measured);
                            }
                            Phase::Running
                        }
                    }));
                }
                Err(error) => {
                    for member in &mut self.members {
                        member.agent.totals.dropped_invalid += 1;
                    }
                    tracing::warn!(%error, "dropped an invalid tick message");
                }
            }
        }
        Ok(None)
    }

    /// The longest the plant may stay silent: the members share their tick deadline.
    pub(crate) fn silence_limit(&self) -> Duration {
        let deadline_ms = self.largest(|setup| setup.tick_deadline_ms);
        Duration::from_millis(3 * deadline_ms + 10_000)
    }

    /// Before the first tick the plant waits for the whole fleet to be ready.
    pub(crate) fn startup_limit(&self) -> Duration {
        Duration::from_millis(self.largest(|setup| setup.startup_timeout_ms)) + self.silence_limit()
    }

    /// The largest of a setup field over the members.
    fn largest(&self, field: impl Fn(&AgentSetup) -> u64) -> u64 {
        self.members
            .iter()
            .map(|m| field(&m.agent.setup))
            .max()
            .unwrap_or(0)
    }

    /// Sends every member's totals and waits until the coordinator has read everything (the
    /// members' publishers live until then: their memory holds the last messages).
    pub(crate) fn finish(mut self, bus: &Bus) -> Result<Vec<AgentTotals>, AgentError> {
        let cpu = shared_cpu(self.members.len());
        let mut totals = Vec::with_capacity(self.members.len());
        for member in &mut self.members {
            member.agent.totals.cpu = cpu;
            let finished = AgentReport::Finished {
                agent: member.agent.setup.id,
                pid: std::process::id(),
                totals: member.agent.totals.clone(),
            };
            member.ports.reports.send(&finished)?;
            tracing::info!(agent = %member.agent.setup.id, totals = ?member.agent.totals, "run finished");
            totals.push(member.agent.totals.clone());
        }
        if !bus.wait_until_collected(&self.inputs.control, COLLECT_TIMEOUT)? {
            tracing::warn!(timeout = ?COLLECT_TIMEOUT, "the coordinator did not confirm collection; leaving anyway");
        }
        Ok(totals)
    }
}

/// Each member's share of the process's CPU time, split evenly: the members share one loop,
/// so the sum over the fleet stays the fleet's CPU time.
fn shared_cpu(members: usize) -> CpuTime {
    let process = bus::clock::cpu_time();
    let share = |us: u64| us / members.max(1) as u64;
    CpuTime {
        user_us: share(process.user_us),
        system_us: share(process.system_us),
    }
}
