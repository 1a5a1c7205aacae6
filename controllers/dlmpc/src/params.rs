//! The `[controller] kind = "dlmpc"` section (problem (5.25), the auxiliary law (5.18), the ESO
//! (5.14)) and its checks.

use kind::section::{in_range, positive};
use kind::{FieldError, Fleet, ModelKind};
use serde::{Deserialize, Serialize};

use crate::auv::Integrator;
use crate::model::{AuvKind, MAX_SUBSTEPS};

/// Largest prediction horizon `N` a file may give.
pub const MAX_HORIZON: usize = 500;
/// Largest number of SCP iterations per step (each is a QP solve).
pub const MAX_SCP_ITERATIONS: u32 = 100;

/// What computes the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DlmpcMode {
    /// Problem (5.25) by sequential convex programming.
    Mpc,
    /// The auxiliary law (5.18) alone.
    Auxiliary,
}

/// How a neighbour's broadcast `x_j(k | t_s)`, `k = 0, 1, ...`, sent at tick `t_s`, is laid
/// over this step's horizon `t + k delta`, `k = 1..=N`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AssumedTrajectory {
    /// Shifted by its age, `x_j(t - t_s + k | t_s)`: each predicted state at the time it
    /// predicts (Section 5.3.2.2).
    #[default]
    Shifted,
    /// As sent, `x_j(k | t_s)` whatever its age: the book companion scripts (`I_1.m`,
    /// `I_2.m`) compare their step `k` with the `k`-th state a neighbour sent, also when it was
    /// sent a step earlier.
    AsSent,
}

/// The virtual leader (5.30): `x_r = speed t`, `y_r = amplitude sin(omega t + phase)`; `speed > 0`
/// (Assumption 5.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineReference {
    pub speed: f64,
    pub amplitude: f64,
    pub omega: f64,
    #[serde(default)]
    pub phase: f64,
}

/// `p_i - p_r -> d_ir` for one vessel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationEntry {
    pub vessel: u16,
    /// Two numbers, metres.
    pub offset: Vec<f64>,
}

/// The DLMPC's parameters: the TOML section, the validated value and the wire payload. The
/// prediction model is the fleet's AUV, `tau_max` the fleet's input bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DlmpcSection {
    pub mode: DlmpcMode,
    /// With the ESO, the auxiliary law subtracts the estimated current; without, it uses zero.
    pub use_observer: bool,
    /// Whether the collision cost (5.23) is in the objective.
    pub collision_avoidance: bool,
    /// `N` in `1..=500`, in sampling periods (`T = N delta`).
    pub horizon: usize,
    /// RK4 sub-steps of the predictions per sampling period, in `1..=10000`.
    pub model_substeps: u32,
    pub reference: SineReference,
    /// Exactly one offset per vessel of the fleet.
    pub formation: Vec<FormationEntry>,
    /// How the predictions integrate each sub-step, `"rk4"` (default) or `"euler"` (with
    /// `model_substeps = 1`, the book companion code's predictions).
    #[serde(default)]
    pub model_integrator: Integrator,
    /// Diagonals of `Q_i` (formation, six numbers >= 0), `Q'_i` (tracking, six >= 0), `R_i`
    /// (input, three > 0).
    pub weight_formation: Vec<f64>,
    pub weight_tracking: Vec<f64>,
    pub weight_input: Vec<f64>,
    /// The same two state weights at the last predicted state `x(t_k + T)` (the companion
    /// scripts' `Q_f`, which in `I_2.m` weighs the whole formation state there); absent, the
    /// running weights.
    #[serde(default)]
    pub weight_formation_terminal: Option<Vec<f64>>,
    #[serde(default)]
    pub weight_tracking_terminal: Option<Vec<f64>>,
    /// Whether the collision cost is charged at the last predicted state too (default true;
    /// the companion script `I_2.m` charges it at steps `1..N-1` only).
    #[serde(default = "charged")]
    pub collision_at_terminal: bool,
    /// How neighbours' broadcasts are laid over the horizon (default `"shifted"`).
    #[serde(default)]
    pub assumed_trajectory: AssumedTrajectory,
    /// Collision cost (5.23), `Gamma / (1 + exp(k (d - 2R)))`: `Gamma >= 0`, smoothness
    /// `k > 0`, safety radius `R > 0`; the companion scripts' `1e4 / (1 + exp(10 d - 6))` is
    /// `Gamma = 1e4`, `k = 10`, `R = 0.3`. `2R` is also the safety distance the metrics count.
    pub collision_gamma: f64,
    pub collision_smoothness: f64,
    pub safety_radius: f64,
    /// Backstepping gains: diagonals of `K_p`, `K_d`, `Lambda`, three numbers > 0 each.
    pub gain_kp: Vec<f64>,
    pub gain_kd: Vec<f64>,
    pub gain_lambda: Vec<f64>,
    /// ESO gains `k1, k2, k3 > 0` with `k1 k2 > k3` (Hurwitz error dynamics (5.16)).
    pub observer_gains: Vec<f64>,
    /// ESO sub-steps per sampling period, in `1..=10000`.
    pub observer_substeps: u32,
    /// In `1..=100`.
    pub scp_max_iterations: u32,
}

/// The section's vectors as the controller takes them, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vectors {
    pub weight_formation: [f64; 6],
    pub weight_tracking: [f64; 6],
    pub weight_formation_terminal: [f64; 6],
    pub weight_tracking_terminal: [f64; 6],
    pub weight_input: [f64; 3],
    pub gain_kp: [f64; 3],
    pub gain_kd: [f64; 3],
    pub gain_lambda: [f64; 3],
    pub observer_gains: [f64; 3],
}

fn f(name: &str) -> String {
    format!("controller.{name}")
}

fn charged() -> bool {
    true
}

impl DlmpcSection {
    /// The fixed-length vectors, in document order.
    pub fn vectors(&self) -> Result<Vectors, FieldError> {
        let observer_gains = strictly_positive::<3>(&self.observer_gains, &f("observer_gains"))?;
        if observer_gains[0] * observer_gains[1] <= observer_gains[2] {
            return Err(FieldError::new(
                f("observer_gains"),
                "must satisfy k1 k2 > k3 (Hurwitz ESO error dynamics (5.16))",
            ));
        }
        let weight_formation = non_negative::<6>(&self.weight_formation, &f("weight_formation"))?;
        let weight_tracking = non_negative::<6>(&self.weight_tracking, &f("weight_tracking"))?;
        let terminal = |given: &Option<Vec<f64>>, name: &str, running: [f64; 6]| match given {
            Some(values) => non_negative::<6>(values, &f(name)),
            None => Ok(running),
        };
        Ok(Vectors {
            weight_formation_terminal: terminal(
                &self.weight_formation_terminal,
                "weight_formation_terminal",
                weight_formation,
            )?,
            weight_tracking_terminal: terminal(
                &self.weight_tracking_terminal,
                "weight_tracking_terminal",
                weight_tracking,
            )?,
            weight_formation,
            weight_tracking,
            weight_input: strictly_positive::<3>(&self.weight_input, &f("weight_input"))?,
            gain_kp: strictly_positive::<3>(&self.gain_kp, &f("gain_kp"))?,
            gain_kd: strictly_positive::<3>(&self.gain_kd, &f("gain_kd"))?,
            gain_lambda: strictly_positive::<3>(&self.gain_lambda, &f("gain_lambda"))?,
            observer_gains,
        })
    }

    /// `(vessel, d_ir)` of every vessel, sorted by id (validation gives each exactly one).
    pub fn offsets(&self) -> Vec<(u16, [f64; 2])> {
        let mut out: Vec<(u16, [f64; 2])> = self
            .formation
            .iter()
            .filter_map(|e| Some((e.vessel, <[f64; 2]>::try_from(e.offset.as_slice()).ok()?)))
            .collect();
        out.sort_by_key(|(id, _)| *id);
        out
    }
}

/// Every check of the section; the model must be the AUV.
pub fn validate(section: &DlmpcSection, fleet: &Fleet) -> Result<(), FieldError> {
    fleet.require_model(
        <crate::DlmpcKind as kind::ControllerKind>::NAME,
        &[AuvKind::NAME],
    )?;
    in_range(section.horizon, 1, MAX_HORIZON, &f("horizon"))?;
    positive(section.reference.speed, &f("reference.speed"))?;
    in_range(
        section.model_substeps,
        1,
        MAX_SUBSTEPS,
        &f("model_substeps"),
    )?;
    formation(section, fleet)?;
    section.vectors()?;
    non_negative::<1>(&[section.collision_gamma], &f("collision_gamma"))?;
    positive(section.collision_smoothness, &f("collision_smoothness"))?;
    positive(section.safety_radius, &f("safety_radius"))?;
    in_range(
        section.observer_substeps,
        1,
        MAX_SUBSTEPS,
        &f("observer_substeps"),
    )?;
    in_range(
        section.scp_max_iterations,
        1,
        MAX_SCP_ITERATIONS,
        &f("scp_max_iterations"),
    )?;
    Ok(())
}

pub(crate) fn fixed<const N: usize>(values: &[f64], field: &str) -> Result<[f64; N], FieldError> {
    <[f64; N]>::try_from(values)
        .map_err(|_| FieldError::new(field, format!("has {} entries, expected {N}", values.len())))
}

fn all<const N: usize>(
    values: &[f64],
    field: &str,
    ok: impl Fn(f64) -> bool,
    rule: &str,
) -> Result<[f64; N], FieldError> {
    let array = fixed::<N>(values, field)?;
    match array.iter().position(|v| !ok(*v)) {
        Some(i) => Err(FieldError::new(
            format!("{field}[{i}]"),
            format!("is {}, must be {rule}", array[i]),
        )),
        None => Ok(array),
    }
}

pub(crate) fn non_negative<const N: usize>(
    values: &[f64],
    field: &str,
) -> Result<[f64; N], FieldError> {
    all(
        values,
        field,
        |v| v.is_finite() && v >= 0.0,
        ">= 0 and finite",
    )
}

fn strictly_positive<const N: usize>(values: &[f64], field: &str) -> Result<[f64; N], FieldError> {
    all(
        values,
        field,
        |v| v.is_finite() && v > 0.0,
        "> 0 and finite",
    )
}

/// Exactly one offset per vessel of the fleet, sorted by id.
fn formation(raw: &DlmpcSection, fleet: &Fleet) -> Result<Vec<(u16, [f64; 2])>, FieldError> {
    let vessels = &fleet.vessels;
    let mut out: Vec<(u16, [f64; 2])> = Vec::with_capacity(raw.formation.len());
    for (i, entry) in raw.formation.iter().enumerate() {
        let path = format!("controller.formation[{i}]");
        if vessels
            .binary_search_by_key(&entry.vessel, |v| v.id)
            .is_err()
        {
            return Err(FieldError::new(
                format!("{path}.vessel"),
                format!("vessel {} is not in the fleet", entry.vessel),
            ));
        }
        if out.iter().any(|(id, _)| *id == entry.vessel) {
            return Err(FieldError::new(
                format!("{path}.vessel"),
                format!("vessel {} has two formation offsets", entry.vessel),
            ));
        }
        out.push((
            entry.vessel,
            fixed::<2>(&entry.offset, &format!("{path}.offset"))?,
        ));
    }
    if let Some(missing) = vessels
        .iter()
        .find(|v| out.iter().all(|(id, _)| *id != v.id))
    {
        return Err(FieldError::new(
            "controller.formation",
            format!("vessel {} has no formation offset", missing.id),
        ));
    }
    out.sort_by_key(|(id, _)| *id);
    Ok(out)
}
