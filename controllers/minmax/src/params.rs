//! The `[controller] kind = "min_max"` section (thesis Section 3.5) and its checks.

use kind::matrix::{shaped, symmetric_positive_definite, Rows};
use kind::section::{in_range, positive};
use kind::{FieldError, Fleet, ModelKind};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::model::OscillatorKind;

/// Longest prediction horizon `N` a file may give.
pub const MAX_HORIZON: usize = 500;
/// Largest bound on the sequential-convex-programming iterations per candidate `H`.
pub const MAX_SCP_ITERATIONS: usize = 100;

/// Which cost the scheduler (3.6) compares across triggering intervals.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerCost {
    /// `V^H <= V^1` on the min-max optimal values, as printed.
    #[default]
    WorstCase,
    /// The same test on each candidate plan's nominal-scenario cost: an exploration of why
    /// our `T_bar` differs from the thesis's (docs/ch3.md), not the printed scheduler.
    Nominal,
}

/// The self-triggered min-max DMPC's parameters: the TOML section, the validated value and the
/// wire payload. The prediction model is the fleet's oscillator, `u_max` the fleet's input
/// bound, `tau_bar` the agent's largest outgoing delay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MinMaxSection {
    /// `N`, in `2..=500` (the controller's stage costs need two stages).
    pub horizon: usize,
    /// `H_bar`, in `1..=N` (1: periodic).
    pub max_interval: usize,
    /// `Q_i` (n x n), symmetric positive definite.
    pub state_weight_q: Rows,
    /// `Q_ij` (n x n), symmetric positive definite; the same for every neighbour.
    pub coupling_weight_q: Rows,
    /// `R_i` (m x m), symmetric positive definite.
    pub input_weight_r: Rows,
    /// `P_i` (n x n) of the terminal cost and set, symmetric positive definite.
    pub terminal_weight_p: Rows,
    /// `rho^2 > 0`: the thesis prints `Omega = { ||x||_P <= sqrt(6.0) }`.
    pub terminal_level_squared: f64,
    /// `kappa_i(x) = K x` (m x n).
    pub terminal_gain: Rows,
    /// `h_bar > 1`: weight `1 / h_bar` on the first `H` stages.
    pub h_bar: f64,
    /// `Delta_i > 0` of the consistency constraint (3.4d).
    pub consistency_bound: f64,
    /// `|x_1| <= position_max`, > 0.
    pub position_max: f64,
    /// `|w| <= w_bound`, > 0 (external force box of `D_i`).
    pub w_bound: f64,
    /// `|v| <= v_bound`, > 0 (parametric uncertainty box of `D_i`).
    pub v_bound: f64,
    /// `false`: decentralised (DeMPC), no coupling term and nothing broadcast.
    pub coupled: bool,
    /// In `1..=100`.
    pub max_scp_iterations: usize,
    /// `worst_case` (default, as printed) or `nominal`.
    #[serde(default)]
    pub trigger_cost: TriggerCost,
}

/// The section's matrices, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    pub state_q: DMatrix<f64>,
    pub coupling_q: DMatrix<f64>,
    pub input_r: DMatrix<f64>,
    pub terminal_p: DMatrix<f64>,
    pub terminal_gain: DMatrix<f64>,
}

impl MinMaxSection {
    /// The matrices, shaped for `n` states and `m` inputs.
    pub fn weights(&self, n: usize, m: usize) -> Result<Weights, FieldError> {
        let square = |rows: &Rows, field: &str, size: usize, what: &str| {
            let matrix = shaped(rows, (size, size), field, what)?;
            symmetric_positive_definite(&matrix, field)?;
            Ok::<_, FieldError>(matrix)
        };
        Ok(Weights {
            state_q: square(
                &self.state_weight_q,
                "controller.state_weight_q",
                n,
                "n x n",
            )?,
            coupling_q: square(
                &self.coupling_weight_q,
                "controller.coupling_weight_q",
                n,
                "n x n",
            )?,
            input_r: square(
                &self.input_weight_r,
                "controller.input_weight_r",
                m,
                "m x m",
            )?,
            terminal_p: square(
                &self.terminal_weight_p,
                "controller.terminal_weight_p",
                n,
                "n x n",
            )?,
            terminal_gain: shaped(
                &self.terminal_gain,
                (m, n),
                "controller.terminal_gain",
                "m x n",
            )?,
        })
    }
}

/// The model must be the oscillator; weights must be symmetric positive definite (Q_i, Q_ij,
/// P_i in Section 3.2, R_i > 0), the terminal gain maps a state to an input (m x n),
/// `h_bar > 1` (the first-stages weight is `1/h_bar < 1`), and `1 <= H_bar <= N`
/// (Assumption 3.2: a plan cannot be held beyond its horizon). Checked in document order.
pub fn validate(section: &MinMaxSection, fleet: &Fleet) -> Result<(), FieldError> {
    fleet.require_model(
        <crate::MinMaxKind as kind::ControllerKind>::NAME,
        &[OscillatorKind::NAME],
    )?;
    let horizon = in_range(section.horizon, 2, MAX_HORIZON, "controller.horizon")?;
    in_range(section.max_interval, 1, horizon, "controller.max_interval")
        .map_err(|e| FieldError::new(e.field, format!("{} (1 <= H_bar <= N)", e.reason)))?;
    section.weights(fleet.state_dim, fleet.input_dim)?;
    positive(
        section.terminal_level_squared,
        "controller.terminal_level_squared",
    )?;
    if !(section.h_bar.is_finite() && section.h_bar > 1.0) {
        let reason = format!("is {}, must be > 1 (the weight 1/h_bar < 1)", section.h_bar);
        return Err(FieldError::new("controller.h_bar", reason));
    }
    positive(section.consistency_bound, "controller.consistency_bound")?;
    positive(section.position_max, "controller.position_max")?;
    positive(section.w_bound, "controller.w_bound")?;
    positive(section.v_bound, "controller.v_bound")?;
    in_range(
        section.max_scp_iterations,
        1,
        MAX_SCP_ITERATIONS,
        "controller.max_scp_iterations",
    )?;
    Ok(())
}
