//! Validation of the Chapter 5 tables: the AUV model and the DLMPC controller.

use crate::error::FieldError;
use crate::limits::{MAX_HORIZON, MAX_SUBSTEPS, MIN_SUBSTEPS};
use crate::raw_ch5::{RawAuv, RawDlmpc, RawDlmpcMode};
use crate::types::Vessel;
use crate::types_ch5::{AuvModelSpec, DlmpcModeSpec, DlmpcSpec, SineReferenceSpec};
use crate::validate::{in_range, positive};

/// Largest number of SCP iterations per step (each is a QP solve).
const MAX_SCP_ITERATIONS: u32 = 100;

fn fixed<const N: usize>(values: &[f64], field: &str) -> Result<[f64; N], FieldError> {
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

fn non_negative<const N: usize>(values: &[f64], field: &str) -> Result<[f64; N], FieldError> {
    all(values, field, |v| v >= 0.0, ">= 0")
}

fn strictly_positive<const N: usize>(values: &[f64], field: &str) -> Result<[f64; N], FieldError> {
    all(values, field, |v| v > 0.0, "> 0")
}

pub(crate) fn auv_model(
    raw: &RawAuv,
    default_substeps: u32,
) -> Result<(AuvModelSpec, u32), FieldError> {
    let mass = positive(raw.mass, "model.mass")?;
    let inertia_z = positive(raw.inertia_z, "model.inertia_z")?;
    let added_mass = fixed::<3>(&raw.added_mass, "model.added_mass")?;
    let rigid = [mass, mass, inertia_z];
    if let Some(i) = (0..3).find(|&i| rigid[i] - added_mass[i] <= 0.0) {
        return Err(FieldError::new(
            format!("model.added_mass[{i}]"),
            "makes the inertia M (rigid body minus added mass) non-positive",
        ));
    }
    let linear_damping = non_negative::<3>(&raw.linear_damping, "model.linear_damping")?;
    let quadratic_damping = non_negative::<3>(&raw.quadratic_damping, "model.quadratic_damping")?;
    let substeps = in_range(
        raw.substeps.unwrap_or(default_substeps),
        MIN_SUBSTEPS,
        MAX_SUBSTEPS,
        "model.substeps",
    )?;
    Ok((
        AuvModelSpec {
            mass,
            inertia_z,
            added_mass,
            linear_damping,
            quadratic_damping,
        },
        substeps,
    ))
}

pub(crate) fn dlmpc(raw: RawDlmpc, vessels: &[Vessel]) -> Result<DlmpcSpec, FieldError> {
    let f = |name: &str| format!("controller.{name}");
    let horizon = in_range(raw.horizon, 1, MAX_HORIZON, &f("horizon"))?;
    let reference = SineReferenceSpec {
        speed: positive(raw.reference.speed, &f("reference.speed"))?,
        amplitude: raw.reference.amplitude,
        omega: raw.reference.omega,
        phase: raw.reference.phase,
    };
    let observer_gains = strictly_positive::<3>(&raw.observer_gains, &f("observer_gains"))?;
    if observer_gains[0] * observer_gains[1] <= observer_gains[2] {
        return Err(FieldError::new(
            f("observer_gains"),
            "must satisfy k1 k2 > k3 (Hurwitz ESO error dynamics (5.16))",
        ));
    }
    Ok(DlmpcSpec {
        mode: match raw.mode {
            RawDlmpcMode::Mpc => DlmpcModeSpec::Mpc,
            RawDlmpcMode::Auxiliary => DlmpcModeSpec::Auxiliary,
        },
        use_observer: raw.use_observer,
        collision_avoidance: raw.collision_avoidance,
        horizon,
        model_substeps: in_range(
            raw.model_substeps,
            MIN_SUBSTEPS,
            MAX_SUBSTEPS,
            &f("model_substeps"),
        )?,
        reference,
        formation: formation(&raw, vessels)?,
        weight_formation: non_negative::<6>(&raw.weight_formation, &f("weight_formation"))?,
        weight_tracking: non_negative::<6>(&raw.weight_tracking, &f("weight_tracking"))?,
        weight_input: strictly_positive::<3>(&raw.weight_input, &f("weight_input"))?,
        collision_gamma: all::<1>(
            &[raw.collision_gamma],
            &f("collision_gamma"),
            |v| v >= 0.0,
            ">= 0",
        )?[0],
        collision_smoothness: positive(raw.collision_smoothness, &f("collision_smoothness"))?,
        safety_radius: positive(raw.safety_radius, &f("safety_radius"))?,
        gain_kp: strictly_positive::<3>(&raw.gain_kp, &f("gain_kp"))?,
        gain_kd: strictly_positive::<3>(&raw.gain_kd, &f("gain_kd"))?,
        gain_lambda: strictly_positive::<3>(&raw.gain_lambda, &f("gain_lambda"))?,
        observer_gains,
        observer_substeps: in_range(
            raw.observer_substeps,
            1,
            MAX_SUBSTEPS,
            &f("observer_substeps"),
        )?,
        scp_max_iterations: in_range(
            raw.scp_max_iterations,
            1,
            MAX_SCP_ITERATIONS,
            &f("scp_max_iterations"),
        )?,
    })
}

/// Exactly one offset per vessel of the fleet, sorted by id.
fn formation(raw: &RawDlmpc, vessels: &[Vessel]) -> Result<Vec<(u16, [f64; 2])>, FieldError> {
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
