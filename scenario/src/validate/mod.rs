//! From the merged TOML table to a validated [`Scenario`].
//!
//! Checks run in document order (timing, model, input bound, fleet, links,
//! controller, graph) and stop at the first failure, so every error names one
//! precise field.

mod clock;
mod controller;
mod fleet;
mod links;
mod matrix;
mod platoon;

#[cfg(test)]
mod tests;

use toml::Table;

use crate::error::FieldError;
use crate::limits::{
    DEFAULT_SUBSTEPS, MAX_DURATION_TICKS, MAX_INPUT_BOUND, MAX_NAME_LEN, MAX_SAMPLING_PERIOD_S,
    MAX_SUBSTEPS, MIN_SAMPLING_PERIOD_S, MIN_SUBSTEPS,
};
use crate::raw::{decode, reject_non_finite, RawModel, RawScenario};
use crate::types::{ControllerSpec, ModelSpec, Scenario};

/// Validates a merged document. `resolved_toml` is its serialised form,
/// stored verbatim in the result.
pub(crate) fn build(
    table: Table,
    resolved_toml: String,
    kinds: &kind::Registry,
) -> Result<Scenario, FieldError> {
    reject_non_finite(&table)?;
    let raw: RawScenario = decode(toml::Value::Table(table), "")?;
    let sampling_period_s = positive(raw.sampling_period_s, "sampling_period_s")?;
    let period_range = (MIN_SAMPLING_PERIOD_S, MAX_SAMPLING_PERIOD_S);
    real_in_range(sampling_period_s, period_range, "s", "sampling_period_s")?;
    check_name(&raw.name)?;
    check_duration(raw.duration_ticks)?;
    let clock = clock::build(&raw.clock, &raw.vessel, sampling_period_s)?;
    let model = model(raw.model, kinds, sampling_period_s)?;
    let (state_dim, input_dim) = model.dims();
    let input_bound_inf = positive(raw.input_bound.inf_norm, "input_bound.inf_norm")?;
    let bound_range = (f64::MIN_POSITIVE, MAX_INPUT_BOUND);
    real_in_range(input_bound_inf, bound_range, "", "input_bound.inf_norm")?;
    let fleet = fleet::build(raw.vessel, state_dim, fleet::disturbance_dim(&model, kinds))?;
    let links = links::build(raw.communication, &fleet)?;
    let fleet_view = crate::types::fleet_view(
        &model,
        (sampling_period_s, raw.duration_ticks, input_bound_inf),
        &fleet.vessels,
        &links,
    );
    let controller = controller::build(
        raw.controller,
        controller::Fleet {
            vessels: &fleet.vessels,
            input_bound: input_bound_inf,
            view: &fleet_view,
            kinds,
        },
    )?;
    controller::check_model(&controller, &model)?;
    if let ControllerSpec::TubePlatoon(_) = &controller {
        platoon::check_fleet(&model, &fleet.vessels, |id| fleet.path(id))?;
    } else if let ModelSpec::Surge { .. } = &model {
        return Err(FieldError::new(
            "model.kind",
            "the surge model is only for the platoon controllers (tube_platoon, nominal_platoon)",
        ));
    }
    if controller.requires_connected_undirected_graph() {
        links::check_undirected(&fleet)?;
        links::check_connected(&fleet)?;
    }
    let faults = crate::faults::build(
        raw.fault,
        &fleet.vessels,
        (sampling_period_s, raw.duration_ticks),
    )?;
    Ok(Scenario {
        name: raw.name,
        description: raw.description,
        seed: raw.seed,
        sampling_period_s,
        duration_ticks: raw.duration_ticks,
        clock,
        model,
        state_dim,
        input_dim,
        input_bound_inf,
        vessels: fleet.vessels,
        links,
        controller,
        faults,
        resolved_toml,
    })
}

pub(crate) use kind::section::{in_range, positive, real_in_range};

/// A name starts with an ASCII letter or digit and holds only those, `-`, `_` and `.`: it
/// becomes the run id (which `fleet` commands take as an argument) and the results folder.
fn check_name(name: &str) -> Result<(), FieldError> {
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    let starts_well = name.starts_with(|c: char| c.is_ascii_alphanumeric());
    if starts_well && name.len() <= MAX_NAME_LEN && name.chars().all(allowed) {
        return Ok(());
    }
    Err(FieldError::new(
        "name",
        format!(
            "is {name:?}: a name is 1 to {MAX_NAME_LEN} ASCII letters, digits, `-`, `_` or `.`, \
             starting with a letter or digit"
        ),
    ))
}

fn check_duration(ticks: u64) -> Result<(), FieldError> {
    in_range(ticks, 1, MAX_DURATION_TICKS, "duration_ticks").map(|_| ())
}

/// The `[model]` section: a registry model kind's, or a built-in model's.
fn model(
    value: toml::Value,
    kinds: &kind::Registry,
    sampling_period_s: f64,
) -> Result<ModelSpec, FieldError> {
    let model = match RawModel::decode(value, "model", kinds)? {
        RawModel::Plugin(plugin, body) => {
            let (params, shape) = plugin.section(body, sampling_period_s)?;
            ModelSpec::Plugin {
                model: kind::Plugged {
                    kind: plugin,
                    params,
                },
                shape,
            }
        }
        RawModel::Surge(raw) => {
            let substeps = raw.substeps.unwrap_or(DEFAULT_SUBSTEPS);
            let substeps = in_range(substeps, MIN_SUBSTEPS, MAX_SUBSTEPS, "model.substeps")?;
            ModelSpec::Surge { substeps }
        }
    };
    Ok(model)
}
