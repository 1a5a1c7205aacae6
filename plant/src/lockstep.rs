//! The lockstep tick protocol, plant side.
//!
//! At tick `k` the plant publishes every vessel's state, waits until every agent that is up has
//! answered `k` (or the wall-clock deadline passes: the agent is then late, goes down, and its
//! vessel gets the next input of its last sequence, else zero; see `roster`), logs the
//! tick, and steps the dynamics. Scripted faults are applied between two ticks.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use bus::{Bus, BusError, Publisher, ServiceHandle, Shard, Subscriber, Topic};
use msgs::agent_to_plant::AgentToPlant;
use msgs::agent_to_plant::AncillaryPlan;
use msgs::coordinator_to_all::{PlantSetup, RunControl, Setup, SetupAddress};
use msgs::faults::{FaultKind, ScriptedFault};
use msgs::plant_to_agent::{MeasuredStates, PlantTick, RunPhase};
use msgs::plant_to_coordinator::{
    InputSource, PlantEvent, PlantToCoordinator, TickRecord, VesselRow,
};
use msgs::VesselId;
use nalgebra::DVector;

use crate::disturbance::Disturbance;
use crate::dynamics::{check_disturbance, DynamicsError};
pub(crate) use crate::ready::wait_for_ready;
use crate::roster::Roster;
use crate::vessel::Vessel;

/// How long a process waits for a service or its setup before concluding the run is broken.
pub(crate) const OPEN_TIMEOUT: Duration = Duration::from_secs(10);
/// Hundreds of processes starting at once on two cores take a while to get their setups.
const SETUP_TIMEOUT: Duration = Duration::from_secs(120);
/// Longest wait for answers between deadline checks; an answer wakes the plant at once (the
/// answer topic has a paired event service).
const POLL: Duration = Duration::from_millis(10);
/// How long the plant waits, after its last tick, for the coordinator to confirm collection.
const COLLECT_TIMEOUT: Duration = Duration::from_secs(15);
/// How long a scripted fault may take to be applied (a restart also gets the start-up limit).
const FAULT_TIMEOUT: Duration = Duration::from_secs(30);
/// How often the plant checks that the coordinator is alive while it waits: well inside the
/// two seconds in which the rest of the fleet must notice a dead coordinator.
const WATCH_PERIOD: Duration = Duration::from_millis(300);
/// Longest the plant waits for the agents to leave after telling them the run is aborted.
const ABORT_LINGER: Duration = Duration::from_millis(1500);

#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("no plant setup received from the coordinator within {0:?}")]
    NoSetup(Duration),
    #[error("agents {missing:?} did not report ready within {waited_ms} ms")]
    AgentsNotReady { missing: Vec<u16>, waited_ms: u64 },
    #[error("the coordinator died (iceoryx2 reports its node dead): the run is aborted")]
    CoordinatorDied,
    #[error("vessel {vessel}: {source}")]
    Model {
        vessel: VesselId,
        #[source]
        source: DynamicsError,
    },
}

/// How the plant's run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantOutcome {
    pub ticks: u64,
    pub completed: bool,
    pub reason: String,
    pub dropped_invalid: u64,
}

pub(crate) struct Ports {
    /// The tick service itself: [`send_aborted`] watches its subscribers leave.
    tick_service: ServiceHandle,
    _services: Vec<ServiceHandle>,
    pub(crate) ticks: Publisher,
    pub(crate) answers: Subscriber,
    pub(crate) log: Publisher,
    pub(crate) control: Subscriber,
}

/// Receives the plant's part of the scenario from the coordinator.
pub fn receive_setup(bus: &Bus) -> Result<PlantSetup, PlantError> {
    let service = bus.open_service(&Topic::Setup, OPEN_TIMEOUT)?;
    let subscriber = service.subscriber_waiting(bus, SETUP_TIMEOUT)?;
    // The agents' setups come first (`coordinator::collect`): only the plant's is decoded.
    let own = |payload: &bus::Payload| {
        match payload.peek::<SetupAddress>().ok()? {
            SetupAddress::Plant { run } if &run == bus.run() => {}
            _ => return None,
        }
        match payload.decode::<Setup>() {
            Ok(Setup::Plant(setup)) => Some(setup),
            Ok(Setup::Agent(_)) => None,
            Err(error) => {
                tracing::warn!(%error, "dropped an invalid setup");
                None
            }
        }
    };
    bus.wait_for_payload(&subscriber, SETUP_TIMEOUT, own)?
        .ok_or(PlantError::NoSetup(SETUP_TIMEOUT))
}

pub(crate) fn open_ports(bus: &Bus, fleet: &[Vessel]) -> Result<Ports, PlantError> {
    let tick_service = bus.open_service(&Topic::PlantTick, OPEN_TIMEOUT)?;
    let answer_services = Shard::covering(fleet.iter().map(|v| v.id))
        .into_iter()
        .map(|shard| bus.open_service(&Topic::AgentToPlant(shard), OPEN_TIMEOUT))
        .collect::<Result<Vec<_>, _>>()?;
    let log_service = bus.open_service(&Topic::PlantLog, OPEN_TIMEOUT)?;
    let control_service = bus.open_service(&Topic::Control, OPEN_TIMEOUT)?;
    Ok(Ports {
        control: control_service.subscriber()?,
        ticks: tick_service.publisher(msgs::encoded_len(&tick_message(
            0,
            0.0,
            RunPhase::Running,
            fleet,
        )))?,
        answers: Subscriber::over(&answer_services)?,
        log: log_service.publisher(msgs::encoded_len(&largest_record(fleet)))?,
        tick_service,
        _services: answer_services
            .into_iter()
            .chain([log_service, control_service])
            .collect(),
    })
}

/// The plant's vessels as the setup describes them (also used by in-process runners).
pub fn build_fleet(setup: &PlantSetup, kinds: &kind::Registry) -> Result<Vec<Vessel>, PlantError> {
    setup
        .vessels
        .iter()
        .map(|v| {
            let (_, m) = v.model.dims();
            let disturbance = Disturbance::new(
                v.disturbance.clone(),
                setup.seed,
                u64::from(v.id.get()),
                v.model.disturbance_dim(),
            );
            let state = DVector::from_column_slice(&v.initial_state);
            let failed = |source| PlantError::Model {
                vessel: v.id,
                source,
            };
            check_disturbance(&v.model, &v.disturbance, kinds).map_err(failed)?;
            let dynamics = crate::dynamics::from_setup(&v.model, setup.sampling_period_s, kinds)
                .map_err(failed)?;
            Ok(Vessel::new(v.id, state, dynamics, disturbance, m))
        })
        .collect()
}

/// Runs the whole lockstep protocol: setup, wait for agents, every tick, the end message. If
/// the coordinator dies the agents are told (`RunPhase::Aborted`) and the plant fails.
pub fn run(
    bus: &Bus,
    setup: &PlantSetup,
    kinds: &kind::Registry,
) -> Result<PlantOutcome, PlantError> {
    let fleet = build_fleet(setup, kinds)?;
    let ports = open_ports(bus, &fleet)?;
    let mut plant = Plant {
        bus,
        setup,
        roster: Roster::new(fleet.iter().map(|v| v.id)),
        fleet,
        ports,
        dropped_invalid: 0,
        watchdog: Watchdog::new(),
    };
    match plant.run() {
        Err(PlantError::CoordinatorDied) => {
            send_aborted(bus, &mut plant.ports, setup)?;
            Err(PlantError::CoordinatorDied)
        }
        result => result,
    }
}

/// The plant's state across ticks.
struct Plant<'a> {
    bus: &'a Bus,
    setup: &'a PlantSetup,
    fleet: Vec<Vessel>,
    ports: Ports,
    roster: Roster,
    dropped_invalid: u64,
    watchdog: Watchdog,
}

impl Plant<'_> {
    fn run(&mut self) -> Result<PlantOutcome, PlantError> {
        let gone = wait_for_ready(self.bus, &self.ports, self.setup, &mut self.dropped_invalid)?;
        for agent in gone {
            self.roster.mark_down(agent, 0);
        }
        tracing::info!(
            vessels = self.fleet.len(),
            ticks = self.setup.duration_ticks,
            "all agents ready; starting"
        );
        let mut ended = None;
        let loop_started = Instant::now();
        let dt = self.setup.sampling_period_s;
        for tick in 0..self.setup.duration_ticks {
            let time_s = tick as f64 * dt;
            self.apply_scripted_faults(tick)?;
            self.ports
                .ticks
                .send(&tick_message(tick, time_s, RunPhase::Running, &self.fleet))?;
            let answered = self.collect_answers(tick)?;
            self.send_events()?;
            let record = apply_and_step(tick, time_s, dt, &mut self.fleet, &answered);
            self.ports.log.send(&PlantToCoordinator::Record(record))?;
            if let Some(vessel) = self.fleet.iter().find(|v| v.dynamics.diverged(&v.state)) {
                ended = Some((tick + 1, false, format!("vessel {} diverged", vessel.id)));
                break;
            }
        }
        finish(
            self.bus,
            &mut self.ports,
            (self.setup, &self.fleet),
            ended,
            (loop_started, self.dropped_invalid),
        )
    }

    fn send_events(&mut self) -> Result<(), PlantError> {
        for (tick, event) in self.roster.take_events() {
            self.ports
                .log
                .send(&PlantToCoordinator::Event { tick, event })?;
        }
        Ok(())
    }

    /// Before `tick` goes out: every scripted fault of `tick`, one after the other. The plant
    /// tells the coordinator, waits until the fault is applied, and after a restart waits for
    /// the new agent's `Ready`, so the new process computes at this very tick.
    fn apply_scripted_faults(&mut self, tick: u64) -> Result<(), PlantError> {
        let setup = self.setup;
        for fault in faults_due(&setup.faults, tick) {
            self.ports.log.send(&PlantToCoordinator::Event {
                tick,
                event: PlantEvent::FaultDue { index: fault.index },
            })?;
            let restart: &[VesselId] = match fault.kind {
                FaultKind::Restart => &fault.agents,
                _ => &[],
            };
            self.wait_until_applied(tick, fault.index, restart)?;
        }
        self.send_events()
    }

    fn wait_until_applied(
        &mut self,
        tick: u64,
        index: u32,
        restart: &[VesselId],
    ) -> Result<(), PlantError> {
        let timeout = FAULT_TIMEOUT + Duration::from_millis(self.setup.startup_timeout_ms);
        let start = Instant::now();
        let mut applied = false;
        // Every agent of a restarted process: a group's agents come back together.
        let mut waiting: Vec<VesselId> = restart.to_vec();
        while !(applied && waiting.is_empty()) {
            applied |= self.drain_control(tick)?.contains(&index);
            while let Some(received) = self.ports.answers.receive::<AgentToPlant>()? {
                match received {
                    Ok(AgentToPlant::Ready { agent }) if waiting.contains(&agent) => {
                        self.roster.mark_up(agent, tick);
                        waiting.retain(|a| *a != agent);
                    }
                    Ok(_) => {}
                    Err(error) => self.count_invalid(&error),
                }
            }
            if start.elapsed() > timeout {
                tracing::warn!(
                    index,
                    applied,
                    ?waiting,
                    "scripted fault not confirmed in time; going on"
                );
                return Ok(());
            }
            self.watchdog.check(self.bus, &self.ports)?;
            self.bus.wait_for_message(&self.ports.answers, POLL)?;
        }
        Ok(())
    }

    /// Handles run control: agents reported dead go down. Returns the faults confirmed applied.
    fn drain_control(&mut self, tick: u64) -> Result<Vec<u32>, PlantError> {
        let mut applied = Vec::new();
        while let Some(received) = self.ports.control.receive::<RunControl>()? {
            match received {
                Ok(RunControl::AgentDown { agent }) => {
                    self.roster.mark_down(agent, tick);
                }
                Ok(RunControl::FaultApplied { index }) => applied.push(index),
                Ok(_) => {}
                Err(error) => self.count_invalid(&error),
            }
        }
        Ok(applied)
    }

    fn count_invalid(&mut self, error: &msgs::DecodeError) {
        crate::ready::count_invalid(&mut self.dropped_invalid, error);
    }

    /// Waits for the answer to `tick` of every agent that is up, at most the tick's deadline;
    /// stores the sequences that came with them. An agent still missing at the deadline goes
    /// down. Returns the set of vessels that answered in time.
    fn collect_answers(&mut self, tick: u64) -> Result<BTreeSet<VesselId>, PlantError> {
        let deadline = Instant::now() + Duration::from_millis(self.setup.tick_deadline_ms);
        let mut answered = BTreeSet::new();
        loop {
            self.drain_answers(tick, &mut answered)?;
            self.drain_control(tick)?;
            // Checked at every wake-up (one per answer): no allocation until the deadline.
            if self.roster.up_at(tick).all(|id| answered.contains(&id)) {
                return Ok(answered);
            }
            if Instant::now() >= deadline {
                let missing: Vec<VesselId> = self
                    .roster
                    .up_at(tick)
                    .filter(|id| !answered.contains(id))
                    .collect();
                for agent in missing {
                    self.roster.mark_down(agent, tick);
                }
                return Ok(answered);
            }
            self.watchdog.check(self.bus, &self.ports)?;
            let left = deadline.saturating_duration_since(Instant::now());
            self.bus
                .wait_for_message(&self.ports.answers, left.min(POLL))?;
        }
    }

    fn drain_answers(
        &mut self,
        tick: u64,
        answered: &mut BTreeSet<VesselId>,
    ) -> Result<(), PlantError> {
        while let Some(received) = self.ports.answers.receive::<AgentToPlant>()? {
            match received {
                Ok(AgentToPlant::Done {
                    agent,
                    tick: answered_tick,
                    inputs,
                    ancillary,
                    ..
                }) if answered_tick == tick => {
                    self.roster.mark_up(agent, tick);
                    if let Some(vessel) = self.fleet.iter_mut().find(|v| v.id == agent) {
                        if accept(vessel, &inputs, ancillary) {
                            answered.insert(agent);
                        } else {
                            self.dropped_invalid += 1;
                        }
                    }
                }
                // A sign of life from an agent that is down (a resumed one answering a tick it
                // slept through, a restarted one saying it is ready): wait for it from the next
                // tick on, which it will see.
                Ok(AgentToPlant::Done {
                    agent, tick: stale, ..
                }) => {
                    tracing::debug!(%agent, stale, tick, "answer for another tick ignored");
                    self.roster.mark_up(agent, tick + 1);
                }
                Ok(AgentToPlant::Ready { agent }) => {
                    self.roster.mark_up(agent, tick + 1);
                }
                Err(error) => self.count_invalid(&error),
            }
        }
        Ok(())
    }
}

/// The scripted faults of `tick`, from the setup's list sorted by tick (checked on decode):
/// found by bisection, so a tick without faults costs nothing (both clocks).
pub(crate) fn faults_due(faults: &[ScriptedFault], tick: u64) -> &[ScriptedFault] {
    let first = faults.partition_point(|f| f.tick < tick);
    let end = faults.partition_point(|f| f.tick <= tick);
    &faults[first..end]
}

/// The coordinator is gone: the agents are told to leave at once (both clocks). The message
/// lives in the plant's shared memory, so the plant stays until the agents have left (their
/// tick subscribers gone), at most [`ABORT_LINGER`]; agents do not watch the plant themselves.
pub(crate) fn send_aborted(
    bus: &Bus,
    ports: &mut Ports,
    setup: &PlantSetup,
) -> Result<(), PlantError> {
    ports.ticks.send(&PlantTick {
        tick: setup.duration_ticks,
        instant_ns: bus::clock::monotonic_ns(),
        time_s: setup.duration_ticks as f64 * setup.sampling_period_s,
        phase: RunPhase::Aborted,
        states: MeasuredStates::default(),
    })?;
    let sent = Instant::now();
    while ports.tick_service.subscriber_count() > 0 && sent.elapsed() < ABORT_LINGER {
        bus.wait(Duration::from_millis(10))?;
    }
    Ok(())
}

/// Notices a dead coordinator, at most every [`WATCH_PERIOD`], by the lock it holds on the tick
/// topic's bell while it lives (`bus::ServiceHandle::creator_alive`). It asked iceoryx2's node
/// states before, which read every node's details file: 9 % of the plant's samples in a
/// 100-agent fleet (HISTORY.md 3.10).
pub(crate) struct Watchdog {
    last_check: Instant,
    period: Duration,
}

impl Watchdog {
    pub(crate) fn new() -> Self {
        Self {
            last_check: Instant::now(),
            period: WATCH_PERIOD,
        }
    }

    pub(crate) fn check(&mut self, bus: &Bus, ports: &Ports) -> Result<(), PlantError> {
        if self.last_check.elapsed() < self.period {
            return Ok(());
        }
        self.last_check = Instant::now();
        // The tick topic wakes, so it always has a bell (`bus::Topic`'s limits).
        if ports.tick_service.creator_alive().unwrap_or(true) {
            return Ok(());
        }
        // The dead coordinator's subscribers stay registered until someone removes them, and
        // an agent reporting to a full one blocks (reports are never dropped); only its removal
        // frees the agents to read the plant's `Aborted`. The coordinator, which normally reaps
        // dead nodes, is the one gone, so the plant does it here.
        let reaped = bus.reap_dead_processes()?;
        tracing::debug!(?reaped, "removed the dead processes' resources");
        Err(PlantError::CoordinatorDied)
    }
}

/// After the last tick (or a diverged one): `Finished` to the agents and the coordinator, then
/// wait until the coordinator has read everything. `ended`: `(ticks, completed, reason)` when
/// the run stopped early. Both clocks end this way.
pub(crate) fn finish(
    bus: &Bus,
    ports: &mut Ports,
    (setup, fleet): (&PlantSetup, &[Vessel]),
    ended: Option<(u64, bool, String)>,
    (loop_started, dropped_invalid): (Instant, u64),
) -> Result<PlantOutcome, PlantError> {
    let (ticks, completed, reason) =
        ended.unwrap_or((setup.duration_ticks, true, "completed".to_string()));
    // `fleet bench scale` reads the tick loop's wall time from this line.
    tracing::info!(
        ticks,
        loop_us = loop_started.elapsed().as_micros() as u64,
        "tick loop finished"
    );
    let final_time = ticks as f64 * setup.sampling_period_s;
    // A diverged state cannot travel (the wire rejects non-finite numbers): send none then.
    let final_states = if completed {
        tick_message(ticks, final_time, RunPhase::Finished, fleet).states
    } else {
        MeasuredStates::default()
    };
    ports.ticks.send(&PlantTick {
        tick: ticks,
        instant_ns: bus::clock::monotonic_ns(),
        time_s: final_time,
        phase: RunPhase::Finished,
        states: final_states,
    })?;
    ports.log.send(&PlantToCoordinator::Finished {
        ticks,
        completed,
        reason: reason.clone(),
        cpu: bus::clock::cpu_time(),
    })?;
    wait_until_collected(bus, &ports.control)?;
    Ok(PlantOutcome {
        ticks,
        completed,
        reason,
        dropped_invalid,
    })
}

/// A log record as large as this fleet's can be: every vessel's row, and every agent late.
pub(crate) fn largest_record(fleet: &[Vessel]) -> PlantToCoordinator {
    let rows = fleet
        .iter()
        .map(|v| VesselRow {
            vessel: v.id,
            state: v.state.as_slice().to_vec(),
            input: vec![0.0; v.input_dim()],
            disturbance: vec![0.0; v.disturbance.dim()],
            input_source: msgs::plant_to_coordinator::InputSource::Fresh,
            substeps: v.largest_substep_summary(),
        })
        .collect();
    let late = fleet.iter().map(|v| v.id).collect();
    PlantToCoordinator::Record(TickRecord {
        tick: u64::MAX,
        time_s: 0.0,
        rows,
        late,
    })
}

/// Keeps the log publisher (and its shared memory) alive until the coordinator has read it all.
fn wait_until_collected(bus: &Bus, control: &Subscriber) -> Result<(), PlantError> {
    if !bus.wait_until_collected(control, COLLECT_TIMEOUT)? {
        tracing::warn!(timeout = ?COLLECT_TIMEOUT, "the coordinator did not confirm collection; leaving anyway");
    }
    Ok(())
}

pub(crate) fn tick_message(tick: u64, time_s: f64, phase: RunPhase, fleet: &[Vessel]) -> PlantTick {
    let values = fleet.iter().map(|v| v.state.len()).sum();
    let mut states = MeasuredStates::with_capacity(fleet.len(), values);
    for vessel in fleet {
        states.push(vessel.id, vessel.state.as_slice());
    }
    PlantTick {
        tick,
        instant_ns: bus::clock::monotonic_ns(),
        time_s,
        phase,
        states,
    }
}

/// Takes a sequence whose inputs have the vessel's input dimension, with its ancillary plan
/// (robust MPC) if it fits the vessel; refuses anything else. Also used in-process.
pub fn accept(vessel: &mut Vessel, inputs: &[Vec<f64>], ancillary: Option<AncillaryPlan>) -> bool {
    accept_at(vessel, inputs, ancillary, 0)
}

/// [`accept`], the sequence applying from its input `index` on (real time: an answer that
/// arrives `index` ticks after the measurement it was computed on).
pub(crate) fn accept_at(
    vessel: &mut Vessel,
    inputs: &[Vec<f64>],
    ancillary: Option<AncillaryPlan>,
    index: usize,
) -> bool {
    if inputs.iter().any(|u| u.len() != vessel.input_dim()) {
        tracing::warn!(vessel = %vessel.id, "input of the wrong dimension dropped");
        return false;
    }
    if let Some(plan) = &ancillary {
        if !vessel.fits(plan) {
            tracing::warn!(vessel = %vessel.id, "ancillary plan of the wrong shape dropped");
            return false;
        }
    }
    if !inputs.is_empty() {
        vessel.accept_sequence_at(inputs, index);
        vessel.accept_ancillary(ancillary);
    }
    true
}

/// Applies each vessel's input (fresh if its agent answered, else held or zero), samples the
/// disturbance, steps the dynamics; returns the tick's log record (also used in-process).
pub fn apply_and_step(
    tick: u64,
    time_s: f64,
    dt: f64,
    fleet: &mut [Vessel],
    answered: &BTreeSet<VesselId>,
) -> TickRecord {
    let mut rows = Vec::with_capacity(fleet.len());
    let mut late = Vec::new();
    for vessel in fleet.iter_mut() {
        let on_time = answered.contains(&vessel.id);
        if !on_time {
            late.push(vessel.id);
            tracing::warn!(vessel = %vessel.id, tick, "agent late: fallback input applied");
        }
        let (input, input_source) = vessel.take_input(on_time);
        let state = vessel.state.as_slice().to_vec();
        let fresh = input_source == InputSource::Fresh;
        let (disturbance, substeps) = vessel.advance(&input, (time_s, dt), fresh);
        rows.push(VesselRow {
            vessel: vessel.id,
            state,
            input: input.as_slice().to_vec(),
            disturbance: disturbance.as_slice().to_vec(),
            input_source,
            substeps,
        });
    }
    TickRecord {
        tick,
        time_s,
        rows,
        late,
    }
}
