//! The self-triggered min-max DMPC of thesis Chapter 3 (`kind = "min_max"`).

use crate::error::FieldError;
use crate::limits::{MAX_HORIZON, MAX_SCP_ITERATIONS};
use crate::raw::RawMinMax;
use crate::types::MinMaxSpec;
use crate::validate::controller::Dims;
use crate::validate::matrix::{shaped, symmetric_positive_definite};
use crate::validate::{in_range, positive};

/// Weights must be symmetric positive definite (Q_i, Q_ij, P_i in Section 3.2, R_i > 0), the
/// terminal gain maps a state to an input (m x n), `h_bar > 1` (the first-stages weight is
/// `1/h_bar < 1`), and `1 <= H_bar <= N` (Assumption 3.2: a plan cannot be held beyond its
/// horizon).
pub(crate) fn build(raw: RawMinMax, dims: Dims) -> Result<MinMaxSpec, FieldError> {
    let horizon = in_range(raw.horizon, 1, MAX_HORIZON, "controller.horizon")?;
    let max_interval = in_range(raw.max_interval, 1, horizon, "controller.max_interval")
        .map_err(|e| FieldError::new(e.field, format!("{} (1 <= H_bar <= N)", e.reason)))?;
    let square = |rows: &[Vec<f64>], field: &str, size: usize, what: &str| {
        let m = shaped(rows, (size, size), field, what)?;
        symmetric_positive_definite(&m, field)?;
        Ok::<_, FieldError>(m)
    };
    let (n, m) = (dims.n, dims.m);
    let state_weight_q = square(&raw.state_weight_q, "controller.state_weight_q", n, "n x n")?;
    let coupling_weight_q = square(
        &raw.coupling_weight_q,
        "controller.coupling_weight_q",
        n,
        "n x n",
    )?;
    let input_weight_r = square(&raw.input_weight_r, "controller.input_weight_r", m, "m x m")?;
    let terminal_weight_p = square(
        &raw.terminal_weight_p,
        "controller.terminal_weight_p",
        n,
        "n x n",
    )?;
    let terminal_level_squared = positive(
        raw.terminal_level_squared,
        "controller.terminal_level_squared",
    )?;
    let terminal_gain = shaped(
        &raw.terminal_gain,
        (m, n),
        "controller.terminal_gain",
        "m x n",
    )?;
    if !(raw.h_bar.is_finite() && raw.h_bar > 1.0) {
        let reason = format!("is {}, must be > 1 (the weight 1/h_bar < 1)", raw.h_bar);
        return Err(FieldError::new("controller.h_bar", reason));
    }
    Ok(MinMaxSpec {
        trigger_cost: raw.trigger_cost,
        horizon,
        max_interval,
        state_weight_q,
        coupling_weight_q,
        input_weight_r,
        terminal_weight_p,
        terminal_level: terminal_level_squared.sqrt(),
        terminal_gain,
        h_bar: raw.h_bar,
        consistency_bound: positive(raw.consistency_bound, "controller.consistency_bound")?,
        position_max: positive(raw.position_max, "controller.position_max")?,
        w_bound: positive(raw.w_bound, "controller.w_bound")?,
        v_bound: positive(raw.v_bound, "controller.v_bound")?,
        coupled: raw.coupled,
        max_scp_iterations: in_range(
            raw.max_scp_iterations,
            1,
            MAX_SCP_ITERATIONS,
            "controller.max_scp_iterations",
        )?,
    })
}
