//! Parameters of the self-triggered min-max DMPC of thesis Chapter 3.

use crate::model::Oscillator;
pub use crate::params::TriggerCost;
use nalgebra::DMatrix;

/// Everything problem (3.4) and the scheduler (3.6) need, per agent.
#[derive(Debug, Clone, PartialEq)]
pub struct MinMaxParams {
    /// Prediction model (the nominal parameters of Section 3.5).
    pub model: Oscillator,
    /// Prediction horizon `N`.
    pub horizon: usize,
    /// Largest triggering interval `H_bar`; 1 makes the controller periodic (P-DMPC).
    pub max_interval: usize,
    /// `Q_i` (2 x 2), positive definite.
    pub state_weight_q: DMatrix<f64>,
    /// `Q_ij` (2 x 2), positive definite; the same for every neighbour.
    pub coupling_weight_q: DMatrix<f64>,
    /// `R_i` (1 x 1), positive.
    pub input_weight_r: DMatrix<f64>,
    /// `P_i` of the terminal cost and set (2 x 2), positive definite.
    pub terminal_weight_p: DMatrix<f64>,
    /// `rho_i`: `Omega_i = { x : ||x||_P <= rho_i }`.
    pub terminal_level: f64,
    /// Terminal controller `kappa_i(x) = K x` (1 x 2).
    pub terminal_gain: DMatrix<f64>,
    /// `h_bar_i > 1`: weight `1 / h_bar` on the first `H` stages.
    pub h_bar: f64,
    /// `Delta_i` of the consistency constraint (3.4d).
    pub consistency_bound: f64,
    /// `|u| <= u_max`.
    pub u_max: f64,
    /// `|x_1| <= position_max`, imposed on predicted states from step 1 on (THESIS-NOTES 2).
    pub position_max: f64,
    /// `|w| <= w_bound` (external force box of `D_i`).
    pub w_bound: f64,
    /// `|v| <= v_bound` (parametric uncertainty box of `D_i`).
    pub v_bound: f64,
    /// Largest communication delay `tau_bar` on this agent's outgoing links: the zero tail of
    /// the broadcast (3.2) is `H* + tau_bar` long.
    pub max_delay_ticks: usize,
    /// `false`: decentralised (DeMPC), no coupling term and nothing broadcast.
    pub coupled: bool,
    /// Bound on the sequential-convex-programming iterations per candidate `H`.
    pub max_scp_iterations: usize,
    /// What the scheduler (3.6) compares: `V^H <= V^1` (as printed) or the nominal costs.
    pub trigger_cost: TriggerCost,
}

impl MinMaxParams {
    /// States in every broadcast: `x*(0..=N)` and the longest zero tail, `H_bar + tau_bar`.
    /// A fixed length lets the runtime size its ports once.
    pub fn broadcast_len(&self) -> usize {
        self.horizon + 1 + self.max_interval + self.max_delay_ticks
    }
}
