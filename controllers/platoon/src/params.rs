//! The `[controller]` section of both platoon kinds (`tube_platoon`, `nominal_platoon`) and its
//! checks: the cost (6.10), the reference (6.26), the SCP settings, and for the robust variant
//! the ancillary law and tube of each vessel (Table 6.4, Section 6.5).

use kind::section::{in_range, positive};
use kind::{FieldError, Fleet};
use serde::{Deserialize, Serialize};

use crate::surge::SurgeKind;

/// Largest prediction horizon `N` a file may give.
pub const MAX_HORIZON: usize = 500;
/// Most SCP iterations a step may take (a bigger number is a typo, not a wish).
pub const MAX_SCP_ITERATIONS: u32 = 100;
/// Most points of a nominal plan handed to the plant per interval.
pub const MAX_PLAN_POINTS: u32 = msgs::agent_to_plant::MAX_PLAN_POINTS as u32;

/// Where the nominal state starts at each sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NominalStart {
    /// Tube MPC: `z_bar(t_k) = z_bar*(t_k | t_{k-1})`, the nominal system evolves on its own.
    #[default]
    Propagated,
    /// `z_bar(t_k) = z(t_k)`: the nominal plan restarts from the measurement.
    Measured,
}

/// Cost weights of (6.10): diagonal `2 x 2` weights as `[position, velocity]`, all >= 0, and
/// `R_i`, `R_{i,i-1}` > 0 (thesis, after (6.10)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatoonWeights {
    pub q: [f64; 2],
    pub q_pred: [f64; 2],
    pub p: [f64; 2],
    pub p_pred: [f64; 2],
    pub h: [f64; 2],
    pub f: [f64; 2],
    pub r: f64,
    pub r_pred: f64,
}

/// `[controller.ancillary]`: one entry per vessel, in id order (Table 6.4 and Section 6.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AncillaryTable {
    /// `k_p > 0` of (6.13).
    pub k_p: Vec<f64>,
    /// `k_d > 0` of (6.13).
    pub k_d: Vec<f64>,
    /// The tightened nominal input bound, N, in `(0, input_bound.inf_norm]` (note 10).
    pub nominal_input_bound: Vec<f64>,
    /// `e^x_max >= 0`: the tube half-width in position assumed by `d_hat_safe`, m.
    pub tube_position_bound: Vec<f64>,
}

/// One vessel's ancillary law and tube.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AncillaryGains {
    pub k_p: f64,
    pub k_d: f64,
    pub nominal_input_bound: f64,
    pub tube_position_bound: f64,
}

impl AncillaryTable {
    /// The entry of the vessel at `index` of the fleet's id order.
    pub fn get(&self, index: usize) -> Option<AncillaryGains> {
        Some(AncillaryGains {
            k_p: *self.k_p.get(index)?,
            k_d: *self.k_d.get(index)?,
            nominal_input_bound: *self.nominal_input_bound.get(index)?,
            tube_position_bound: *self.tube_position_bound.get(index)?,
        })
    }
}

/// `[controller] kind = "tube_platoon"` (with `[controller.ancillary]`) or `"nominal_platoon"`
/// (without): problem (6.11) of thesis Chapter 6.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatoonSection {
    /// `N`, in `2..=500`.
    pub horizon: usize,
    /// `d_x > 0`, m: the desired spacing.
    pub spacing_m: f64,
    /// `d_safe > 0`, m.
    pub safe_distance_m: f64,
    /// `epsilon_i > 0` of the terminal set, `< assumed_bound` (Theorem 6.1, note 11).
    pub terminal_level: f64,
    /// `delta_check > 0`: the bound on the assumed-trajectory deviation.
    pub assumed_bound: f64,
    /// `mu_0(t)` as `[time_s, speed]` breakpoints, the first at 0, times increasing.
    pub reference_speed: Vec<[f64; 2]>,
    /// `K_t >= 0` of the terminal law `kappa(z, t) = u_ff(t) - K_t z` (candidate (6.16)).
    pub terminal_gain: [f64; 2],
    /// In `1..=100`.
    pub scp_max_iterations: u32,
    /// `> 0`, N: the SCP stops when no input moves by more.
    pub scp_tolerance: f64,
    /// Points of the nominal trajectory handed to the plant per interval, in `2..=1000`.
    pub plan_points: u32,
    /// `"propagated"` (default, tube MPC) or `"measured"`.
    #[serde(default)]
    pub nominal_start: NominalStart,
    pub weights: PlatoonWeights,
    /// The robust variant's ancillary law and tube, one entry per vessel.
    pub ancillary: Option<AncillaryTable>,
}

impl PlatoonSection {
    /// The tube half-width of the vessel at `index` (0 without a tube).
    pub fn tube_position_bound(&self, index: usize) -> f64 {
        self.ancillary
            .as_ref()
            .and_then(|a| a.get(index))
            .map_or(0.0, |g| g.tube_position_bound)
    }
}

/// Checks the section against the fleet. `robust`: `kind = "tube_platoon"` (needs
/// `[controller.ancillary]`), else `"nominal_platoon"` (must not have one).
pub fn validate(section: &PlatoonSection, fleet: &Fleet, robust: bool) -> Result<(), FieldError> {
    let kind = if robust {
        "tube_platoon"
    } else {
        "nominal_platoon"
    };
    fleet.require_model(kind, &[<SurgeKind as kind::ModelKind>::NAME])?;
    let field = |name: &str| format!("controller.{name}");
    in_range(section.horizon, 2, MAX_HORIZON, &field("horizon"))?;
    positive(section.spacing_m, &field("spacing_m"))?;
    positive(section.safe_distance_m, &field("safe_distance_m"))?;
    let terminal_level = positive(section.terminal_level, &field("terminal_level"))?;
    let assumed_bound = positive(section.assumed_bound, &field("assumed_bound"))?;
    if terminal_level >= assumed_bound {
        // Theorem 6.1 (note 11): epsilon_i < delta_check.
        let reason = format!("{terminal_level} must be < assumed_bound = {assumed_bound}");
        return Err(FieldError::new(field("terminal_level"), reason));
    }
    positive(section.scp_tolerance, &field("scp_tolerance"))?;
    let iterations = section.scp_max_iterations;
    in_range(
        iterations,
        1,
        MAX_SCP_ITERATIONS,
        &field("scp_max_iterations"),
    )?;
    in_range(
        section.plan_points,
        2,
        MAX_PLAN_POINTS,
        &field("plan_points"),
    )?;
    non_negative_pair(section.terminal_gain, &field("terminal_gain"))?;
    check_weights(&section.weights)?;
    check_reference(&section.reference_speed)?;
    match (robust, &section.ancillary) {
        (true, Some(table)) => check_ancillary(table, fleet)?,
        (true, None) => {
            return Err(FieldError::new(
                field("ancillary"),
                "missing table: kind = \"tube_platoon\" needs the ancillary law and tube",
            ))
        }
        (false, Some(_)) => {
            return Err(FieldError::new(
                field("ancillary"),
                "kind = \"nominal_platoon\" is the baseline without an ancillary law",
            ))
        }
        (false, None) => {}
    }
    check_safety_margin(section, fleet.vessels.len())?;
    check_chain(fleet)
}

fn non_negative_pair(values: [f64; 2], field: &str) -> Result<(), FieldError> {
    if values.iter().all(|v| v.is_finite() && *v >= 0.0) {
        Ok(())
    } else {
        Err(FieldError::new(field, "entries must be >= 0"))
    }
}

fn check_weights(w: &PlatoonWeights) -> Result<(), FieldError> {
    let f = |name: &str| format!("controller.weights.{name}");
    for (pair, name) in [
        (w.q, "q"),
        (w.q_pred, "q_pred"),
        (w.p, "p"),
        (w.p_pred, "p_pred"),
        (w.h, "h"),
        (w.f, "f"),
    ] {
        non_negative_pair(pair, &f(name))?;
    }
    positive(w.r, &f("r"))?;
    positive(w.r_pred, &f("r_pred")).map(|_| ())
}

fn check_reference(points: &[[f64; 2]]) -> Result<(), FieldError> {
    let field = "controller.reference_speed";
    let Some(first) = points.first() else {
        return Err(FieldError::new(field, "needs at least one breakpoint"));
    };
    if first[0] != 0.0 {
        return Err(FieldError::new(
            field,
            "the first breakpoint must be at time 0",
        ));
    }
    for (i, pair) in points.windows(2).enumerate() {
        if pair[1][0] <= pair[0][0] {
            let reason = format!("entry {}: times must increase strictly", i + 1);
            return Err(FieldError::new(field, reason));
        }
    }
    Ok(())
}

fn check_ancillary(table: &AncillaryTable, fleet: &Fleet) -> Result<(), FieldError> {
    let vessels = fleet.vessels.len();
    let f = |name: &str| format!("controller.ancillary.{name}");
    let columns = [
        (&table.k_p, "k_p"),
        (&table.k_d, "k_d"),
        (&table.nominal_input_bound, "nominal_input_bound"),
        (&table.tube_position_bound, "tube_position_bound"),
    ];
    for (values, name) in columns {
        if values.len() != vessels {
            let reason = format!(
                "has {} entries, expected {vessels} (one per vessel)",
                values.len()
            );
            return Err(FieldError::new(f(name), reason));
        }
    }
    for i in 0..vessels {
        let at = |name: &str| format!("{}[{i}]", f(name));
        let bound = positive(table.nominal_input_bound[i], &at("nominal_input_bound"))?;
        if bound > fleet.input_bound_inf {
            let reason = format!(
                "{bound} exceeds input_bound.inf_norm = {}",
                fleet.input_bound_inf
            );
            return Err(FieldError::new(at("nominal_input_bound"), reason));
        }
        let tube = table.tube_position_bound[i];
        if !(tube.is_finite() && tube >= 0.0) {
            return Err(FieldError::new(at("tube_position_bound"), "must be >= 0"));
        }
        positive(table.k_p[i], &at("k_p"))?;
        positive(table.k_d[i], &at("k_d"))?;
    }
    Ok(())
}

/// Theorem 6.1: `epsilon_i + epsilon_{i-1} < d_x - d_hat_safe` for every follower, with
/// `d_hat_safe = d_safe + e^x_max,i + e^x_max,i-1 + delta_check`.
fn check_safety_margin(section: &PlatoonSection, vessels: usize) -> Result<(), FieldError> {
    let tubes: Vec<f64> = match &section.ancillary {
        Some(_) => (0..vessels)
            .map(|i| section.tube_position_bound(i))
            .collect(),
        None => vec![0.0; 2],
    };
    for (i, pair) in tubes.windows(2).enumerate() {
        let d_hat = section.safe_distance_m + pair[0] + pair[1] + section.assumed_bound;
        let room = section.spacing_m - d_hat;
        if 2.0 * section.terminal_level >= room {
            let reason = format!(
                "vessel {}: 2 terminal_level = {} must be < spacing_m - d_hat_safe = {room} \
                 (Theorem 6.1)",
                i + 1,
                2.0 * section.terminal_level
            );
            return Err(FieldError::new("controller.terminal_level", reason));
        }
    }
    Ok(())
}

/// The predecessor-leader chain in id order: the first vessel leads and listens to none, each
/// other one lists exactly its predecessor (the reference is known to all).
fn check_chain(fleet: &Fleet) -> Result<(), FieldError> {
    for (k, vessel) in fleet.vessels.iter().enumerate() {
        let expected: Vec<u16> = k
            .checked_sub(1)
            .map(|p| fleet.vessels[p].id)
            .into_iter()
            .collect();
        let listed: Vec<u16> = vessel.neighbours.iter().map(|(j, _)| *j).collect();
        if listed != expected {
            let reason = format!(
                "is {listed:?}, the predecessor-leader platoon needs {expected:?} \
                 (the vessel before it in id order)"
            );
            return Err(FieldError::new(vessel.field("neighbours"), reason));
        }
    }
    Ok(())
}
