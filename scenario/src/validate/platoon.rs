//! Chapter 6: surge model, per-vessel surge parameters, the platoon controller, and the
//! predecessor-leader chain it needs.

use crate::error::FieldError;
use crate::limits::MAX_HORIZON;
use crate::platoon::{
    AncillarySpec, NominalStartSpec, PlatoonWeightsSpec, SurgeSpec, TubePlatoonSpec,
};
use crate::raw_platoon::{RawAncillary, RawPlatoon, RawPlatoonWeights, RawSurge};
use crate::types::{ModelSpec, Vessel};
use crate::validate::positive;

/// Most SCP iterations a step may take (a bigger number is a typo, not a wish).
const MAX_SCP_ITERATIONS: u32 = 100;
/// Most points of a nominal plan handed to the plant per interval.
const MAX_PLAN_POINTS: u32 = 1_000;

pub(crate) fn surge(raw: &RawSurge, path: &str) -> Result<SurgeSpec, FieldError> {
    let mass = positive(raw.mass, &format!("{path}.mass"))?;
    let mass_x = mass - raw.added_mass;
    if !(mass_x.is_finite() && mass_x > 0.0) {
        let reason = format!("mass - added_mass = {mass_x}, must be > 0");
        return Err(FieldError::new(format!("{path}.added_mass"), reason));
    }
    for (value, name) in [
        (raw.linear_drag, "linear_drag"),
        (raw.quadratic_drag, "quadratic_drag"),
    ] {
        if value > 0.0 {
            let reason = format!("is {value}, a drag coefficient must be <= 0 (thesis sign)");
            return Err(FieldError::new(format!("{path}.{name}"), reason));
        }
    }
    Ok(SurgeSpec {
        mass_x,
        linear_drag: raw.linear_drag,
        quadratic_drag: raw.quadratic_drag,
    })
}

/// The platoon controller. `robust`: `kind = "tube_platoon"` (needs `[controller.ancillary]`),
/// else `"nominal_platoon"` (must not have one).
pub(crate) fn controller(
    raw: RawPlatoon,
    robust: bool,
    vessels: usize,
    input_bound: f64,
) -> Result<TubePlatoonSpec, FieldError> {
    let field = |name: &str| format!("controller.{name}");
    if !(2..=MAX_HORIZON).contains(&raw.horizon) {
        let reason = format!("is {}, must be in 2..={MAX_HORIZON}", raw.horizon);
        return Err(FieldError::new(field("horizon"), reason));
    }
    let spacing_m = positive(raw.spacing_m, &field("spacing_m"))?;
    let safe_distance_m = positive(raw.safe_distance_m, &field("safe_distance_m"))?;
    let terminal_level = positive(raw.terminal_level, &field("terminal_level"))?;
    let assumed_bound = positive(raw.assumed_bound, &field("assumed_bound"))?;
    if terminal_level >= assumed_bound {
        // Theorem 6.1 (note 11): epsilon_i < delta_check.
        let reason = format!("{terminal_level} must be < assumed_bound = {assumed_bound}");
        return Err(FieldError::new(field("terminal_level"), reason));
    }
    let scp_tolerance = positive(raw.scp_tolerance, &field("scp_tolerance"))?;
    in_range(
        raw.scp_max_iterations,
        1,
        MAX_SCP_ITERATIONS,
        &field("scp_max_iterations"),
    )?;
    in_range(raw.plan_points, 2, MAX_PLAN_POINTS, &field("plan_points"))?;
    let ancillary = match (robust, raw.ancillary) {
        (true, Some(a)) => Some(ancillary(&a, vessels, input_bound)?),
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
        (false, None) => None,
    };
    let spec = TubePlatoonSpec {
        horizon: raw.horizon,
        spacing_m,
        safe_distance_m,
        terminal_level,
        assumed_bound,
        reference_speed: reference(&raw.reference_speed)?,
        terminal_gain: pair(&raw.terminal_gain, &field("terminal_gain"))?,
        scp_max_iterations: raw.scp_max_iterations,
        scp_tolerance,
        plan_points: raw.plan_points,
        nominal_start: nominal_start(raw.nominal_start.as_deref())?,
        weights: weights(&raw.weights)?,
        ancillary,
    };
    check_safety_margin(&spec)?;
    Ok(spec)
}

fn in_range(x: u32, lo: u32, hi: u32, field: &str) -> Result<(), FieldError> {
    if (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("is {x}, must be in {lo}..={hi}"),
        ))
    }
}

fn pair(values: &[f64], field: &str) -> Result<[f64; 2], FieldError> {
    match values {
        [a, b] if *a >= 0.0 && *b >= 0.0 => Ok([*a, *b]),
        [_, _] => Err(FieldError::new(field, "entries must be >= 0")),
        _ => Err(FieldError::new(
            field,
            format!(
                "has {} entries, expected 2 ([position, velocity])",
                values.len()
            ),
        )),
    }
}

fn weights(raw: &RawPlatoonWeights) -> Result<PlatoonWeightsSpec, FieldError> {
    let f = |name: &str| format!("controller.weights.{name}");
    Ok(PlatoonWeightsSpec {
        q: pair(&raw.q, &f("q"))?,
        q_pred: pair(&raw.q_pred, &f("q_pred"))?,
        p: pair(&raw.p, &f("p"))?,
        p_pred: pair(&raw.p_pred, &f("p_pred"))?,
        h: pair(&raw.h, &f("h"))?,
        f: pair(&raw.f, &f("f"))?,
        // R_i > 0 and R_{i,i-1} > 0 (thesis, after (6.10)).
        r: positive(raw.r, &f("r"))?,
        r_pred: positive(raw.r_pred, &f("r_pred"))?,
    })
}

fn reference(points: &[Vec<f64>]) -> Result<Vec<(f64, f64)>, FieldError> {
    let field = "controller.reference_speed";
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for (i, point) in points.iter().enumerate() {
        let &[t, v] = point.as_slice() else {
            let reason = format!(
                "entry {i} has {} values, expected [time_s, speed]",
                point.len()
            );
            return Err(FieldError::new(field, reason));
        };
        if i == 0 && t != 0.0 {
            return Err(FieldError::new(
                field,
                "the first breakpoint must be at time 0",
            ));
        }
        if out.last().is_some_and(|&(previous, _)| t <= previous) {
            let reason = format!("entry {i}: times must increase strictly");
            return Err(FieldError::new(field, reason));
        }
        out.push((t, v));
    }
    if out.is_empty() {
        return Err(FieldError::new(field, "needs at least one breakpoint"));
    }
    Ok(out)
}

fn nominal_start(raw: Option<&str>) -> Result<NominalStartSpec, FieldError> {
    match raw {
        None | Some("propagated") => Ok(NominalStartSpec::Propagated),
        Some("measured") => Ok(NominalStartSpec::Measured),
        Some(other) => Err(FieldError::new(
            "controller.nominal_start",
            format!("unknown value `{other}`, expected `propagated` or `measured`"),
        )),
    }
}

fn ancillary(
    raw: &RawAncillary,
    vessels: usize,
    input_bound: f64,
) -> Result<Vec<AncillarySpec>, FieldError> {
    let f = |name: &str| format!("controller.ancillary.{name}");
    let columns = [
        (&raw.k_p, "k_p"),
        (&raw.k_d, "k_d"),
        (&raw.nominal_input_bound, "nominal_input_bound"),
        (&raw.tube_position_bound, "tube_position_bound"),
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
    (0..vessels)
        .map(|i| {
            let at = |name: &str| format!("{}[{i}]", f(name));
            let bound = positive(raw.nominal_input_bound[i], &at("nominal_input_bound"))?;
            if bound > input_bound {
                let reason = format!("{bound} exceeds input_bound.inf_norm = {input_bound}");
                return Err(FieldError::new(at("nominal_input_bound"), reason));
            }
            let tube = raw.tube_position_bound[i];
            if tube < 0.0 {
                return Err(FieldError::new(at("tube_position_bound"), "must be >= 0"));
            }
            Ok(AncillarySpec {
                k_p: positive(raw.k_p[i], &at("k_p"))?,
                k_d: positive(raw.k_d[i], &at("k_d"))?,
                nominal_input_bound: bound,
                tube_position_bound: tube,
            })
        })
        .collect()
}

/// Theorem 6.1: `epsilon_i + epsilon_{i-1} < d_x - d_hat_safe` for every follower, with
/// `d_hat_safe = d_safe + e^x_max,i + e^x_max,i-1 + delta_check`.
fn check_safety_margin(spec: &TubePlatoonSpec) -> Result<(), FieldError> {
    let tubes: Vec<f64> = match &spec.ancillary {
        Some(a) => a.iter().map(|g| g.tube_position_bound).collect(),
        None => vec![0.0; 2],
    };
    for (i, pair) in tubes.windows(2).enumerate() {
        let d_hat = spec.safe_distance_m + pair[0] + pair[1] + spec.assumed_bound;
        let room = spec.spacing_m - d_hat;
        if 2.0 * spec.terminal_level >= room {
            let reason = format!(
                "vessel {}: 2 terminal_level = {} must be < spacing_m - d_hat_safe = {room} \
                 (Theorem 6.1)",
                i + 1,
                2.0 * spec.terminal_level
            );
            return Err(FieldError::new("controller.terminal_level", reason));
        }
    }
    Ok(())
}

/// The fleet a platoon controller needs: the surge model, surge parameters on every vessel,
/// and the predecessor-leader chain in id order (the first vessel leads and listens to none,
/// each other one lists exactly its predecessor; the reference is known to all).
pub(crate) fn check_fleet(
    model: &ModelSpec,
    vessels: &[Vessel],
    path: impl Fn(u16) -> String,
) -> Result<(), FieldError> {
    if !matches!(model, ModelSpec::Surge { .. }) {
        return Err(FieldError::new(
            "model.kind",
            "a platoon controller needs kind = \"surge\"",
        ));
    }
    for (k, vessel) in vessels.iter().enumerate() {
        if vessel.surge.is_none() {
            return Err(FieldError::new(
                format!("{}.surge", path(vessel.id)),
                "missing table: the surge model needs each vessel's parameters",
            ));
        }
        let expected: Vec<u16> = k
            .checked_sub(1)
            .map(|p| vessels[p].id)
            .into_iter()
            .collect();
        let listed: Vec<u16> = vessel.neighbours.iter().map(|(j, _)| *j).collect();
        if listed != expected {
            let reason = format!(
                "is {listed:?}, the predecessor-leader platoon needs {expected:?} \
                 (the vessel before it in id order)"
            );
            return Err(FieldError::new(
                format!("{}.neighbours", path(vessel.id)),
                reason,
            ));
        }
    }
    Ok(())
}
