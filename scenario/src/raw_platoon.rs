//! File format of the Chapter 6 tables: per-vessel surge parameters and the platoon
//! controller (`kind = "tube_platoon"` or `"nominal_platoon"`).

use serde::Deserialize;

/// `[vessel.surge]`: the columns of thesis Table 6.2.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSurge {
    /// `m_i`, kg.
    pub mass: f64,
    /// `X_udot`, kg (printed negative).
    pub added_mass: f64,
    /// `X_u`, kg/s (<= 0).
    pub linear_drag: f64,
    /// `X_|u|u`, kg/m (<= 0).
    pub quadratic_drag: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSurgeModel {
    pub substeps: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPlatoonWeights {
    pub q: Vec<f64>,
    pub q_pred: Vec<f64>,
    pub p: Vec<f64>,
    pub p_pred: Vec<f64>,
    pub h: Vec<f64>,
    pub f: Vec<f64>,
    pub r: f64,
    pub r_pred: f64,
}

/// `[controller.ancillary]`: one entry per vessel, in id order (Table 6.4 and Section 6.5).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAncillary {
    pub k_p: Vec<f64>,
    pub k_d: Vec<f64>,
    pub nominal_input_bound: Vec<f64>,
    pub tube_position_bound: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPlatoon {
    pub horizon: usize,
    pub spacing_m: f64,
    pub safe_distance_m: f64,
    pub terminal_level: f64,
    pub assumed_bound: f64,
    /// `[[time_s, speed], ...]`.
    pub reference_speed: Vec<Vec<f64>>,
    pub terminal_gain: Vec<f64>,
    pub scp_max_iterations: u32,
    pub scp_tolerance: f64,
    pub plan_points: u32,
    /// `"propagated"` (default, tube MPC) or `"measured"`.
    pub nominal_start: Option<String>,
    pub weights: RawPlatoonWeights,
    pub ancillary: Option<RawAncillary>,
}
