//! Each process's part of the scenario, served by the coordinator (the only reader of the
//! scenario file) at start-up. A restarted process gets the same part again.

use serde::{Deserialize, Serialize};

use crate::clock::{AgentClockSetup, ClockSetup};
use crate::codec::{check_finite, Validate, ValidationError};
use crate::faults::{LinkFault, ScriptedFault};
use crate::ids::{KindName, RunId, VesselId};
use crate::matrix::check_vector;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Setup {
    Plant(PlantSetup),
    Agent(Box<AgentSetup>),
}

/// The first fields of a [`Setup`], read with [`crate::peek`]: whose setup it is. The setup
/// service keeps every process's setup, so each process reads them all; decoding only its own
/// spares a 1000-agent fleet half a million decodes at start-up.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub enum SetupAddress {
    /// [`PlantSetup`] starts with its run.
    Plant { run: RunId },
    /// [`AgentSetup`] starts with its run and its vessel.
    Agent { run: RunId, id: VesselId },
}

/// What the coordinator tells every process while a run goes on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RunControl {
    /// Everything of the run has been collected: processes may exit. A publisher that exits
    /// before its last messages are read takes them with it (its shared memory goes), so the
    /// plant and the agents wait for this before leaving.
    Collected,
    /// `agent`'s process is gone (iceoryx2 reports it dead, or `fleet` saw it end): the plant
    /// stops waiting for it at once, at start-up too.
    AgentDown { agent: VesselId },
    /// The scripted fault `index` the plant paused for has been applied.
    FaultApplied { index: u32 },
    /// `agent` applies `fault` to its outgoing trajectories from `from_tick` until (excluded)
    /// `until_tick`.
    LinkFault {
        agent: VesselId,
        fault: LinkFault,
        from_tick: u64,
        until_tick: u64,
    },
    /// The plant died: the run cannot go on; every process exits now.
    Abort,
}

impl Validate for RunControl {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            RunControl::LinkFault { fault, .. } => fault.check(),
            _ => Ok(()),
        }
    }
}

/// A vessel's model: a model kind from the registry, with its dimensions (the disturbance's
/// is the state's unless the model names its own components).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSetup {
    /// The fleet's `[model]` section.
    pub model: KindSetup,
    /// The vessel's own parameters of the model (the kind's per-vessel table, its bytes);
    /// empty when the model is the same for every vessel.
    pub vessel: Vec<u8>,
    pub state_dim: u32,
    pub input_dim: u32,
    pub disturbance_dim: u32,
}

/// A plug-in kind's section: its name, and its parameters as the kind's own bytes
/// ([`crate::encode_section`]), which only the kind decodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KindSetup {
    pub kind: KindName,
    pub params: Vec<u8>,
}

impl ModelSetup {
    /// (state dimension, input dimension)
    pub fn dims(&self) -> (usize, usize) {
        (self.state_dim as usize, self.input_dim as usize)
    }

    /// Length of the disturbance vector.
    pub fn disturbance_dim(&self) -> usize {
        self.disturbance_dim as usize
    }

    fn check(&self) -> Result<(), ValidationError> {
        if self.state_dim == 0 || self.input_dim == 0 || self.disturbance_dim == 0 {
            Err(ValidationError::new("model.dims", "empty"))
        } else {
            Ok(())
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DisturbanceSetup {
    None,
    /// `w(t) = amplitude .* sin(angular_frequency .* t + phase)`, t in seconds.
    Sine {
        amplitude: Vec<f64>,
        angular_frequency: Vec<f64>,
        phase: Vec<f64>,
    },
    /// i.i.d. per tick, uniform in `[-bound, bound]`, from the vessel's own seeded stream.
    Uniform {
        bound: Vec<f64>,
    },
    /// A disturbance the vessel's model computes itself inside its integrator, by the name the
    /// model kind gives it (one that depends on the state, like an ocean current felt where the vessel is).
    Model {
        name: KindName,
    },
}

impl DisturbanceSetup {
    fn check(&self, n: usize) -> Result<(), ValidationError> {
        match self {
            Self::None | Self::Model { .. } => Ok(()),
            Self::Sine {
                amplitude,
                angular_frequency,
                phase,
            } => {
                check_vector("disturbance.amplitude", amplitude, n)?;
                check_vector("disturbance.angular_frequency", angular_frequency, n)?;
                check_vector("disturbance.phase", phase, n)
            }
            Self::Uniform { bound } => check_vector("disturbance.bound", bound, n),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantVessel {
    pub id: VesselId,
    pub model: ModelSetup,
    pub initial_state: Vec<f64>,
    pub disturbance: DisturbanceSetup,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantSetup {
    pub run: RunId,
    pub seed: u64,
    pub sampling_period_s: f64,
    pub duration_ticks: u64,
    /// Wall-clock time the plant waits for every agent's answer before marking it late.
    pub tick_deadline_ms: u64,
    /// How long the plant waits for every agent's `Ready` before giving up.
    pub startup_timeout_ms: u64,
    pub input_bound_inf: f64,
    pub vessels: Vec<PlantVessel>,
    /// Scripted faults, by tick: before publishing a fault's tick the plant tells the
    /// coordinator and waits until the fault is applied (so a lockstep run stays reproducible).
    pub faults: Vec<ScriptedFault>,
    /// Lockstep or real time (docs/REALTIME.md).
    pub clock: ClockSetup,
}

/// How long a trajectory on one link takes, in ticks (1 = available at the next tick).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DelaySetup {
    Fixed { ticks: u32 },
    Uniform { min_ticks: u32, max_ticks: u32 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeighbourSetup {
    pub id: VesselId,
    /// `a_ij`
    pub weight: f64,
    /// Used only to build the trajectory assumed before the neighbour's first broadcast.
    pub initial_state: Vec<f64>,
    /// Delay model of the link from this neighbour to the agent.
    pub delay: DelaySetup,
    /// The neighbour's own parameters of the fleet's model ([`ModelSetup::vessel`]): a
    /// controller that predicts its neighbours with the model reads them here.
    pub model_vessel: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentSetup {
    pub run: RunId,
    pub id: VesselId,
    /// The vessel's place in the fleet's id order (0 for the smallest id).
    pub fleet_index: u32,
    pub seed: u64,
    pub sampling_period_s: f64,
    pub duration_ticks: u64,
    /// The plant's per-tick deadline; an agent that hears no tick for much longer than this
    /// concludes the plant is gone.
    pub tick_deadline_ms: u64,
    /// How long the plant waits for the whole fleet to be ready (before the first tick).
    pub startup_timeout_ms: u64,
    pub fleet_size: u32,
    pub state_dim: u32,
    pub input_dim: u32,
    pub initial_state: Vec<f64>,
    /// The vessel's model, as the plant steps it: a controller kind that predicts with the
    /// fleet's model reads it here.
    pub model: ModelSetup,
    pub neighbours: Vec<NeighbourSetup>,
    /// The fleet's bound on `||u||_inf`.
    pub input_bound_inf: f64,
    /// The largest delay on this agent's outgoing links, in ticks: how many states beyond its
    /// horizon a broadcast carries so that receivers can shift it by its age.
    pub broadcast_extension: u32,
    /// The `[controller]` section: a controller kind of the registry and its bytes, which
    /// only the kind reads (it refuses what it cannot run).
    pub controller: KindSetup,
    /// The run's clock and this agent's own timer (docs/REALTIME.md).
    pub clock: AgentClockSetup,
    /// The compute budget of each of this agent's steps, microseconds (> 0); `None`: no budget.
    pub step_budget_us: Option<u64>,
}

impl Validate for Setup {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            Setup::Plant(plant) => plant.check(),
            Setup::Agent(agent) => agent.check(),
        }
    }
}

impl PlantSetup {
    fn check(&self) -> Result<(), ValidationError> {
        check_finite(
            "sampling_period_s",
            [self.sampling_period_s, self.input_bound_inf],
        )?;
        self.clock.check()?;
        for vessel in &self.vessels {
            vessel.model.check()?;
            let (n, _) = vessel.model.dims();
            check_vector("initial_state", &vessel.initial_state, n)?;
            vessel.disturbance.check(vessel.model.disturbance_dim())?;
        }
        for fault in &self.faults {
            fault.kind.check()?;
        }
        if self
            .faults
            .windows(2)
            .any(|pair| pair[0].tick > pair[1].tick)
        {
            return Err(ValidationError::new("faults", "not sorted by tick"));
        }
        Ok(())
    }
}

impl AgentSetup {
    fn check(&self) -> Result<(), ValidationError> {
        let n = self.state_dim as usize;
        check_vector("initial_state", &self.initial_state, n)?;
        self.clock.check()?;
        self.model.check()?;
        for neighbour in &self.neighbours {
            check_vector("neighbours.initial_state", &neighbour.initial_state, n)?;
            check_finite("neighbours.weight", [neighbour.weight])?;
        }
        if self.step_budget_us == Some(0) {
            return Err(ValidationError::new("step_budget_us", "is 0, must be > 0"));
        }
        check_finite("input_bound_inf", [self.input_bound_inf])
    }

    /// The compute budget of each step, if the scenario gives one.
    pub fn step_budget(&self) -> Option<std::time::Duration> {
        self.step_budget_us.map(std::time::Duration::from_micros)
    }
}
