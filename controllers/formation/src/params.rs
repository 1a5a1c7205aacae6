//! The `[controller] kind = "formation"` section and its checks against the fleet.

use kind::section::{in_range, non_negative, positive};
use kind::{FieldError, Fleet, ModelKind};
use serde::{Deserialize, Serialize};

use crate::model::DoubleIntegratorKind;

/// Longest prediction horizon: the condensed QP has `N * axes` variables.
pub const MAX_HORIZON: usize = 100;
/// Largest offset from the formation's centre and largest reference speed a file may give.
pub const MAX_OFFSET_M: f64 = 1e6;
pub const MAX_SPEED_M_S: f64 = 1e3;
/// Range of every cost weight: beyond it the QP is badly scaled, not more faithful.
pub const MAX_WEIGHT: f64 = 1e6;
pub const MIN_INPUT_WEIGHT: f64 = 1e-6;

/// One vessel's place in the formation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Offset {
    pub vessel: u16,
    /// `c_i`, metres, one number per axis.
    pub position: Vec<f64>,
}

/// The formation controller's parameters: the TOML section, the validated value and the wire
/// payload. Agent `i` minimises over its next `N` accelerations
///
/// `sum_k sum_{j in N_i} a_ij (q |p_i(k) - p_j(k) - (c_i - c_j)|^2 + s |v_i(k) - v_j(k)|^2)
///  + g |v_i(k) - v_ref|^2 + r sum_k |u_i(k)|^2`, subject to `|u_i(k)|_inf <= u_max`,
///
/// with its neighbours' trajectories as they last broadcast them (delayed, shifted by their age).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationParams {
    /// `N`, in `1..=100`.
    pub horizon: usize,
    /// `q > 0`, at most `1e6`.
    pub formation_weight: f64,
    /// `s >= 0`, at most `1e6`: agreement of velocities with the neighbours'.
    pub velocity_weight: f64,
    /// `g >= 0`, at most `1e6`: tracking of the reference velocity.
    pub reference_weight: f64,
    /// `r`, in `[1e-6, 1e6]`.
    pub input_weight: f64,
    /// `v_ref`, m/s, one number per axis, each at most `1e3` in magnitude.
    pub reference_velocity: Vec<f64>,
    /// One `[[controller.offset]]` per vessel.
    pub offset: Vec<Offset>,
}

impl FormationParams {
    /// `c_i` of vessel `id` (validation gives every vessel one).
    pub fn offset_of(&self, id: u16) -> Option<&[f64]> {
        self.offset
            .iter()
            .find(|o| o.vessel == id)
            .map(|o| o.position.as_slice())
    }
}

/// Every check of the section, in document order.
pub fn validate(params: &FormationParams, fleet: &Fleet) -> Result<(), FieldError> {
    fleet.require_model("formation", &[DoubleIntegratorKind::NAME])?;
    let axes = fleet.input_dim;
    in_range(params.horizon, 1, MAX_HORIZON, "controller.horizon")?;
    weight(
        positive(params.formation_weight, "controller.formation_weight")?,
        "controller.formation_weight",
    )?;
    weight(
        non_negative(params.velocity_weight, "controller.velocity_weight")?,
        "controller.velocity_weight",
    )?;
    weight(
        non_negative(params.reference_weight, "controller.reference_weight")?,
        "controller.reference_weight",
    )?;
    in_range(
        params.input_weight,
        MIN_INPUT_WEIGHT,
        MAX_WEIGHT,
        "controller.input_weight",
    )?;
    per_axis(
        &params.reference_velocity,
        axes,
        MAX_SPEED_M_S,
        "controller.reference_velocity",
    )?;
    offsets(params, fleet, axes)
}

fn weight(value: f64, field: &str) -> Result<f64, FieldError> {
    in_range(value, 0.0, MAX_WEIGHT, field)
}

/// One number per axis, each finite and at most `bound` in magnitude.
fn per_axis(values: &[f64], axes: usize, bound: f64, field: &str) -> Result<(), FieldError> {
    if values.len() != axes {
        let reason = format!("has {} numbers, the model has {axes} axes", values.len());
        return Err(FieldError::new(field, reason));
    }
    for (i, value) in values.iter().enumerate() {
        in_range(*value, -bound, bound, &format!("{field}[{i}]"))?;
    }
    Ok(())
}

/// Exactly one offset per vessel of the fleet, none for a vessel that is not in it.
fn offsets(params: &FormationParams, fleet: &Fleet, axes: usize) -> Result<(), FieldError> {
    for (i, offset) in params.offset.iter().enumerate() {
        let field = format!("controller.offset[{i}]");
        if fleet.vessel(offset.vessel).is_none() {
            let reason = format!("vessel {} is not in the fleet", offset.vessel);
            return Err(FieldError::new(format!("{field}.vessel"), reason));
        }
        if params.offset[..i].iter().any(|o| o.vessel == offset.vessel) {
            let reason = format!("vessel {} has a second offset", offset.vessel);
            return Err(FieldError::new(format!("{field}.vessel"), reason));
        }
        per_axis(
            &offset.position,
            axes,
            MAX_OFFSET_M,
            &format!("{field}.position"),
        )?;
    }
    match fleet
        .vessels
        .iter()
        .find(|v| params.offset_of(v.id).is_none())
    {
        Some(vessel) => Err(FieldError::new(
            "controller.offset",
            format!(
                "vessel {} has no offset (one [[controller.offset]] per vessel)",
                vessel.id
            ),
        )),
        None => Ok(()),
    }
}
