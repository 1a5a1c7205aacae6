//! The validated, typed scenario that the rest of the runtime consumes.
//!
//! Everything here has already passed validation, so consumers (coordinator,
//! plant, agents) can rely on the documented invariants instead of
//! re-checking shapes and ranges.

use nalgebra::DVector;

/// A fully validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Root seed of every random stream in a run (after any `--seed` override).
    pub seed: u64,
    /// Sampling period T of the discrete-time loop, > 0.
    pub sampling_period_s: f64,
    /// Number of control ticks to run, in `1..=limits::MAX_DURATION_TICKS`.
    pub duration_ticks: u64,
    pub clock: ClockConfig,
    pub model: ModelSpec,
    /// State dimension n (the model's).
    pub state_dim: usize,
    /// Input dimension m (the model's).
    pub input_dim: usize,
    /// Bound on ‖u‖∞ for every vessel, > 0.
    pub input_bound_inf: f64,
    /// Sorted by id; ids are unique.
    pub vessels: Vec<Vessel>,
    /// Every directed link j->i for j in N_i, sorted by `(to, from)`.
    pub links: Vec<Link>,
    pub controller: ControllerSpec,
    /// The compute budget per step (`[controller] step_budget_ms`, a vessel's own).
    pub step_budget: StepBudget,
    /// Scripted faults, sorted by `(tick, index)`.
    pub faults: Vec<crate::faults::Fault>,
    /// Agents in one OS process (`[processes] agents_per_process`), in
    /// `1..=limits::MAX_AGENTS_PER_PROCESS`; 1 by default ([`Scenario::agent_processes`]).
    pub agents_per_process: usize,
    /// The merged document (bases applied, seed override applied)
    /// re-serialised, so a run can store exactly what it ran. Loading it
    /// again (e.g. with [`crate::load_str`]) yields an equal `Scenario`.
    pub resolved_toml: String,
}

/// How simulated time advances.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockConfig {
    pub mode: ClockMode,
    /// How long the coordinator waits for all agents in one tick before it
    /// declares the tick failed, in `1..=600_000`.
    pub tick_deadline_ms: u64,
    /// Real time: a tick lasts `sampling_period_s / time_scale` wall seconds (> 0, and at least
    /// `limits::MIN_REALTIME_PERIOD_MS`). Ignored in lockstep.
    pub time_scale: f64,
    /// Real time: every agent's own timer unless overridden in `vessel_clocks`.
    pub agent: AgentClock,
    /// Real time: `[vessel.clock]` overrides, already merged with `agent`, by vessel id.
    pub vessel_clocks: std::collections::BTreeMap<u16, AgentClock>,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            mode: ClockMode::Lockstep,
            tick_deadline_ms: crate::limits::DEFAULT_TICK_DEADLINE_MS,
            time_scale: 1.0,
            agent: AgentClock::default(),
            vessel_clocks: std::collections::BTreeMap::new(),
        }
    }
}

impl ClockConfig {
    /// Vessel `id`'s own timer: its override, else the fleet's default.
    pub fn agent_clock(&self, id: u16) -> AgentClock {
        self.vessel_clocks.get(&id).copied().unwrap_or(self.agent)
    }
}

/// One agent's own timer in real time, in plant-time milliseconds (docs/REALTIME.md).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AgentClock {
    /// Phase of the first instant after the plant's tick 0, `>= 0`.
    pub offset_ms: f64,
    /// Fast (> 0) or slow (< 0) clock, `|drift_ppm| <= 1e5`.
    pub drift_ppm: f64,
    /// Uniform lateness of each instant in `[0, jitter_ms]`, `0 <= jitter_ms < T`.
    pub jitter_ms: f64,
}

/// Each agent's compute budget per step, milliseconds in
/// `limits::MIN_STEP_BUDGET_MS..=limits::MAX_STEP_BUDGET_MS`; none at all is today's runtime
/// (a step takes what it takes).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepBudget {
    /// `[controller] step_budget_ms`: every agent's, unless its vessel gives its own.
    pub fleet_ms: Option<f64>,
    /// `[[vessel]] step_budget_ms` overrides, by vessel id.
    pub vessel_ms: std::collections::BTreeMap<u16, f64>,
}

impl StepBudget {
    /// Vessel `id`'s budget, milliseconds: its own, else the fleet's, else none.
    pub fn of(&self, id: u16) -> Option<f64> {
        self.vessel_ms.get(&id).copied().or(self.fleet_ms)
    }

    /// Vessel `id`'s budget in whole microseconds (at least 1), as the agent's setup carries it.
    pub fn micros_of(&self, id: u16) -> Option<u64> {
        self.of(id).map(|ms| ((ms * 1000.0).round() as u64).max(1))
    }

    /// Whether any agent has a budget.
    pub fn is_set(&self) -> bool {
        self.fleet_ms.is_some() || !self.vessel_ms.is_empty()
    }
}

/// Clock modes: lockstep (every tick waits for everyone, deterministic) or real time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    Lockstep,
    Realtime,
}

impl ClockMode {
    /// The name used in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

impl std::str::FromStr for ClockMode {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "lockstep" => Ok(Self::Lockstep),
            "realtime" => Ok(Self::Realtime),
            other => Err(format!(
                "unknown clock mode `{other}`: expected lockstep or realtime"
            )),
        }
    }
}

/// The vessels' dynamics: a model kind from the registry (`kind::ModelKind`), its section,
/// and the shape every vessel's model has.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    pub model: kind::Plugged<dyn kind::DynModelKind>,
    pub shape: kind::ModelShape,
}

impl ModelSpec {
    /// `(n, m)`: state and input dimensions.
    pub fn dims(&self) -> (usize, usize) {
        (self.shape.state_dim(), self.shape.input_dim())
    }

    /// Length of every vessel's disturbance vector: n (additive on the state) unless the model
    /// names its own components.
    pub fn disturbance_dim(&self) -> usize {
        self.shape.disturbance_dim()
    }

    /// The `kind` name used in scenario files.
    pub fn kind_name(&self) -> &'static str {
        self.model.kind.name()
    }
}

/// One vessel (agent + plant instance).
#[derive(Debug, Clone, PartialEq)]
pub struct Vessel {
    /// In `1..=65535`, unique in the fleet.
    pub id: u16,
    /// Length n.
    pub initial_state: DVector<f64>,
    /// `(neighbour id, weight a_ij)`, in file order; weights are > 0.
    pub neighbours: Vec<(u16, f64)>,
    pub disturbance: DisturbanceSpec,
    /// The vessel's own table of the model's parameters, the model kind's bytes (empty when
    /// the kind has none, `kind::ModelKind::VESSEL_KEY`).
    pub model_vessel: Vec<u8>,
    /// Its place in the file's `[[vessel]]` list (error messages name it).
    pub file_index: usize,
}

/// Disturbance of one vessel: vectors of the model's disturbance length (additive w(k) on the
/// state, length n, unless the model names its own components).
#[derive(Debug, Clone, PartialEq)]
pub enum DisturbanceSpec {
    None,
    /// w_r(k) = amplitude_r · sin(angular_frequency_r · k·T + phase_r); amplitudes >= 0.
    Sine {
        amplitude: DVector<f64>,
        angular_frequency: DVector<f64>,
        phase: DVector<f64>,
    },
    /// w_r(k) i.i.d. per tick, uniform in [-bound_r, bound_r] (seeded per
    /// vessel by the plant); bounds >= 0.
    Uniform {
        bound: DVector<f64>,
    },
    /// A disturbance the model evaluates itself, by the name its kind gives it (one that
    /// depends on the state, like an ocean current felt where the vessel is).
    Model(String),
}

/// The communication link carrying vessel `from`'s data to vessel `to`
/// (`from` is in N_to).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Link {
    pub from: u16,
    pub to: u16,
    pub delay: DelaySpec,
}

/// Communication delay of a link, in ticks. τ = 1 means "no delay": data sent
/// at tick k is used at tick k+1, which is the earliest possible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DelaySpec {
    Fixed {
        ticks: u32,
    },
    /// Each message independently delayed by a uniform integer in
    /// `min_ticks..=max_ticks`.
    Uniform {
        min_ticks: u32,
        max_ticks: u32,
    },
}

impl DelaySpec {
    /// The worst-case delay τ_max of this link (what Assumption 4.3 bounds).
    pub fn max_ticks(&self) -> u32 {
        match *self {
            Self::Fixed { ticks } => ticks,
            Self::Uniform { max_ticks, .. } => max_ticks,
        }
    }
}

impl Default for DelaySpec {
    fn default() -> Self {
        Self::Fixed { ticks: 1 }
    }
}

/// Which controller every agent runs: a controller kind from the registry
/// (`kind::ControllerKind`) and its section.
pub type ControllerSpec = kind::Plugged<dyn kind::DynControllerKind>;

impl Scenario {
    /// One line for logs and `fleet validate`, e.g.
    /// `ring3: 3 vessels, n=2, m=1, 80 ticks of 1 s, KIND DESCRIPTION`, where the controller
    /// kind describes itself (`ControllerKind::describe`).
    pub fn summary_line(&self) -> String {
        let count = self.vessels.len();
        let plural = if count == 1 { "" } else { "s" };
        let plugged = &self.controller;
        let details = plugged.kind.describe(&plugged.params);
        let controller = format!("{} {details}", plugged.kind.name())
            .trim_end()
            .to_string();
        let budget = match (self.step_budget.fleet_ms, self.step_budget.vessel_ms.len()) {
            (Some(ms), 0) => format!(", step budget {ms} ms"),
            (Some(ms), own) => format!(", step budget {ms} ms (vessels with their own: {own})"),
            (None, 0) => String::new(),
            (None, own) => format!(", step budget (vessels with their own: {own})"),
        };
        format!(
            "{}: {count} vessel{plural}, n={}, m={}, {} ticks of {} s, {controller}{budget}",
            self.name, self.state_dim, self.input_dim, self.duration_ticks, self.sampling_period_s
        )
    }

    /// Looks a vessel up by id (vessels are sorted, so this is a binary search).
    pub fn vessel(&self, id: u16) -> Option<&Vessel> {
        self.vessels
            .binary_search_by_key(&id, |v| v.id)
            .ok()
            .and_then(|i| self.vessels.get(i))
    }

    /// The link carrying `from`'s data to `to`, if `from` is a neighbour of `to`.
    pub fn link(&self, from: u16, to: u16) -> Option<&Link> {
        self.links
            .binary_search_by_key(&(to, from), |l| (l.to, l.from))
            .ok()
            .and_then(|i| self.links.get(i))
    }

    /// The fleet as a kind sees it (`kind::Fleet`): validation and results take it.
    pub fn fleet(&self) -> kind::Fleet {
        fleet_view(
            &self.model,
            (
                self.sampling_period_s,
                self.duration_ticks,
                self.input_bound_inf,
            ),
            &self.vessels,
            &self.links,
        )
    }

    /// The largest delay over all links (τ_max of the whole fleet); 1 if
    /// there are no links (a single vessel).
    pub fn max_delay_ticks(&self) -> u32 {
        self.links
            .iter()
            .map(|l| l.delay.max_ticks())
            .max()
            .unwrap_or(1)
    }
}

/// [`Scenario::fleet`] from its parts (validation has them before the scenario exists).
/// `timing`: `(sampling_period_s, duration_ticks, input_bound_inf)`.
pub(crate) fn fleet_view(
    model: &ModelSpec,
    (sampling_period_s, duration_ticks, input_bound_inf): (f64, u64, f64),
    vessels: &[Vessel],
    links: &[Link],
) -> kind::Fleet {
    let (state_dim, input_dim) = model.dims();
    kind::Fleet {
        model: model.kind_name().to_string(),
        model_params: model.model.params.clone(),
        state_dim,
        input_dim,
        sampling_period_s,
        duration_ticks,
        input_bound_inf,
        vessels: vessels
            .iter()
            .map(|v| kind::FleetVessel {
                id: v.id,
                file_index: v.file_index,
                initial_state: v.initial_state.as_slice().to_vec(),
                neighbours: v.neighbours.clone(),
                model_vessel: v.model_vessel.clone(),
            })
            .collect(),
        links: links
            .iter()
            .map(|l| kind::FleetLink {
                from: l.from,
                to: l.to,
                max_delay_ticks: l.delay.max_ticks(),
            })
            .collect(),
    }
}
