//! The real-time clock, plant side (docs/REALTIME.md).
//!
//! Tick `k` is published at `start + k T / S` of wall time (`T` the sampling period, `S` the
//! time scale), on a deadline timer: instants are computed from the start, never from the
//! previous tick, so lateness does not accumulate. The plant never waits for an agent beyond
//! the period: whatever answers reach it during tick `k` decide the input over `[k, k + 1)`.
//! An answer computed on the measurement of tick `j <= k` applies its sequence from index
//! `k - j` (the first `k - j` inputs were meant for ticks already gone); an agent that sent
//! nothing keeps its last sequence, then zero, as in lockstep. An agent that has not answered
//! tick `k`'s own measurement during tick `k` is recorded as late at `k`.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use bus::Bus;
use msgs::agent_to_plant::AgentToPlant;
use msgs::clock::{AnswerTiming, TickTiming};
use msgs::coordinator_to_all::{PlantSetup, RunControl};
use msgs::plant_to_agent::RunPhase;
use msgs::plant_to_coordinator::{PlantEvent, PlantToCoordinator};
use msgs::VesselId;

use crate::lockstep::{
    accept_at, apply_and_step, build_fleet, faults_due, finish, open_ports, send_aborted,
    tick_message, wait_for_ready, PlantError, PlantOutcome, Ports, Watchdog,
};
use crate::vessel::Vessel;

/// One wall-clock tick: `T / S`.
pub fn wall_period(setup: &PlantSetup) -> Duration {
    Duration::from_secs_f64(setup.sampling_period_s / setup.clock.time_scale)
}

/// What reached the plant during one tick.
#[derive(Debug, Default)]
struct Heard {
    /// Vessels whose agent answered this tick's own measurement in time.
    on_time: BTreeSet<VesselId>,
    /// Each vessel's last accepted answer of the tick.
    answers: BTreeMap<VesselId, AnswerTiming>,
}

/// Runs the whole real-time protocol: setup, wait for agents, every tick on its instant. If the
/// coordinator dies the agents are told (`RunPhase::Aborted`) and the plant fails.
pub fn run(
    bus: &Bus,
    setup: &PlantSetup,
    kinds: &kind::Registry,
) -> Result<PlantOutcome, PlantError> {
    let fleet = build_fleet(setup, kinds)?;
    let mut ports = open_ports(bus, &fleet)?;
    match run_ticks(bus, setup, fleet, &mut ports) {
        Err(PlantError::CoordinatorDied) => {
            send_aborted(bus, &mut ports, setup)?;
            Err(PlantError::CoordinatorDied)
        }
        result => result,
    }
}

/// Scripted faults are not waited for in real time (the clock does not stop): the plant tells
/// the coordinator at the fault's tick, and `fleet` applies it while the fleet runs on.
fn announce_faults(ports: &mut Ports, setup: &PlantSetup, tick: u64) -> Result<(), PlantError> {
    for fault in faults_due(&setup.faults, tick) {
        ports.log.send(&PlantToCoordinator::Event {
            tick,
            event: PlantEvent::FaultDue { index: fault.index },
        })?;
    }
    // Nothing on the control service concerns a plant that waits for nobody.
    while ports.control.receive::<RunControl>()?.is_some() {}
    Ok(())
}

fn run_ticks(
    bus: &Bus,
    setup: &PlantSetup,
    mut fleet: Vec<Vessel>,
    ports: &mut Ports,
) -> Result<PlantOutcome, PlantError> {
    let mut watchdog = Watchdog::new();
    let mut dropped_invalid = 0;
    // An agent gone before it was ready is simply late at every tick: nobody is waited for.
    wait_for_ready(bus, ports, setup, &mut dropped_invalid)?;
    // Connect the tick's publisher to every agent now, not in the first tick's publication
    // (22 ms at 1000 agents).
    ports.ticks.update_connections()?;
    let period = wall_period(setup);
    tracing::info!(
        vessels = fleet.len(),
        ticks = setup.duration_ticks,
        period_us = period.as_micros() as u64,
        "all agents ready; starting in real time"
    );
    // The tick's sleepers are woken from a thread of its own (`bus::Ringer`).
    let ringer = ports.ticks.ringer()?;
    let start = Instant::now();
    let instant = |tick: u64| start + period.mul_f64(tick as f64);
    let mut ended = None;
    for tick in 0..setup.duration_ticks {
        let due = instant(tick);
        announce_faults(ports, setup, tick)?;
        sleep_until(bus, ports, due)?;
        let time_s = tick as f64 * setup.sampling_period_s;
        let mut message = tick_message(tick, time_s, RunPhase::Running, &fleet);
        message.instant_ns = bus::clock::ns_of(due);
        ports.ticks.publish(&message)?;
        let lateness_us = due.elapsed().as_micros() as u64;
        match &ringer {
            Some(ringer) => ringer.ring(tick),
            None => ports.ticks.wake()?,
        }
        let window = (tick, due, instant(tick + 1));
        let heard = collect_until(bus, ports, window, &mut fleet, &mut dropped_invalid)?;
        let record = apply_and_step(
            tick,
            time_s,
            setup.sampling_period_s,
            &mut fleet,
            &heard.on_time,
        );
        ports.log.send(&PlantToCoordinator::Record(record))?;
        let woken_us = ringer.as_ref().and_then(|r| r.rung_ns(tick)).map(|ns| {
            let rung = bus::clock::instant_of(ns);
            rung.saturating_duration_since(due).as_micros() as u64
        });
        ports.log.send(&PlantToCoordinator::Timing(TickTiming {
            tick,
            lateness_us,
            woken_us,
            answers: heard.answers.into_values().collect(),
        }))?;
        // After the tick's work, so that asking iceoryx2 never delays a tick.
        watchdog.check(bus, ports)?;
        if let Some(vessel) = fleet.iter().find(|v| v.dynamics.diverged(&v.state)) {
            ended = Some((tick + 1, false, format!("vessel {} diverged", vessel.id)));
            break;
        }
    }
    finish(bus, ports, (setup, &fleet), ended, (start, dropped_invalid))
}

/// Sleeps until `due` (at once if it has passed); a termination request ends the wait.
/// Answers that come meanwhile (none should: they answer published ticks) wait in the queue.
fn sleep_until(bus: &Bus, ports: &Ports, due: Instant) -> Result<(), PlantError> {
    while Instant::now() < due {
        bus.wait_for_message_until(&ports.answers, due)?;
    }
    Ok(())
}

/// Takes every answer that arrives until `next`, the instant of the following tick.
/// `(tick, due, next)`: the tick, its instant and the next one.
fn collect_until(
    bus: &Bus,
    ports: &Ports,
    (tick, due, next): (u64, Instant, Instant),
    fleet: &mut [Vessel],
    dropped: &mut u64,
) -> Result<Heard, PlantError> {
    let mut heard = Heard::default();
    loop {
        while let Some(received) = ports.answers.receive::<AgentToPlant>()? {
            match received {
                Ok(AgentToPlant::Done {
                    agent,
                    tick: measured,
                    sent_ns,
                    inputs,
                    ancillary,
                }) if measured <= tick => {
                    let Some(vessel) = fleet.iter_mut().find(|v| v.id == agent) else {
                        *dropped += 1;
                        continue;
                    };
                    let index = usize::try_from(tick - measured).unwrap_or(usize::MAX);
                    if !accept_at(vessel, &inputs, ancillary, index) {
                        *dropped += 1;
                        continue;
                    }
                    // Timed from its sending: a plant that looks late does not make it late.
                    let sent = bus::clock::instant_of(sent_ns);
                    if measured == tick && sent <= next {
                        heard.on_time.insert(agent);
                    }
                    heard.answers.insert(
                        agent,
                        AnswerTiming {
                            vessel: agent,
                            measured_tick: measured,
                            arrival_us: sent.saturating_duration_since(due).as_micros() as u64,
                            computed: !inputs.is_empty(),
                        },
                    );
                }
                Ok(AgentToPlant::Done {
                    agent,
                    tick: future,
                    ..
                }) => {
                    // No agent can have measured a tick that has not been published yet.
                    *dropped += 1;
                    tracing::warn!(%agent, future, tick, "answer for a future tick dropped");
                }
                Ok(AgentToPlant::Ready { .. }) => {}
                Err(error) => {
                    *dropped += 1;
                    tracing::warn!(%error, "dropped an invalid answer");
                }
            }
        }
        if Instant::now() >= next {
            return Ok(heard);
        }
        // An answer wakes the plant at once; the deadline is the next tick's instant.
        bus.wait_for_message_until(&ports.answers, next)?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::clock::{ClockModeSetup, ClockSetup};
    use msgs::coordinator_to_all::{DisturbanceSetup, KindSetup, ModelSetup, PlantVessel};
    use msgs::{KindName, RunId};

    fn setup(vessels: u64) -> PlantSetup {
        // x+ = x + [0; 1] u.
        let model = linear::LinearDiscreteParams {
            a: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            b: vec![vec![0.0], vec![1.0]],
        };
        let model = ModelSetup {
            model: KindSetup {
                kind: KindName::new(<linear::LinearDiscreteKind as kind::ModelKind>::NAME)
                    .expect("valid"),
                params: kind::encode_params(&model),
            },
            vessel: Vec::new(),
            state_dim: 2,
            input_dim: 1,
            disturbance_dim: 2,
        };
        PlantSetup {
            run: RunId::new("rt").expect("valid"),
            seed: 1,
            sampling_period_s: 0.5,
            duration_ticks: 10,
            tick_deadline_ms: 1000,
            startup_timeout_ms: 1000,
            input_bound_inf: 1.0,
            vessels: (1..=vessels)
                .map(|id| PlantVessel {
                    id: VesselId::new(id).expect("valid"),
                    model: model.clone(),
                    initial_state: vec![0.0, 0.0],
                    disturbance: DisturbanceSetup::None,
                })
                .collect(),
            faults: vec![],
            clock: ClockSetup {
                mode: ClockModeSetup::Realtime,
                time_scale: 4.0,
            },
        }
    }

    #[test]
    fn the_wall_period_is_the_sampling_period_over_the_scale() {
        assert_eq!(wall_period(&setup(1)), Duration::from_millis(125));
    }

    /// The log publisher is sized from the largest record; a timing message of the same fleet
    /// must fit in it (one answer per vessel at most, with the largest numbers).
    #[test]
    fn a_timing_message_is_smaller_than_the_largest_record() {
        let fleet = build_fleet(&setup(50), &kinds::REGISTRY).expect("built-in models");
        let timing = PlantToCoordinator::Timing(TickTiming {
            tick: u64::MAX,
            lateness_us: u64::MAX,
            woken_us: Some(u64::MAX),
            answers: fleet
                .iter()
                .map(|v| AnswerTiming {
                    vessel: v.id,
                    measured_tick: u64::MAX,
                    arrival_us: u64::MAX,
                    computed: true,
                })
                .collect(),
        });
        let record = crate::lockstep::largest_record(&fleet);
        assert!(msgs::encoded_len(&timing) <= msgs::encoded_len(&record));
    }

    #[test]
    fn a_late_answer_applies_from_its_age_and_runs_out_to_zero() {
        use msgs::plant_to_coordinator::InputSource;
        let mut fleet = build_fleet(&setup(1), &kinds::REGISTRY).expect("built-in models");
        let vessel = &mut fleet[0];
        // Computed on tick 3's measurement, arrived during tick 4: inputs[1] applies at 4.
        assert!(accept_at(vessel, &[vec![1.0], vec![2.0]], None, 1));
        let (u, source) = vessel.take_input(true);
        assert_eq!((u[0], source), (2.0, InputSource::Held));
        assert_eq!(vessel.take_input(false).1, InputSource::Zero);
        // Older than its whole sequence: zero at once.
        assert!(accept_at(vessel, &[vec![1.0]], None, 5));
        assert_eq!(vessel.take_input(true).1, InputSource::Zero);
    }
}
