//! Each process's part of the scenario, served by the coordinator (the only reader of the
//! scenario file) at start-up. A restarted process gets the same part again.

use serde::{Deserialize, Serialize};

use crate::auv::AuvParams;
use crate::clock::{AgentClockSetup, ClockSetup};
use crate::codec::{check_finite, Validate, ValidationError};
use crate::dlmpc::DlmpcSetup;
use crate::faults::{LinkFault, ScriptedFault};
use crate::ids::{KindName, RunId, VesselId};
use crate::matrix::{check_vector, Matrix};
use crate::tube_platoon::{SurgeParams, TubePlatoonSetup};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Setup {
    Plant(PlantSetup),
    Agent(Box<AgentSetup>),
}

/// What the coordinator tells every process while a run goes on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RunControl {
    /// Everything of the run has been collected: processes may exit. A publisher that exits
    /// before its last messages are read takes them with it (its shared memory goes), so the
    /// plant and the agents wait for this before leaving.
    Collected,
    /// iceoryx2 reports `agent`'s process dead: the plant stops waiting for it at once.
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ModelSetup {
    /// The nonlinear oscillator of thesis Section 3.5 (`models::Oscillator`), discrete with
    /// `T` = the sampling period; its disturbance is `d = [w, v]` (dimension 2).
    Oscillator {
        mass: f64,
        stiffness: f64,
        damping: f64,
    },
    /// Thesis (6.2): state `[x, mu]`, input the surge force, disturbance `[w_x (m/s), w (N)]`;
    /// RK4 at `substeps` sub-steps per tick.
    Surge { params: SurgeParams, substeps: u32 },
    /// The 3-DOF AUV of thesis (5.1)-(5.3), RK4 at `substeps` sub-steps per tick, input held.
    Auv3Dof { params: AuvParams, substeps: u32 },
    /// A model kind from the registry; its disturbance is additive on the state.
    Plugin {
        model: KindSetup,
        state_dim: u32,
        input_dim: u32,
    },
}

/// A plug-in kind's section: its name, and its parameters as the kind's own bytes
/// ([`crate::encode_section`]), which only the kind decodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KindSetup {
    pub kind: KindName,
    pub params: Vec<u8>,
}

/// State, input and disturbance dimensions of [`ModelSetup::Oscillator`].
const OSCILLATOR_DIMS: (usize, usize, usize) = (2, 1, 2);

impl ModelSetup {
    /// (state dimension, input dimension)
    pub fn dims(&self) -> (usize, usize) {
        match self {
            Self::Auv3Dof { .. } => (6, 3),
            Self::Surge { .. } => (2, 1),
            Self::Oscillator { .. } => (OSCILLATOR_DIMS.0, OSCILLATOR_DIMS.1),
            Self::Plugin {
                state_dim,
                input_dim,
                ..
            } => (*state_dim as usize, *input_dim as usize),
        }
    }

    /// Length of the disturbance vector: the state dimension for the linear models (additive
    /// `w`), 2 for the oscillator (`d = [w, v]`).
    pub fn disturbance_dim(&self) -> usize {
        match self {
            Self::Surge { .. } | Self::Auv3Dof { .. } | Self::Plugin { .. } => self.dims().0,
            Self::Oscillator { .. } => OSCILLATOR_DIMS.2,
        }
    }

    fn check(&self) -> Result<(), ValidationError> {
        match self {
            Self::Surge { params, .. } => params.check("model.surge"),
            Self::Auv3Dof { params, .. } => crate::auv::check(params),
            Self::Plugin {
                state_dim,
                input_dim,
                ..
            } => {
                if *state_dim == 0 || *input_dim == 0 {
                    Err(ValidationError::new("model.dims", "empty"))
                } else {
                    Ok(())
                }
            }
            Self::Oscillator {
                mass,
                stiffness,
                damping,
            } => {
                check_finite("model.oscillator", [*mass, *stiffness, *damping])?;
                if *mass > 0.0 {
                    Ok(())
                } else {
                    Err(ValidationError::new("model.mass", "must be > 0"))
                }
            }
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
    /// The state-dependent ocean current of thesis (5.31) (AUV models only), an earth-frame
    /// acceleration evaluated inside every integration stage.
    OceanCurrent531,
}

impl DisturbanceSetup {
    fn check(&self, n: usize) -> Result<(), ValidationError> {
        match self {
            Self::None | Self::OceanCurrent531 => Ok(()),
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
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControllerSetup {
    /// Chapter 5: DLMPC / auxiliary law for AUV formation tracking.
    Dlmpc(Box<DlmpcSetup>),
    /// Chapter 6: tube-based DMPC platooning (or its nominal baseline).
    TubePlatoon(Box<TubePlatoonSetup>),
    /// Self-triggered min-max DMPC (thesis Chapter 3); one field per `MinMaxParams` field.
    MinMax(Box<MinMaxSetup>),
    /// A controller kind from the registry.
    Plugin(KindSetup),
}

/// Which cost the Chapter 3 scheduler (3.6) compares across triggering intervals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TriggerCost {
    /// `V^H`, the min-max optimal value, as printed.
    WorstCase,
    /// The nominal-scenario cost of each candidate's plan (an exploration, not the thesis).
    Nominal,
}

/// The Chapter 3 controller's parameters on the wire (see `agent::controller::MinMaxParams`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMaxSetup {
    /// Prediction model: the oscillator's nominal `m`, `k'`, `h'`; `T` = the sampling period.
    pub mass: f64,
    pub stiffness: f64,
    pub damping: f64,
    /// `N`
    pub horizon: u32,
    /// `H_bar`
    pub max_interval: u32,
    /// `Q_i` (2 x 2)
    pub state_weight_q: Matrix,
    /// `Q_ij` (2 x 2)
    pub coupling_weight_q: Matrix,
    /// `R_i` (1 x 1)
    pub input_weight_r: Matrix,
    /// `P_i` (2 x 2)
    pub terminal_weight_p: Matrix,
    /// `rho_i` of `Omega_i = { ||x||_P <= rho_i }`
    pub terminal_level: f64,
    /// `kappa_i(x) = K x` (1 x 2)
    pub terminal_gain: Matrix,
    pub h_bar: f64,
    /// `Delta_i` of (3.4d)
    pub consistency_bound: f64,
    pub u_max: f64,
    pub position_max: f64,
    pub w_bound: f64,
    pub v_bound: f64,
    /// Largest delay on the agent's outgoing links (`tau_bar`), ticks.
    pub max_delay_ticks: u32,
    /// `false`: decentralised, nothing broadcast, no coupling term.
    pub coupled: bool,
    pub max_scp_iterations: u32,
    pub trigger_cost: TriggerCost,
}

impl MinMaxSetup {
    fn check(&self, n: usize, m: usize) -> Result<(), ValidationError> {
        let (sn, sm, _) = OSCILLATOR_DIMS;
        if (n, m) != (sn, sm) {
            return Err(ValidationError::new(
                "controller.min_max",
                format!("needs the oscillator's dimensions n = {sn}, m = {sm}, got {n}, {m}"),
            ));
        }
        self.state_weight_q
            .check("controller.state_weight_q", Some((n, n)))?;
        self.coupling_weight_q
            .check("controller.coupling_weight_q", Some((n, n)))?;
        self.input_weight_r
            .check("controller.input_weight_r", Some((m, m)))?;
        self.terminal_weight_p
            .check("controller.terminal_weight_p", Some((n, n)))?;
        self.terminal_gain
            .check("controller.terminal_gain", Some((m, n)))?;
        check_finite(
            "controller.min_max",
            [
                self.mass,
                self.stiffness,
                self.damping,
                self.terminal_level,
                self.h_bar,
                self.consistency_bound,
                self.u_max,
                self.position_max,
                self.w_bound,
                self.v_bound,
            ],
        )?;
        if self.horizon == 0 || self.max_interval == 0 || self.max_interval > self.horizon {
            return Err(ValidationError::new(
                "controller.max_interval",
                "needs 1 <= max_interval <= horizon",
            ));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentSetup {
    pub run: RunId,
    pub id: VesselId,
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
    pub controller: ControllerSetup,
    /// The run's clock and this agent's own timer (docs/REALTIME.md).
    pub clock: AgentClockSetup,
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
        check_finite("input_bound_inf", [self.input_bound_inf])?;
        self.controller.check(n, self.input_dim as usize)
    }
}

impl ControllerSetup {
    fn check(&self, n: usize, m: usize) -> Result<(), ValidationError> {
        match self {
            Self::MinMax(setup) => setup.check(n, m),
            Self::TubePlatoon(setup) => setup.check(),
            Self::Dlmpc(setup) => setup.check(n, m),
            // Only the kind reads its bytes; it refuses what it cannot run.
            Self::Plugin(_) => Ok(()),
        }
    }
}
