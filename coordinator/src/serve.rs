//! Each process's part of the scenario. The coordinator is the only reader of the scenario
//! file; everything a process needs reaches it through these setups.

use std::time::Duration;

use msgs::coordinator_to_all::{
    AgentSetup, ControllerSetup, DelaySetup, DisturbanceSetup, ModelSetup, NeighbourSetup,
    PlantSetup, PlantVessel,
};
use msgs::{IdError, Matrix, RunId, VesselId};
use scenario::{ControllerSpec, DelaySpec, DisturbanceSpec, ModelSpec, Scenario};

/// How long the plant waits for every agent to be ready: process start-up grows with the fleet.
pub fn startup_timeout(scenario: &Scenario) -> Duration {
    Duration::from_millis(30_000 + 250 * scenario.vessels.len() as u64)
}

pub fn plant_setup(scenario: &Scenario, run: &RunId) -> Result<PlantSetup, IdError> {
    let model = model_setup(&scenario.model);
    let vessels = scenario
        .vessels
        .iter()
        .map(|v| {
            Ok(PlantVessel {
                id: VesselId::new(u64::from(v.id))?,
                model: model.clone(),
                initial_state: v.initial_state.as_slice().to_vec(),
                disturbance: disturbance_setup(&v.disturbance),
            })
        })
        .collect::<Result<_, IdError>>()?;
    Ok(PlantSetup {
        run: run.clone(),
        seed: scenario.seed,
        sampling_period_s: scenario.sampling_period_s,
        duration_ticks: scenario.duration_ticks,
        tick_deadline_ms: scenario.clock.tick_deadline_ms,
        startup_timeout_ms: startup_timeout(scenario).as_millis() as u64,
        input_bound_inf: scenario.input_bound_inf,
        vessels,
    })
}

pub fn agent_setups(scenario: &Scenario, run: &RunId) -> Result<Vec<AgentSetup>, IdError> {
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
) -> Result<AgentSetup, IdError> {
    let neighbours = vessel
        .neighbours
        .iter()
        .map(|&(neighbour, weight)| {
            let initial_state = scenario
                .vessel(neighbour)
                .map(|v| v.initial_state.as_slice().to_vec())
                .unwrap_or_default();
            let delay = scenario
                .link(neighbour, vessel.id)
                .map_or(DelaySetup::Fixed { ticks: 1 }, |l| delay_setup(&l.delay));
            Ok(NeighbourSetup {
                id: VesselId::new(u64::from(neighbour))?,
                weight,
                initial_state,
                delay,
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
        seed: scenario.seed,
        sampling_period_s: scenario.sampling_period_s,
        duration_ticks: scenario.duration_ticks,
        tick_deadline_ms: scenario.clock.tick_deadline_ms,
        startup_timeout_ms: startup_timeout(scenario).as_millis() as u64,
        fleet_size: scenario.vessels.len() as u32,
        state_dim: scenario.state_dim as u32,
        input_dim: scenario.input_dim as u32,
        initial_state: vessel.initial_state.as_slice().to_vec(),
        neighbours,
        controller: controller_setup(scenario, broadcast_extension)?,
    })
}

fn controller_setup(
    scenario: &Scenario,
    broadcast_extension: u32,
) -> Result<ControllerSetup, IdError> {
    let a = Matrix::from_nalgebra(scenario.model.a());
    let b = Matrix::from_nalgebra(scenario.model.b());
    let u_max = scenario.input_bound_inf;
    Ok(match &scenario.controller {
        ControllerSpec::RobustConsensus(spec) => ControllerSetup::RobustConsensus {
            a,
            b,
            gain_k: Matrix::from_nalgebra(&spec.gain_k),
            horizon: spec.horizon as u32,
            eta: spec.eta,
            epsilon_squared: spec.epsilon_squared,
            terminal_weight_s: Matrix::from_nalgebra(&spec.terminal_weight_s),
            cost_weight_p: Matrix::from_nalgebra(&spec.cost_weight_p),
            u_max,
            broadcast_extension,
        },
        ControllerSpec::Predesigned { gain_k } => ControllerSetup::Predesigned {
            a,
            b,
            gain_k: Matrix::from_nalgebra(gain_k),
            u_max,
        },
        ControllerSpec::Bounded { gain_k } => ControllerSetup::Bounded {
            a,
            b,
            gain_k: Matrix::from_nalgebra(gain_k),
            u_max,
        },
        ControllerSpec::Dlmpc(spec) => ControllerSetup::Dlmpc(Box::new(
            crate::serve_ch5::dlmpc_setup(scenario, spec, broadcast_extension)?,
        )),
    })
}

fn model_setup(model: &ModelSpec) -> ModelSetup {
    match model {
        ModelSpec::LinearDiscrete { a, b } => ModelSetup::LinearDiscrete {
            a: Matrix::from_nalgebra(a),
            b: Matrix::from_nalgebra(b),
        },
        ModelSpec::LinearContinuous { a, b, substeps } => ModelSetup::LinearContinuous {
            a: Matrix::from_nalgebra(a),
            b: Matrix::from_nalgebra(b),
            substeps: *substeps,
        },
        ModelSpec::Auv3Dof { params, substeps } => ModelSetup::Auv3Dof {
            params: crate::serve_ch5::auv_params(params),
            substeps: *substeps,
        },
    }
}

fn disturbance_setup(spec: &DisturbanceSpec) -> DisturbanceSetup {
    let to_vec = |v: &nalgebra::DVector<f64>| v.as_slice().to_vec();
    match spec {
        DisturbanceSpec::None => DisturbanceSetup::None,
        DisturbanceSpec::OceanCurrent531 => DisturbanceSetup::OceanCurrent531,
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
    }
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
