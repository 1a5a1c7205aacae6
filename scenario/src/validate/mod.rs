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
mod step_budget;

#[cfg(test)]
mod tests;

use toml::Table;

use crate::error::FieldError;
use crate::limits::{
    MAX_AGENTS_PER_PROCESS, MAX_DURATION_TICKS, MAX_INPUT_BOUND, MAX_NAME_LEN,
    MAX_SAMPLING_PERIOD_S, MIN_SAMPLING_PERIOD_S,
};
use crate::raw::{decode, model_kind, reject_non_finite, RawScenario};
use crate::types::{ModelSpec, Scenario};

/// Validates a merged document. `resolved_toml` is its serialised form,
/// stored verbatim in the result.
pub(crate) fn build(
    table: Table,
    resolved_toml: String,
    kinds: &kind::Registry,
) -> Result<Scenario, FieldError> {
    reject_non_finite(&table)?;
    // Counted before the strict decoding, which would first trip over a vessel id beyond u16.
    if let Some(toml::Value::Array(vessels)) = table.get("vessel") {
        fleet::check_count(vessels.len())?;
    }
    let mut table = table;
    let vessel_tables = take_vessel_tables(&mut table, kinds);
    let raw: RawScenario = decode(toml::Value::Table(table), "")?;
    let sampling_period_s = positive(raw.sampling_period_s, "sampling_period_s")?;
    let period_range = (MIN_SAMPLING_PERIOD_S, MAX_SAMPLING_PERIOD_S);
    real_in_range(sampling_period_s, period_range, "s", "sampling_period_s")?;
    check_name(&raw.name)?;
    check_duration(raw.duration_ticks)?;
    let clock = clock::build(&raw.clock, &raw.vessel, sampling_period_s)?;
    fleet::check_count(raw.vessel.len())?;
    let (model, model_vessels) = model(raw.model, vessel_tables, kinds, sampling_period_s)?;
    let (state_dim, input_dim) = model.dims();
    let input_bound_inf = positive(raw.input_bound.inf_norm, "input_bound.inf_norm")?;
    let bound_range = (f64::MIN_POSITIVE, MAX_INPUT_BOUND);
    real_in_range(input_bound_inf, bound_range, "", "input_bound.inf_norm")?;
    let dims = (state_dim, fleet::disturbance_dim(&model, kinds));
    // Each vessel's own budget, checked with the fleet's at the controller's turn.
    let vessel_budgets = step_budget::of_vessels(&raw.vessel);
    let fleet = fleet::build(raw.vessel, model_vessels, dims)?;
    let links = links::build(raw.communication, &fleet)?;
    let fleet_view = crate::types::fleet_view(
        &model,
        (sampling_period_s, raw.duration_ticks, input_bound_inf),
        &fleet.vessels,
        &links,
    );
    let mut controller_table = raw.controller;
    let step_budget = step_budget::build(&mut controller_table, &vessel_budgets)?;
    let controller = controller::build(controller_table, &fleet_view, kinds)?;
    if controller.requires_connected_undirected_graph() {
        links::check_undirected(&fleet, controller.kind_name())?;
        links::check_connected(&fleet)?;
    }
    let faults = crate::faults::build(
        raw.fault,
        &fleet.vessels,
        (sampling_period_s, raw.duration_ticks),
    )?;
    let agents_per_process = agents_per_process(raw.processes.agents_per_process)?;
    Ok(Scenario {
        agents_per_process,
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
        step_budget,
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

/// `processes.agents_per_process`: 1 (a process per agent) unless set.
fn agents_per_process(value: Option<i64>) -> Result<usize, FieldError> {
    let Some(value) = value else { return Ok(1) };
    let max = MAX_AGENTS_PER_PROCESS as i64;
    in_range(value, 1, max, "processes.agents_per_process").map(|k| k as usize)
}

fn check_duration(ticks: u64) -> Result<(), FieldError> {
    in_range(ticks, 1, MAX_DURATION_TICKS, "duration_ticks").map(|_| ())
}

/// Each vessel's own table of the model's parameters, by file index, taken out of its
/// `[[vessel]]` table before that is decoded (its key is the model kind's, not the format's):
/// empty when the model has no such key or is not a registry kind (its error comes later).
fn take_vessel_tables(table: &mut Table, kinds: &kind::Registry) -> Vec<Option<toml::Value>> {
    let model = table
        .get("model")
        .and_then(|m| m.get("kind"))
        .and_then(toml::Value::as_str)
        .and_then(|name| kinds.model(name));
    let Some(key) = model.and_then(|m| m.vessel_key()) else {
        return Vec::new();
    };
    let Some(toml::Value::Array(vessels)) = table.get_mut("vessel") else {
        return Vec::new();
    };
    vessels
        .iter_mut()
        .map(|v| v.as_table_mut().and_then(|t| t.remove(key)))
        .collect()
}

/// The `[model]` section and every vessel's own part of it (the model kind's bytes, by file
/// index; empty when the kind has no vessel tables). Every vessel's model must have one shape.
fn model(
    value: toml::Value,
    vessel_tables: Vec<Option<toml::Value>>,
    kinds: &kind::Registry,
    sampling_period_s: f64,
) -> Result<(ModelSpec, Vec<Vec<u8>>), FieldError> {
    let (plugin, body) = model_kind(value, kinds)?;
    let params = plugin.section(body)?;
    let Some(key) = plugin.vessel_key() else {
        let (_, shape) = plugin.vessel(&params, None, "model", sampling_period_s)?;
        let model = kind::Plugged {
            kind: plugin,
            params,
        };
        return Ok((ModelSpec { model, shape }, Vec::new()));
    };
    let mut shape = None;
    let mut bytes = Vec::with_capacity(vessel_tables.len());
    for (i, table) in vessel_tables.into_iter().enumerate() {
        let path = format!("vessel[{i}].{key}");
        let (vessel, vessel_shape) = plugin.vessel(&params, table, &path, sampling_period_s)?;
        if shape.as_ref().is_some_and(|s| *s != vessel_shape) {
            let reason = "gives a model of another shape than vessel[0]'s";
            return Err(FieldError::new(path, reason));
        }
        shape = Some(vessel_shape);
        bytes.push(vessel);
    }
    let shape = shape.ok_or_else(|| FieldError::new("vessel", "the fleet is empty"))?;
    let model = kind::Plugged {
        kind: plugin,
        params,
    };
    Ok((ModelSpec { model, shape }, bytes))
}
