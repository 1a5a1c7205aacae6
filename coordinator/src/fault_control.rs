//! Faults during a run, as the coordinator sees them: the scripted ones the plant pauses for
//! (link faults it hands the agent itself; process faults it asks `fleet` to apply), the live
//! ones `fleet` reports, and processes that die, found by iceoryx2's dead-node detection.

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufRead;
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::{Duration, Instant};

use bus::{Bus, BusError, Publisher};
use msgs::coordinator_to_all::RunControl;
use msgs::faults::{FaultKind, LinkFault, ScriptedFault};
use msgs::plant_to_coordinator::TickRecord;
use msgs::{IdError, VesselId};
use scenario::Scenario;

use crate::progress::{self, FromLauncher, LiveFault};

/// How often iceoryx2 is asked which processes of the run are dead.
const REAP_PERIOD: Duration = Duration::from_millis(200);
/// The same when `fleet` supervises the run: it tells of every process of the fleet that ends,
/// and the look follows at once, so the periodic one only covers processes `fleet` did not
/// start. Each look reads every node's details file: at the 200 ms period it was a third of the
/// coordinator's samples in a 100-agent fleet (HISTORY.md 3.10).
const SUPERVISED_REAP_PERIOD: Duration = Duration::from_secs(2);
/// Before the first tick, how often the agents gone so far are announced again: the plant may
/// subscribe to the control service after the first announcement (it starts beside the
/// agents), and it waits for every agent that is neither ready nor announced gone.
const START_UP_REANNOUNCE: Duration = Duration::from_millis(100);

/// A fault that was injected, as `summary.json` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultRecord {
    /// Position in the scenario's `[[fault]]` list (scripted faults only).
    pub index: Option<u32>,
    pub kind: &'static str,
    pub agent: u16,
    /// The first tick the fault acts on.
    pub tick: u64,
    /// `script`, `live`, or `external`: a process that ended with no fault to explain it
    /// (killed from outside the runtime, crashed, or exited with an error).
    pub source: &'static str,
    /// Link faults: the first tick after the fault.
    pub until_tick: Option<u64>,
    /// False when nobody could apply it (a process fault with no `fleet` to apply it).
    pub applied: bool,
    /// The agents it acted on: a process fault takes every agent of the agent's process
    /// (`[processes] agents_per_process`), a link fault only the agent's links.
    pub agents: Vec<u16>,
}

/// A process of the run that ended, or that iceoryx2 found dead.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessEvent {
    /// The last tick the coordinator had heard of when it learnt of it.
    pub tick: u64,
    pub process: String,
    pub what: String,
}

/// What `FaultControl::poll` found that ends the collection.
pub type Abort = Option<String>;

#[derive(Debug)]
pub struct FaultControl {
    scripted: BTreeMap<u32, ScriptedFault>,
    launcher: Option<Receiver<FromLauncher>>,
    last_reap: Instant,
    last_announcement: Instant,
    /// [`REAP_PERIOD`] or [`SUPERVISED_REAP_PERIOD`], longer in a large fleet
    /// ([`bus::node_watch_period`]).
    reap_period: Duration,
    /// Why the collection ends, once a look found the plant dead.
    abort: Abort,
    /// Agents whose process is gone and not restarted: no final report will come from them.
    pub dead: BTreeSet<VesselId>,
    /// Agents whose process a scripted or live kill ended, until their restart: their end is
    /// no news. Any other end of an agent is recorded as an external fault.
    explained: BTreeSet<VesselId>,
    pub faults: Vec<FaultRecord>,
    pub process_events: Vec<ProcessEvent>,
    /// The fleet's agent processes: which agents a process's end takes.
    processes: Vec<scenario::AgentProcess>,
}

impl FaultControl {
    /// `with_launcher`: `fleet` is on the other end of stdin and applies process faults.
    pub fn new(scenario: &Scenario, with_launcher: bool) -> Result<Self, IdError> {
        let scripted = crate::serve::scripted_faults(scenario)?
            .into_iter()
            .map(|f| (f.index, f))
            .collect();
        Ok(Self {
            scripted,
            launcher: with_launcher.then(read_launcher),
            last_reap: Instant::now(),
            last_announcement: Instant::now(),
            abort: None,
            reap_period: bus::node_watch_period(
                if with_launcher {
                    SUPERVISED_REAP_PERIOD
                } else {
                    REAP_PERIOD
                },
                scenario.agent_processes().len() + 2,
            ),
            dead: BTreeSet::new(),
            explained: BTreeSet::new(),
            faults: Vec::new(),
            process_events: Vec::new(),
            processes: scenario.agent_processes(),
        })
    }

    /// The agents of the process called `name` (none for the plant or the coordinator).
    fn agents_of(&self, name: &str) -> Vec<VesselId> {
        let process = self.processes.iter().find(|p| p.name == name);
        let agents = process.map(|p| p.agents.as_slice()).unwrap_or_default();
        agents
            .iter()
            .filter_map(|a| VesselId::new(u64::from(*a)).ok())
            .collect()
    }

    /// Every agent of `agent`'s process: what a fault on its process takes.
    fn process_of(&self, agent: VesselId) -> Vec<VesselId> {
        let agents = self.acted_on(agent, false);
        agents
            .into_iter()
            .filter_map(|a| VesselId::new(u64::from(a)).ok())
            .collect()
    }

    /// The agents a fault on `agent` acts on.
    fn acted_on(&self, agent: VesselId, link_fault: bool) -> Vec<u16> {
        scenario::agents_a_fault_takes(&self.processes, agent.get(), link_fault)
    }

    /// The plant has reached scripted fault `index`, due before `tick`.
    pub fn fault_due(
        &mut self,
        bus: &Bus,
        index: u32,
        tick: u64,
        control: &mut Publisher,
    ) -> Result<(), BusError> {
        let Some(fault) = self.scripted.get(&index).cloned() else {
            tracing::warn!(index, "the plant asked for an unknown fault");
            return control.send(&RunControl::FaultApplied { index });
        };
        if let Some((link_fault, for_ticks)) = fault.kind.link_fault() {
            let until = tick.saturating_add(for_ticks);
            self.start_link_fault(fault.agent, link_fault, (tick, until), control)?;
            self.record(&fault, true);
            return control.send(&RunControl::FaultApplied { index });
        }
        if self.launcher.is_none() {
            tracing::warn!(
                index,
                kind = fault.kind.name(),
                "no launcher to apply a process fault; skipped"
            );
            self.record(&fault, false);
            return control.send(&RunControl::FaultApplied { index });
        }
        if fault.kind == FaultKind::Restart {
            // The old process's dead node goes first, so it is never mistaken for the new one.
            self.reap(bus, tick, control)?;
        }
        tracing::info!(index, tick, kind = fault.kind.name(), agent = %fault.agent, "scripted fault due; asking fleet");
        crate::collect::announce(&format!("{} {index}", progress::FAULT));
        Ok(())
    }

    fn start_link_fault(
        &mut self,
        agent: VesselId,
        fault: LinkFault,
        (from_tick, until_tick): (u64, u64),
        control: &mut Publisher,
    ) -> Result<(), BusError> {
        control.send(&RunControl::LinkFault {
            agent,
            fault,
            from_tick,
            until_tick,
        })
    }

    fn record(&mut self, fault: &ScriptedFault, applied: bool) {
        self.faults.push(FaultRecord {
            index: Some(fault.index),
            kind: fault.kind.name(),
            agent: fault.agent.get(),
            tick: fault.tick,
            source: "script",
            until_tick: fault.kind.link_fault().map(|(_, n)| fault.tick + n),
            applied,
            agents: fault.agents.iter().map(|a| a.get()).collect(),
        });
        if applied {
            self.on_applied(fault.agent, &fault.kind);
        }
    }

    fn on_applied(&mut self, agent: VesselId, kind: &FaultKind) {
        match kind {
            FaultKind::Restart => self.restarted(agent),
            FaultKind::Kill => self.killed(agent),
            _ => {}
        }
    }

    /// A kill the runtime applied: the end of the agent's process, and so of every agent in
    /// it, is explained.
    fn killed(&mut self, agent: VesselId) {
        for agent in self.process_of(agent) {
            self.dead.insert(agent);
            self.explained.insert(agent);
        }
    }

    /// A new process for `agent` (and the others of its process): their next end is news again.
    fn restarted(&mut self, agent: VesselId) {
        for agent in self.process_of(agent) {
            self.dead.remove(&agent);
            self.explained.remove(&agent);
        }
    }

    /// `agent`'s process is gone (`how`: `kill` for a signal, `exit` for an error status):
    /// the plant stops waiting for it, and an end no fault explains is recorded as an
    /// external fault at `tick`.
    fn agent_gone(
        &mut self,
        agent: VesselId,
        (tick, how): (u64, &'static str),
        control: &mut Publisher,
    ) -> Result<(), BusError> {
        self.dead.insert(agent);
        control.send(&RunControl::AgentDown { agent })?;
        if self.explained.insert(agent) {
            tracing::warn!(%agent, tick, how, "an agent ended with no fault to explain it");
            self.faults.push(FaultRecord {
                index: None,
                kind: how,
                agent: agent.get(),
                tick,
                source: "external",
                until_tick: None,
                applied: true,
                agents: vec![agent.get()],
            });
        }
        Ok(())
    }

    /// Messages from `fleet`, and iceoryx2's dead nodes. `next_tick`: the first tick not yet
    /// recorded, the first a fault found now acts on.
    pub fn poll(
        &mut self,
        bus: &Bus,
        next_tick: u64,
        control: &mut Publisher,
    ) -> Result<Abort, BusError> {
        while let Some(message) = self.next_from_launcher() {
            self.on_launcher(bus, message, next_tick, control)?;
        }
        if self.last_reap.elapsed() >= self.reap_period {
            self.reap(bus, next_tick, control)?;
        }
        if next_tick == 0 && self.last_announcement.elapsed() >= START_UP_REANNOUNCE {
            self.last_announcement = Instant::now();
            for &agent in &self.dead {
                control.send(&RunControl::AgentDown { agent })?;
            }
        }
        Ok(self.abort.take())
    }

    fn next_from_launcher(&mut self) -> Option<FromLauncher> {
        let receiver = self.launcher.as_ref()?;
        match receiver.try_recv() {
            Ok(message) => Some(message),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                tracing::warn!("fleet closed the coordinator's stdin");
                self.launcher = None;
                None
            }
        }
    }

    fn on_launcher(
        &mut self,
        bus: &Bus,
        message: FromLauncher,
        next_tick: u64,
        control: &mut Publisher,
    ) -> Result<(), BusError> {
        match message {
            FromLauncher::Applied { index } => {
                tracing::info!(index, "fleet applied the scripted fault");
                if let Some(fault) = self.scripted.get(&index).cloned() {
                    self.record(&fault, true);
                    if fault.kind == FaultKind::Kill {
                        // Tell the plant now rather than at the next periodic look.
                        self.reap(bus, next_tick, control)?;
                    }
                }
                control.send(&RunControl::FaultApplied { index })?;
            }
            FromLauncher::Live { agent, fault } => match VesselId::new(u64::from(agent)) {
                Ok(id) => self.live(bus, id, fault, next_tick, control)?,
                // `fleet` checked the name against its own children; an id 0 is a bug there.
                Err(error) => tracing::warn!(%error, "live fault on an invalid agent ignored"),
            },
            FromLauncher::Exited { process, status } => {
                tracing::warn!(%process, %status, "a process of the fleet ended");
                let agents = self.agents_of(&process);
                for &agent in &agents {
                    if status.is_clean() {
                        self.dead.insert(agent);
                    } else {
                        let at = (next_tick, status.fault_kind());
                        self.agent_gone(agent, at, control)?;
                    }
                }
                if agents.is_empty() && process == "plant" && !status.is_clean() {
                    // One that failed and left cleanly leaves no dead node to find.
                    control.send(&RunControl::Abort)?;
                    self.abort = Some(format!("aborted: plant {status}"));
                }
                self.process_events.push(ProcessEvent {
                    tick: next_tick.saturating_sub(1),
                    process,
                    what: status.to_string(),
                });
                // A process killed without leaving cleanly leaves a dead node: find it now.
                self.reap(bus, next_tick, control)?;
            }
        }
        Ok(())
    }

    fn live(
        &mut self,
        bus: &Bus,
        agent: VesselId,
        fault: LiveFault,
        tick: u64,
        control: &mut Publisher,
    ) -> Result<(), BusError> {
        let link = match fault {
            LiveFault::Link { fault, for_ticks } => Some((fault, for_ticks)),
            _ => None,
        };
        if let Some((link_fault, for_ticks)) = link {
            let until = tick.saturating_add(for_ticks);
            self.start_link_fault(agent, link_fault, (tick, until), control)?;
        }
        match fault {
            LiveFault::Restart => {
                // `fleet` says so before it starts the new process: the old one's dead node
                // goes now, so that it is never taken for the new one.
                self.reap(bus, tick, control)?;
                self.restarted(agent);
            }
            LiveFault::Kill => {
                self.killed(agent);
                self.reap(bus, tick, control)?;
            }
            _ => {}
        }
        self.faults.push(FaultRecord {
            index: None,
            kind: fault.name(),
            agent: agent.get(),
            tick,
            source: "live",
            until_tick: link.map(|(_, n)| tick + n),
            applied: true,
            agents: self.acted_on(agent, link.is_some()),
        });
        Ok(())
    }

    /// iceoryx2's dead-node detection: a dead agent is reported to the plant (which stops
    /// waiting for it); a dead plant ends the run, at the return of the next
    /// [`FaultControl::poll`] whichever look found it. Without `fleet`, a dead agent no fault
    /// explains is an external fault; with it, `fleet` tells of every end of its children
    /// (a live kill's node may be found dead just before `fleet` says it killed it).
    fn reap(&mut self, bus: &Bus, next_tick: u64, control: &mut Publisher) -> Result<(), BusError> {
        self.last_reap = Instant::now();
        for process in bus.reap_dead_processes()? {
            tracing::warn!(%process, "iceoryx2 reports the process dead");
            let agents = self.agents_of(&process);
            for &agent in &agents {
                if self.launcher.is_none() {
                    self.agent_gone(agent, (next_tick, "kill"), control)?;
                } else {
                    self.dead.insert(agent);
                    control.send(&RunControl::AgentDown { agent })?;
                }
            }
            if agents.is_empty() && process == "plant" {
                control.send(&RunControl::Abort)?;
                // `fleet`'s word on how it ended, if it came first, says more.
                self.abort.get_or_insert_with(|| {
                    "aborted: plant died (iceoryx2 reports its node dead)".into()
                });
            }
            self.process_events.push(ProcessEvent {
                tick: next_tick.saturating_sub(1),
                process,
                what: "dead node".to_string(),
            });
        }
        Ok(())
    }
}

/// `summary.json`'s `faults`: each fault with the tick its agent recovered (`null`: never).
pub fn faults_json(collected: &crate::collect::Collected) -> serde_json::Value {
    let faults: Vec<serde_json::Value> = collected
        .faults
        .iter()
        .map(|fault| {
            serde_json::json!({
                "index": fault.index,
                "kind": fault.kind,
                "agent": fault.agent,
                "tick": fault.tick,
                "source": fault.source,
                "applied": fault.applied,
                "until_tick": fault.until_tick,
                "agents": fault.agents,
                "recovered_tick": recovered_tick(fault, &collected.records),
            })
        })
        .collect();
    serde_json::Value::Array(faults)
}

/// The tick from which the fault's agent answers the plant in time again. A link fault
/// recovers when it ends; a restart at the first tick its agent answers; a kill or a stall
/// at the first tick answered after the agent was first late (the fault's own tick if it was
/// never late). Resume faults end a stall: they recover like a restart.
pub fn recovered_tick(fault: &FaultRecord, records: &[TickRecord]) -> Option<u64> {
    if let Some(until) = fault.until_tick {
        return Some(until);
    }
    let agent = VesselId::new(u64::from(fault.agent)).ok()?;
    let mut after = records.iter().filter(|r| r.tick >= fault.tick);
    let answered = |r: &&TickRecord| !r.late.contains(&agent);
    match fault.kind {
        "restart" | "resume" => after.find(answered).map(|r| r.tick),
        _ => {
            if !after.by_ref().any(|r| r.late.contains(&agent)) {
                return Some(fault.tick);
            }
            after.find(answered).map(|r| r.tick)
        }
    }
}

/// `summary.json`'s `events` beyond the late ticks and fallbacks: counts by kind.
pub fn event_counts(collected: &crate::collect::Collected) -> serde_json::Value {
    use msgs::plant_to_coordinator::PlantEvent;
    let count =
        |f: fn(&PlantEvent) -> bool| collected.plant_events.iter().filter(|(_, e)| f(e)).count();
    let totals = collected.agents.values().map(|a| &a.totals);
    serde_json::json!({
        "agent_down": count(|e| matches!(e, PlantEvent::AgentDown { .. })),
        "agent_up": count(|e| matches!(e, PlantEvent::AgentUp { .. })),
        "faults": collected.faults.len(),
        "dead_nodes": collected.process_events.iter().filter(|e| e.what == "dead node").count(),
        "process_exits": collected.process_events.iter().filter(|e| e.what != "dead node").count(),
        "trajectories_dropped_by_fault": totals.clone().map(|t| t.dropped_by_fault).sum::<u64>(),
        "trajectories_delayed_by_fault": totals.clone().map(|t| t.delayed_by_fault).sum::<u64>(),
        "trajectories_aged_out": totals.clone().map(|t| t.aged_out).sum::<u64>(),
        "ticks_skipped": totals.map(|t| t.ticks_skipped).sum::<u64>(),
    })
}

/// `fleet`'s messages, read from stdin on a thread of their own (the collection loop polls).
fn read_launcher() -> Receiver<FromLauncher> {
    let (sender, receiver) = mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            match FromLauncher::parse(&line) {
                Some(message) => {
                    if sender.send(message).is_err() {
                        break;
                    }
                }
                None => tracing::warn!(%line, "unreadable line from fleet ignored"),
            }
        }
    });
    receiver
}
