//! File format of the Chapter 5 tables: `[model] kind = "auv_3dof"` and
//! `[controller] kind = "dlmpc"`. Same rules as `raw.rs`: every struct denies unknown fields.

use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAuv {
    pub mass: f64,
    pub inertia_z: f64,
    pub added_mass: Vec<f64>,
    pub linear_damping: Vec<f64>,
    pub quadratic_damping: Vec<f64>,
    pub substeps: Option<u32>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawDlmpcMode {
    Mpc,
    Auxiliary,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSineReference {
    pub speed: f64,
    pub amplitude: f64,
    pub omega: f64,
    #[serde(default)]
    pub phase: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFormation {
    pub vessel: u16,
    pub offset: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDlmpc {
    pub mode: RawDlmpcMode,
    pub use_observer: bool,
    pub collision_avoidance: bool,
    pub horizon: usize,
    pub model_substeps: u32,
    pub reference: RawSineReference,
    pub formation: Vec<RawFormation>,
    pub weight_formation: Vec<f64>,
    pub weight_tracking: Vec<f64>,
    pub weight_input: Vec<f64>,
    pub collision_gamma: f64,
    pub collision_smoothness: f64,
    pub safety_radius: f64,
    pub gain_kp: Vec<f64>,
    pub gain_kd: Vec<f64>,
    pub gain_lambda: Vec<f64>,
    pub observer_gains: Vec<f64>,
    pub observer_substeps: u32,
    pub scp_max_iterations: u32,
}
