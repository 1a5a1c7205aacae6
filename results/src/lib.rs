//! The results folder's schema (docs/RESULTS.md): what every `summary.json` starts with, the
//! plant log's columns named after the model's components, and how a CSV file writes numbers.
//! The coordinator writes the folder, `fleet` writes a summary when the coordinator could not,
//! and both start it here, so a reader finds one top level whoever wrote it.

use models::Quantity;
use scenario::Scenario;
use serde_json::{json, Value};

pub use kind::RESULTS_SCHEMA_VERSION as SCHEMA_VERSION;

/// The keys every `summary.json` starts with: `schema_version`, `scenario`, `seed`, `model`
/// (its kind and its components' names and units, the columns of `trajectories.csv`) and
/// `controller` (its kind; the coordinator adds the kind's `metrics`).
fn summary_head(scenario: &Scenario) -> Value {
    let shape = &scenario.model.shape;
    json!({
        "schema_version": SCHEMA_VERSION,
        "scenario": scenario.name,
        "seed": scenario.seed,
        "model": {
            "kind": scenario.model.kind_name(),
            "states": quantities(&shape.states),
            "inputs": quantities(&shape.inputs),
            "disturbances": quantities(&shape.disturbances()),
        },
        "controller": { "kind": scenario.controller.kind.name() },
    })
}

/// A whole `summary.json`: the head (`summary_head`) and then the keys of `rest` (an object).
pub fn summary(scenario: &Scenario, rest: Value) -> Value {
    let mut all = summary_head(scenario);
    if let (Some(head), Value::Object(rest)) = (all.as_object_mut(), rest) {
        head.extend(rest);
    }
    all
}

/// `[{"name": .., "unit": ..}]`; a unit the model does not state is `null`.
fn quantities(quantities: &[Quantity]) -> Vec<Value> {
    quantities
        .iter()
        .map(|q| {
            let unit = (!q.unit.is_empty()).then(|| q.unit.to_string());
            json!({ "name": q.name, "unit": unit })
        })
        .collect()
}

/// `trajectories.csv`'s header: `tick,time_s,vessel` and the model's columns
/// ([`models::ModelShape::components`], distinct: validation checked their `columns`).
pub fn trajectory_header(scenario: &Scenario) -> Vec<String> {
    let components = scenario.model.shape.components();
    let names = components.into_iter().map(|q| q.name.into_owned());
    ["tick", "time_s", "vessel"]
        .into_iter()
        .map(String::from)
        .chain(names)
        .collect()
}

/// Writes `value` as one field in its shortest round-trip form, with an exponent where that is
/// shorter (`4.11e-23`, not 23 zeros; `NaN`, `inf` and `-inf` as such): what the `csv` crate's
/// own `serialize` writes, for a writer that writes field by field.
pub fn write_number<W: std::io::Write>(writer: &mut csv::Writer<W>, value: f64) -> csv::Result<()> {
    writer.write_field(ryu::Buffer::new().format(value))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn written(values: &[f64]) -> String {
        let mut writer = csv::Writer::from_writer(Vec::new());
        for &value in values {
            write_number(&mut writer, value).expect("written");
        }
        writer.write_record(None::<&[u8]>).expect("ended");
        String::from_utf8(writer.into_inner().expect("flushed")).expect("utf-8")
    }

    #[test]
    fn numbers_are_short_and_read_back_exactly() {
        let values = [
            4.11e-23,
            0.1 + 0.2,
            1.0,
            -2.5e300,
            0.0,
            f64::NAN,
            f64::INFINITY,
        ];
        let line = written(&values);
        assert_eq!(
            line,
            "4.11e-23,0.30000000000000004,1.0,-2.5e300,0.0,NaN,inf\n"
        );
        for (text, value) in line.trim_end().split(',').zip(values) {
            let read: f64 = text.parse().expect("a number");
            assert!(read == value || (read.is_nan() && value.is_nan()), "{text}");
        }
    }
}
