//! The validated, typed scenario that the rest of the runtime consumes.
//!
//! Everything here has already passed validation, so consumers (coordinator,
//! plant, agents) can rely on the documented invariants instead of
//! re-checking shapes and ranges.

use nalgebra::{DMatrix, DVector};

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
    /// State dimension n (rows of A).
    pub state_dim: usize,
    /// Input dimension m (columns of B).
    pub input_dim: usize,
    /// Bound on ‖u‖∞ for every vessel, > 0.
    pub input_bound_inf: f64,
    /// Sorted by id; ids are unique.
    pub vessels: Vec<Vessel>,
    /// Every directed link j->i for j in N_i, sorted by `(to, from)`.
    pub links: Vec<Link>,
    pub controller: ControllerSpec,
    /// The merged document (bases applied, seed override applied)
    /// re-serialised, so a run can store exactly what it ran. Loading it
    /// again (e.g. with [`crate::load_str`]) yields an equal `Scenario`.
    pub resolved_toml: String,
}

/// How simulated time advances.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClockConfig {
    pub mode: ClockMode,
    /// How long the coordinator waits for all agents in one tick before it
    /// declares the tick failed, in `1..=600_000`.
    pub tick_deadline_ms: u64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            mode: ClockMode::Lockstep,
            tick_deadline_ms: crate::limits::DEFAULT_TICK_DEADLINE_MS,
        }
    }
}

/// Clock modes; only lockstep exists so far (every tick waits for everyone).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    Lockstep,
}

/// The (identical) vessel dynamics.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSpec {
    /// x(k+1) = A x(k) + B u(k).
    LinearDiscrete { a: DMatrix<f64>, b: DMatrix<f64> },
    /// dx/dt = A x + B u, integrated with `substeps` RK4 steps per sampling
    /// period (input held constant over the period).
    LinearContinuous {
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        substeps: u32,
    },
    /// The Chapter 5 AUV (nonlinear, n = 6, m = 3), RK4 at `substeps` per period.
    Auv3Dof {
        params: crate::types_ch5::AuvModelSpec,
        substeps: u32,
    },
}

/// What `a()`/`b()` return for a model that has no matrices (the AUV): 0 x 0. Validation
/// only lets the DLMPC controller (which never asks) run on such a model.
static NO_MATRIX: std::sync::LazyLock<DMatrix<f64>> =
    std::sync::LazyLock::new(|| DMatrix::zeros(0, 0));

impl ModelSpec {
    /// (state dimension n, input dimension m).
    pub fn dims(&self) -> (usize, usize) {
        match self {
            Self::Auv3Dof { .. } => (6, 3),
            _ => (self.a().nrows(), self.b().ncols()),
        }
    }

    /// The state matrix A (n×n), whichever the model kind.
    pub fn a(&self) -> &DMatrix<f64> {
        match self {
            Self::LinearDiscrete { a, .. } | Self::LinearContinuous { a, .. } => a,
            Self::Auv3Dof { .. } => &NO_MATRIX,
        }
    }

    /// The input matrix B (n×m), whichever the model kind.
    pub fn b(&self) -> &DMatrix<f64> {
        match self {
            Self::LinearDiscrete { b, .. } | Self::LinearContinuous { b, .. } => b,
            Self::Auv3Dof { .. } => &NO_MATRIX,
        }
    }

    /// The `kind` name used in scenario files.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Self::LinearDiscrete { .. } => "linear_discrete",
            Self::LinearContinuous { .. } => "linear_continuous",
            Self::Auv3Dof { .. } => "auv_3dof",
        }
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
}

/// Additive disturbance w(k) on the state of one vessel. All vectors have
/// length n.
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
    /// The state-dependent ocean current of thesis (5.31) (AUV model only).
    OceanCurrent531,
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

/// Which controller every agent runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerSpec {
    /// The thesis' robust distributed MPC for consensus.
    RobustConsensus(RobustConsensusSpec),
    /// Linear consensus protocol with a pre-designed gain (no optimisation).
    Predesigned { gain_k: DMatrix<f64> },
    /// Pre-designed gain with the input saturated to the input bound.
    Bounded { gain_k: DMatrix<f64> },
    /// Chapter 5: DLMPC / auxiliary law for AUV formation tracking.
    Dlmpc(Box<crate::types_ch5::DlmpcSpec>),
}

impl ControllerSpec {
    /// The consensus feedback gain K (m×n); every consensus kind has one (DLMPC: 0 x 0).
    pub fn gain_k(&self) -> &DMatrix<f64> {
        match self {
            Self::RobustConsensus(spec) => &spec.gain_k,
            Self::Predesigned { gain_k } | Self::Bounded { gain_k } => gain_k,
            Self::Dlmpc(_) => &NO_MATRIX,
        }
    }

    /// The `kind` name used in scenario files.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Self::RobustConsensus(_) => "robust_consensus",
            Self::Predesigned { .. } => "predesigned",
            Self::Bounded { .. } => "bounded",
            Self::Dlmpc(_) => "dlmpc",
        }
    }

    /// Whether the controller is a consensus protocol, whose convergence
    /// analysis needs an undirected, connected communication graph. All
    /// current kinds are; a future non-consensus kind would return false.
    pub fn requires_connected_undirected_graph(&self) -> bool {
        match self {
            Self::RobustConsensus(_) | Self::Predesigned { .. } | Self::Bounded { .. } => true,
            // Formation tracking: every AUV hears the virtual leader, whatever the graph.
            Self::Dlmpc(_) => false,
        }
    }
}

/// Parameters of the robust consensus DMPC (thesis ch. 4).
#[derive(Debug, Clone, PartialEq)]
pub struct RobustConsensusSpec {
    /// Prediction horizon N, in `1..=500`, and > every link's τ_max.
    pub horizon: usize,
    /// Consensus gain K (m×n).
    pub gain_k: DMatrix<f64>,
    /// η > 0.
    pub eta: f64,
    /// ε² > 0.
    pub epsilon_squared: f64,
    /// Terminal weight S (n×n), symmetric positive definite.
    pub terminal_weight_s: DMatrix<f64>,
    /// Stage cost weight P (m×m), symmetric positive definite.
    pub cost_weight_p: DMatrix<f64>,
}

impl Scenario {
    /// One line for logs and `fleet validate`, e.g.
    /// `ch4-ex1-proposed: 5 vessels, n=5, m=2, 80 ticks of 1 s, robust_consensus N=10`.
    pub fn summary_line(&self) -> String {
        let count = self.vessels.len();
        let plural = if count == 1 { "" } else { "s" };
        let controller = match &self.controller {
            ControllerSpec::RobustConsensus(spec) => format!("robust_consensus N={}", spec.horizon),
            other => other.kind_name().to_string(),
        };
        format!(
            "{}: {count} vessel{plural}, n={}, m={}, {} ticks of {} s, {controller}",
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
