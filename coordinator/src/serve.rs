//! Each process's part of the scenario. The coordinator is the only reader of the scenario
//! file; everything a process needs reaches it through these setups.

use std::time::Duration;

use msgs::clock::{AgentClockSetup, ClockModeSetup, ClockSetup};
use msgs::coordinator_to_all::{
    AgentSetup, DelaySetup, DisturbanceSetup, KindSetup, ModelSetup, NeighbourSetup, PlantSetup,
    PlantVessel,
};
use msgs::faults::{FaultKind, ScriptedFault};
use msgs::{IdError, KindName, RunId, VesselId};
use scenario::{ClockMode, DelaySpec, DisturbanceSpec, FaultSpec, ModelSpec, Scenario};

/// How long the plant waits for every agent to be ready: process start-up grows with the fleet.
pub fn startup_timeout(scenario: &Scenario) -> Duration {
    Duration::from_millis(30_000 + 250 * scenario.vessels.len() as u64)
}

/// Why a scenario's setups could not be made (validation rules all of these out).
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Id(#[from] IdError),
}

pub fn plant_setup(scenario: &Scenario, run: &RunId) -> Result<PlantSetup, SetupError> {
    let vessels = scenario
        .vessels
        .iter()
        .map(|v| {
            Ok(PlantVessel {
                id: VesselId::new(u64::from(v.id))?,
                model: vessel_model(scenario, v)?,
                initial_state: v.initial_state.as_slice().to_vec(),
                disturbance: disturbance_setup(&v.disturbance)?,
            })
        })
        .collect::<Result<_, SetupError>>()?;
    Ok(PlantSetup {
        run: run.clone(),
        seed: scenario.seed,
        sampling_period_s: scenario.sampling_period_s,
        duration_ticks: scenario.duration_ticks,
        tick_deadline_ms: scenario.clock.tick_deadline_ms,
        startup_timeout_ms: startup_timeout(scenario).as_millis() as u64,
        input_bound_inf: scenario.input_bound_inf,
        vessels,
        faults: scripted_faults(scenario)?,
        clock: clock_setup(scenario),
    })
}

/// The scenario's faults as the plant pauses for them.
pub fn scripted_faults(scenario: &Scenario) -> Result<Vec<ScriptedFault>, IdError> {
    scenario
        .faults
        .iter()
        .map(|fault| {
            let kind = fault_kind(&fault.kind);
            let processes = scenario.agent_processes();
            let link_fault = kind.link_fault().is_some();
            let agents = scenario::agents_a_fault_takes(&processes, fault.agent, link_fault);
            Ok(ScriptedFault {
                index: fault.index,
                tick: fault.tick,
                agent: VesselId::new(u64::from(fault.agent))?,
                kind,
                agents: agents
                    .into_iter()
                    .map(|a| VesselId::new(u64::from(a)))
                    .collect::<Result<_, _>>()?,
            })
        })
        .collect()
}

pub fn fault_kind(spec: &FaultSpec) -> FaultKind {
    match *spec {
        FaultSpec::Kill => FaultKind::Kill,
        FaultSpec::Stall { for_s } => FaultKind::Stall { for_s },
        FaultSpec::Restart => FaultKind::Restart,
        FaultSpec::Delay {
            extra_ticks,
            for_ticks,
        } => FaultKind::Delay {
            extra_ticks,
            for_ticks,
        },
        FaultSpec::Drop {
            fraction,
            for_ticks,
        } => FaultKind::Drop {
            fraction,
            for_ticks,
        },
    }
}

pub fn agent_setups(scenario: &Scenario, run: &RunId) -> Result<Vec<AgentSetup>, SetupError> {
    scenario
        .vessels
        .iter()
        .map(|vessel| agent_setup(scenario, run, vessel))
        .collect()
}

fn agent_setup(
    scenario: &Scenario,
    run: &RunId,
    vessel: &scenario::Vessel,
) -> Result<AgentSetup, SetupError> {
    let heard: &[(u16, f64)] = if scenario.controller.communicates() {
        &vessel.neighbours
    } else {
        &[]
    };
    let neighbours = heard
        .iter()
        .map(|&(neighbour, weight)| {
            let initial_state = scenario
                .vessel(neighbour)
                .map(|v| v.initial_state.as_slice().to_vec())
                .unwrap_or_default();
            let delay = scenario
                .link(neighbour, vessel.id)
                .map_or(DelaySetup::Fixed { ticks: 1 }, |l| delay_setup(&l.delay));
            let model_vessel = scenario
                .vessel(neighbour)
                .map(|v| v.model_vessel.clone())
                .unwrap_or_default();
            Ok(NeighbourSetup {
                id: VesselId::new(u64::from(neighbour))?,
                weight,
                initial_state,
                delay,
                model_vessel,
            })
        })
        .collect::<Result<_, IdError>>()?;
    // Receivers shift a broadcast by its delay: send enough states beyond the horizon.
    let broadcast_extension = scenario
        .links
        .iter()
        .filter(|l| l.from == vessel.id)
        .map(|l| l.delay.max_ticks())
        .max()
        .unwrap_or(1);
    Ok(AgentSetup {
        run: run.clone(),
        id: VesselId::new(u64::from(vessel.id))?,
        fleet_index: fleet_index(scenario, vessel.id),
        seed: scenario.seed,
        sampling_period_s: scenario.sampling_period_s,
        duration_ticks: scenario.duration_ticks,
        tick_deadline_ms: scenario.clock.tick_deadline_ms,
        startup_timeout_ms: startup_timeout(scenario).as_millis() as u64,
        fleet_size: scenario.vessels.len() as u32,
        state_dim: scenario.state_dim as u32,
        input_dim: scenario.input_dim as u32,
        initial_state: vessel.initial_state.as_slice().to_vec(),
        model: vessel_model(scenario, vessel)?,
        neighbours,
        input_bound_inf: scenario.input_bound_inf,
        broadcast_extension,
        controller: kind_setup(scenario.controller.kind.name(), &scenario.controller.params)?,
        clock: agent_clock_setup(scenario, vessel.id),
        step_budget_us: scenario.step_budget.micros_of(vessel.id),
    })
}

/// The vessel's place in the fleet's id order (the scenario's vessels are sorted by id).
fn fleet_index(scenario: &Scenario, vessel: u16) -> u32 {
    scenario
        .vessels
        .binary_search_by_key(&vessel, |v| v.id)
        .map_or(0, |i| i as u32)
}

/// A plug-in kind's section on the wire.
fn kind_setup(name: &str, params: &[u8]) -> Result<KindSetup, IdError> {
    Ok(KindSetup {
        kind: KindName::new(name)?,
        params: params.to_vec(),
    })
}

fn clock_setup(scenario: &Scenario) -> ClockSetup {
    ClockSetup {
        mode: match scenario.clock.mode {
            ClockMode::Lockstep => ClockModeSetup::Lockstep,
            ClockMode::Realtime => ClockModeSetup::Realtime,
        },
        time_scale: scenario.clock.time_scale,
    }
}

fn agent_clock_setup(scenario: &Scenario, vessel: u16) -> AgentClockSetup {
    let own = scenario.clock.agent_clock(vessel);
    AgentClockSetup {
        clock: clock_setup(scenario),
        offset_ms: own.offset_ms,
        drift_ppm: own.drift_ppm,
        jitter_ms: own.jitter_ms,
    }
}

/// The model of `vessel`, as the plant steps it and the agent reads it.
fn vessel_model(scenario: &Scenario, vessel: &scenario::Vessel) -> Result<ModelSetup, IdError> {
    let ModelSpec { model, shape } = &scenario.model;
    Ok(ModelSetup {
        model: kind_setup(model.kind.name(), &model.params)?,
        vessel: vessel.model_vessel.clone(),
        state_dim: shape.state_dim() as u32,
        input_dim: shape.input_dim() as u32,
        disturbance_dim: shape.disturbance_dim() as u32,
    })
}

fn disturbance_setup(spec: &DisturbanceSpec) -> Result<DisturbanceSetup, IdError> {
    let to_vec = |v: &nalgebra::DVector<f64>| v.as_slice().to_vec();
    Ok(match spec {
        DisturbanceSpec::None => DisturbanceSetup::None,
        DisturbanceSpec::Model(name) => DisturbanceSetup::Model {
            name: KindName::new(name.as_str())?,
        },
        DisturbanceSpec::Sine {
            amplitude,
            angular_frequency,
            phase,
        } => DisturbanceSetup::Sine {
            amplitude: to_vec(amplitude),
            angular_frequency: to_vec(angular_frequency),
            phase: to_vec(phase),
        },
        DisturbanceSpec::Uniform { bound } => DisturbanceSetup::Uniform {
            bound: to_vec(bound),
        },
    })
}

fn delay_setup(spec: &DelaySpec) -> DelaySetup {
    match *spec {
        DelaySpec::Fixed { ticks } => DelaySetup::Fixed { ticks },
        DelaySpec::Uniform {
            min_ticks,
            max_ticks,
        } => DelaySetup::Uniform {
            min_ticks,
            max_ticks,
        },
    }
}
