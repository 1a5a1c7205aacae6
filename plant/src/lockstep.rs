//! The lockstep tick protocol, plant side.
//!
//! At tick `k` the plant publishes every vessel's state, waits until every agent has answered
//! `k` (or the wall-clock deadline passes: the agent is then late and its vessel gets the next
//! input of its last sequence, else zero), logs the tick, and steps the dynamics.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use bus::{Bus, BusError, Publisher, ServiceHandle, Subscriber, Topic};
use msgs::agent_to_plant::AgentToPlant;
use msgs::coordinator_to_all::{PlantSetup, Setup};
use msgs::plant_to_agent::{MeasuredState, PlantTick, RunPhase};
use msgs::plant_to_coordinator::{InputSource, PlantToCoordinator, TickRecord, VesselRow};
use msgs::tube_platoon::AncillaryPlan;
use msgs::VesselId;
use nalgebra::DVector;

use crate::disturbance::Disturbance;
use crate::dynamics::Dynamics;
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

#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("no plant setup received from the coordinator within {0:?}")]
    NoSetup(Duration),
    #[error("agents {missing:?} did not report ready within {waited_ms} ms")]
    AgentsNotReady { missing: Vec<u16>, waited_ms: u64 },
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
    let own = |setup: Setup| match setup {
        Setup::Plant(setup) if &setup.run == bus.run() => Some(setup),
        _ => None,
    };
    bus.wait_for(&subscriber, SETUP_TIMEOUT, own)?
        .ok_or(PlantError::NoSetup(SETUP_TIMEOUT))
}

pub(crate) fn open_ports(bus: &Bus, fleet: &[Vessel]) -> Result<Ports, PlantError> {
    let tick_service = bus.open_service(&Topic::PlantTick, OPEN_TIMEOUT)?;
    let answer_service = bus.open_service(&Topic::AgentToPlant, OPEN_TIMEOUT)?;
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
        answers: answer_service.subscriber()?,
        log: log_service.publisher(msgs::encoded_len(&largest_record(fleet)))?,
        _services: vec![tick_service, answer_service, log_service, control_service],
    })
}

/// The plant's vessels as the setup describes them (also used by in-process runners).
pub fn build_fleet(setup: &PlantSetup) -> Vec<Vessel> {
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
            Vessel::new(v.id, state, Dynamics::from_setup(&v.model), disturbance, m)
        })
        .collect()
}

/// Runs the whole lockstep protocol: setup, wait for agents, every tick, the end message.
pub fn run(bus: &Bus, setup: &PlantSetup) -> Result<PlantOutcome, PlantError> {
    let mut fleet = build_fleet(setup);
    let mut ports = open_ports(bus, &fleet)?;
    let mut dropped_invalid = 0;
    wait_for_ready(bus, &ports, setup, &mut dropped_invalid)?;
    tracing::info!(
        vessels = fleet.len(),
        ticks = setup.duration_ticks,
        "all agents ready; starting"
    );

    let mut ended = None;
    let loop_started = Instant::now();
    for tick in 0..setup.duration_ticks {
        let time_s = tick as f64 * setup.sampling_period_s;
        ports
            .ticks
            .send(&tick_message(tick, time_s, RunPhase::Running, &fleet))?;
        let answered = collect_answers(bus, &ports, setup, tick, &mut fleet, &mut dropped_invalid)?;
        let record = apply_and_step(tick, time_s, setup.sampling_period_s, &mut fleet, &answered);
        ports.log.send(&PlantToCoordinator::Record(record))?;
        if let Some(vessel) = fleet.iter().find(|v| v.dynamics.diverged(&v.state)) {
            ended = Some((tick + 1, false, format!("vessel {} diverged", vessel.id)));
            break;
        }
    }
    finish(
        bus,
        &mut ports,
        setup,
        &fleet,
        ended,
        (loop_started, dropped_invalid),
    )
}

/// After the last tick (or a diverged one): `Finished` to the agents and the coordinator, then
/// wait until the coordinator has read everything. `ended`: `(ticks, completed, reason)` when
/// the run stopped early.
pub(crate) fn finish(
    bus: &Bus,
    ports: &mut Ports,
    setup: &PlantSetup,
    fleet: &[Vessel],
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
        vec![]
    };
    ports.ticks.send(&PlantTick {
        tick: ticks,
        time_s: final_time,
        phase: RunPhase::Finished,
        states: final_states,
    })?;
    ports.log.send(&PlantToCoordinator::Finished {
        ticks,
        completed,
        reason: reason.clone(),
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
    let states = fleet
        .iter()
        .map(|v| MeasuredState {
            vessel: v.id,
            state: v.state.as_slice().to_vec(),
        })
        .collect();
    PlantTick {
        tick,
        time_s,
        phase,
        states,
    }
}

pub(crate) fn wait_for_ready(
    bus: &Bus,
    ports: &Ports,
    setup: &PlantSetup,
    dropped: &mut u64,
) -> Result<(), PlantError> {
    let mut waiting: BTreeSet<VesselId> = setup.vessels.iter().map(|v| v.id).collect();
    let start = Instant::now();
    let timeout = Duration::from_millis(setup.startup_timeout_ms);
    while !waiting.is_empty() {
        while let Some(received) = ports.answers.receive::<AgentToPlant>()? {
            match received {
                Ok(AgentToPlant::Ready { agent }) => {
                    waiting.remove(&agent);
                }
                Ok(other) => tracing::debug!(?other, "answer before start ignored"),
                Err(error) => {
                    *dropped += 1;
                    tracing::warn!(%error, "dropped an invalid answer");
                }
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
    Ok(())
}

/// Waits for every vessel's answer to `tick`; stores the sequences that came with them.
/// Returns the set of vessels that answered in time.
fn collect_answers(
    bus: &Bus,
    ports: &Ports,
    setup: &PlantSetup,
    tick: u64,
    fleet: &mut [Vessel],
    dropped: &mut u64,
) -> Result<BTreeSet<VesselId>, PlantError> {
    let deadline = Instant::now() + Duration::from_millis(setup.tick_deadline_ms);
    let mut answered = BTreeSet::new();
    while answered.len() < fleet.len() && Instant::now() < deadline {
        while let Some(received) = ports.answers.receive::<AgentToPlant>()? {
            match received {
                Ok(AgentToPlant::Done {
                    agent,
                    tick: answered_tick,
                    inputs,
                    ancillary,
                }) if answered_tick == tick => {
                    if let Some(vessel) = fleet.iter_mut().find(|v| v.id == agent) {
                        if accept(vessel, &inputs, ancillary) {
                            answered.insert(agent);
                        } else {
                            *dropped += 1;
                        }
                    }
                }
                Ok(AgentToPlant::Done {
                    agent, tick: stale, ..
                }) => {
                    tracing::warn!(%agent, stale, tick, "answer for another tick ignored");
                }
                Ok(AgentToPlant::Ready { .. }) => {}
                Err(error) => {
                    *dropped += 1;
                    tracing::warn!(%error, "dropped an invalid answer");
                }
            }
        }
        if answered.len() < fleet.len() {
            let left = deadline.saturating_duration_since(Instant::now());
            bus.wait_for_message(&ports.answers, left.min(POLL))?;
        }
    }
    Ok(answered)
}

/// Takes a sequence whose inputs have the vessel's input dimension; refuses anything else.
fn accept(vessel: &mut Vessel, inputs: &[Vec<f64>], ancillary: Option<AncillaryPlan>) -> bool {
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
