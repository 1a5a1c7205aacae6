//! Validated Chapter 5 settings: the AUV model and the DLMPC controller.

/// The 3-DOF AUV of thesis (5.1)-(5.3): `M = diag(m - X_u', m - Y_v', I_z - N_r')`, all > 0;
/// damping coefficients >= 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuvModelSpec {
    pub mass: f64,
    pub inertia_z: f64,
    pub added_mass: [f64; 3],
    pub linear_damping: [f64; 3],
    pub quadratic_damping: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DlmpcModeSpec {
    /// Problem (5.25) by sequential convex programming.
    Mpc,
    /// The auxiliary law (5.18) alone.
    Auxiliary,
}

/// `x_r = speed t`, `y_r = amplitude sin(omega t + phase)`; speed > 0 (Assumption 5.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineReferenceSpec {
    pub speed: f64,
    pub amplitude: f64,
    pub omega: f64,
    pub phase: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DlmpcSpec {
    pub mode: DlmpcModeSpec,
    pub use_observer: bool,
    pub collision_avoidance: bool,
    /// `N` in `1..=MAX_HORIZON`, `T = N delta`.
    pub horizon: usize,
    pub model_substeps: u32,
    pub reference: SineReferenceSpec,
    /// `(vessel, d_ir)`, exactly one per vessel of the fleet, sorted by id.
    pub formation: Vec<(u16, [f64; 2])>,
    /// Diagonals, each >= 0 (`R` > 0).
    pub weight_formation: [f64; 6],
    pub weight_tracking: [f64; 6],
    pub weight_input: [f64; 3],
    /// `Gamma >= 0`, `k > 0`, `R > 0` of (5.23).
    pub collision_gamma: f64,
    pub collision_smoothness: f64,
    pub safety_radius: f64,
    /// Diagonals of `K_p`, `K_d`, `Lambda`, each > 0.
    pub gain_kp: [f64; 3],
    pub gain_kd: [f64; 3],
    pub gain_lambda: [f64; 3],
    /// ESO gains, > 0 with `k1 k2 > k3` (Hurwitz error dynamics (5.16)).
    pub observer_gains: [f64; 3],
    pub observer_substeps: u32,
    pub scp_max_iterations: u32,
}
