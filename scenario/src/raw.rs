//! The file format: serde structs mirroring the TOML layout exactly.
//!
//! These types are private on purpose: the file format can evolve (or keep
//! backwards-compatible aliases) without touching the typed [`crate::Scenario`]
//! API. Every struct denies unknown fields so typos are errors, not silently
//! ignored settings.
//!
//! Tables selected by `kind = "..."` are *not* serde internally-tagged enums:
//! those buffer their content, which defeats `deny_unknown_fields` inside
//! variants and loses the field path. Instead the table is kept as a
//! [`Value`], `kind` is split off, and the rest is decoded into the variant's
//! own struct with the path prefix re-attached.

use kind::{DynControllerKind, DynModelKind, Registry};
use serde::Deserialize;
use toml::{Table, Value};

use crate::error::{join_path, FieldError};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub seed: u64,
    pub sampling_period_s: f64,
    pub duration_ticks: u64,
    #[serde(default)]
    pub clock: RawClock,
    pub model: Value,
    pub input_bound: RawInputBound,
    #[serde(default)]
    pub communication: RawCommunication,
    #[serde(default)]
    pub vessel: Vec<RawVessel>,
    pub controller: Value,
    #[serde(default)]
    pub fault: Vec<crate::faults::RawFault>,
    #[serde(default)]
    pub processes: RawProcesses,
}

/// `[processes]`: how the fleet's agents are put in OS processes.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawProcesses {
    pub agents_per_process: Option<i64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawClock {
    #[serde(default)]
    pub mode: RawClockMode,
    pub tick_deadline_ms: Option<u64>,
    /// Real time: wall seconds per tick are `sampling_period_s / time_scale`.
    pub time_scale: Option<f64>,
    /// Every agent's own timer (see [`RawAgentClock`]), unless its `[vessel.clock]` says
    /// otherwise. Not `#[serde(flatten)]`: that defeats `deny_unknown_fields`.
    pub offset_ms: Option<f64>,
    pub drift_ppm: Option<f64>,
    pub jitter_ms: Option<f64>,
}

impl RawClock {
    /// The fleet-wide defaults of every agent's timer.
    pub fn agent(&self) -> RawAgentClock {
        RawAgentClock {
            offset_ms: self.offset_ms,
            drift_ppm: self.drift_ppm,
            jitter_ms: self.jitter_ms,
        }
    }
}

/// An agent's own timer in real time (docs/REALTIME.md); plant-time milliseconds.
#[derive(Debug, Default, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAgentClock {
    pub offset_ms: Option<f64>,
    pub drift_ppm: Option<f64>,
    pub jitter_ms: Option<f64>,
}

#[derive(Debug, Default, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawClockMode {
    #[default]
    Lockstep,
    Realtime,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawInputBound {
    pub inf_norm: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCommunication {
    /// Default delay of every link (tagged table, decoded with [`RawDelay`]).
    pub delay: Option<Value>,
    #[serde(default)]
    pub link: Vec<RawLink>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLink {
    pub from: u16,
    pub to: u16,
    pub delay: Value,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawVessel {
    pub id: u16,
    pub initial_state: Vec<f64>,
    #[serde(default)]
    pub neighbours: Vec<u16>,
    pub weights: Option<Vec<f64>>,
    pub disturbance: Option<Value>,
    /// Real time: this agent's own timer, field by field over `[clock]`'s.
    pub clock: Option<RawAgentClock>,
    /// This agent's compute budget per step, over `[controller] step_budget_ms`.
    pub step_budget_ms: Option<f64>,
}

// ---- tagged tables -------------------------------------------------------

#[derive(Debug)]
pub(crate) enum RawDisturbance {
    None,
    Sine(RawSine),
    Uniform(RawUniformDisturbance),
    /// A disturbance a registry model evaluates itself (`kind::ModelKind::own_disturbances`).
    Model(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNone {}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSine {
    pub amplitude: Vec<f64>,
    pub angular_frequency: Vec<f64>,
    /// Optional: zero phase is the common case.
    pub phase: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawUniformDisturbance {
    pub bound: Vec<f64>,
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum RawDelay {
    Fixed { ticks: u32 },
    Uniform { min_ticks: u32, max_ticks: u32 },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFixedDelay {
    ticks: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUniformDelay {
    min_ticks: u32,
    max_ticks: u32,
}

/// `[model]`: a model kind of the registry, with the rest of its section.
pub(crate) fn model_kind(
    value: Value,
    kinds: &Registry,
) -> Result<(&'static dyn DynModelKind, Value), FieldError> {
    let known: Vec<&str> = kinds.model_names().collect();
    let (kind, body) = split_kind(value, "model", &known)?;
    match kinds.model(&kind) {
        Some(plugin) => Ok((plugin, body)),
        None => Err(unknown_kind("model", &kind, &known)),
    }
}

/// `[controller]`: a controller kind of the registry, with the rest of its section.
pub(crate) fn controller_kind(
    value: Value,
    kinds: &Registry,
) -> Result<(&'static dyn DynControllerKind, Value), FieldError> {
    let known: Vec<&str> = kinds.controller_names().collect();
    let (kind, body) = split_kind(value, "controller", &known)?;
    match kinds.controller(&kind) {
        Some(plugin) => Ok((plugin, body)),
        None => Err(unknown_kind("controller", &kind, &known)),
    }
}

impl RawDisturbance {
    const KINDS: &'static [&'static str] = &["none", "sine", "uniform"];

    /// The generic kinds, or one that a registry model evaluates itself.
    pub fn decode(value: Value, path: &str, kinds: &Registry) -> Result<Self, FieldError> {
        let own = kinds
            .models
            .iter()
            .flat_map(|m| m.own_disturbances().iter().copied());
        let known = || -> Vec<&str> { Self::KINDS.iter().copied().chain(own.clone()).collect() };
        let (kind, body) = split_kind(value, path, &known())?;
        match kind.as_str() {
            "none" => decode::<RawNone>(body, path).map(|_| Self::None),
            "sine" => decode(body, path).map(Self::Sine),
            "uniform" => decode(body, path).map(Self::Uniform),
            other if kinds.disturbance_owner(other).is_some() => {
                decode::<RawNone>(body, path).map(|_| Self::Model(other.to_string()))
            }
            other => Err(unknown_kind(path, other, &known())),
        }
    }
}

impl RawDelay {
    const KINDS: &'static [&'static str] = &["fixed", "uniform"];

    pub fn decode(value: Value, path: &str) -> Result<Self, FieldError> {
        let (kind, body) = split_kind(value, path, Self::KINDS)?;
        match kind.as_str() {
            "fixed" => decode::<RawFixedDelay>(body, path).map(|d| Self::Fixed { ticks: d.ticks }),
            "uniform" => decode::<RawUniformDelay>(body, path).map(|d| Self::Uniform {
                min_ticks: d.min_ticks,
                max_ticks: d.max_ticks,
            }),
            other => Err(unknown_kind(path, other, Self::KINDS)),
        }
    }
}

/// The runtime's own key of `[controller]`, not the kind's: the compute budget per step.
pub(crate) const STEP_BUDGET_KEY: &str = "step_budget_ms";

/// Takes `step_budget_ms` out of the `[controller]` table before the kind decodes the rest (its
/// section denies unknown fields, and the budget is the runtime's, whatever the kind), as
/// `kind` is split off. An integer is taken as a number of milliseconds too.
pub(crate) fn split_step_budget(controller: &mut Value) -> Result<Option<f64>, FieldError> {
    let Some(table) = controller.as_table_mut() else {
        // Not a table: the kind's decoding says so.
        return Ok(None);
    };
    match table.remove(STEP_BUDGET_KEY) {
        None => Ok(None),
        Some(Value::Float(ms)) => Ok(Some(ms)),
        Some(Value::Integer(ms)) => Ok(Some(ms as f64)),
        Some(other) => Err(FieldError::new(
            join_path("controller", STEP_BUDGET_KEY),
            format!(
                "expected a number of milliseconds, found {}",
                other.type_str()
            ),
        )),
    }
}

// ---- decoding helpers ----------------------------------------------------

/// Separates the `kind` key from a tagged table so the remaining keys can be
/// checked by the variant struct's `deny_unknown_fields`.
fn split_kind(value: Value, path: &str, kinds: &[&str]) -> Result<(String, Value), FieldError> {
    let Value::Table(mut table) = value else {
        let reason = format!(
            "expected a table with `kind = \"...\"`, found {}",
            value.type_str()
        );
        return Err(FieldError::new(path, reason));
    };
    match table.remove("kind") {
        Some(Value::String(kind)) => Ok((kind, Value::Table(table))),
        Some(other) => {
            let reason = format!("expected a string, found {}", other.type_str());
            Err(FieldError::new(join_path(path, "kind"), reason))
        }
        None => {
            let reason = format!("missing field (one of {})", quoted(kinds));
            Err(FieldError::new(join_path(path, "kind"), reason))
        }
    }
}

fn unknown_kind(path: &str, kind: &str, kinds: &[&str]) -> FieldError {
    let reason = format!("unknown kind `{kind}`, expected one of {}", quoted(kinds));
    FieldError::new(join_path(path, "kind"), reason)
}

fn quoted(kinds: &[&str]) -> String {
    kinds
        .iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(crate) use kind::section::decode;

/// Rejects NaN and infinite floats anywhere in the document. TOML allows
/// `nan`/`inf` literals, but no parameter of a scenario is meaningful as one,
/// and a NaN would silently poison every comparison in the validation below.
pub(crate) fn reject_non_finite(table: &Table) -> Result<(), FieldError> {
    table
        .iter()
        .try_for_each(|(key, value)| check_finite(value, key))
}

fn check_finite(value: &Value, path: &str) -> Result<(), FieldError> {
    match value {
        Value::Float(x) if !x.is_finite() => Err(FieldError::new(
            path,
            format!("{x} is not allowed, every number must be finite"),
        )),
        Value::Array(items) => items
            .iter()
            .enumerate()
            .try_for_each(|(i, item)| check_finite(item, &format!("{path}[{i}]"))),
        Value::Table(table) => table
            .iter()
            .try_for_each(|(key, item)| check_finite(item, &join_path(path, key))),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str) -> Value {
        Value::Table(text.parse::<Table>().expect("test TOML parses"))
    }

    /// A registry model's section, decoded as its kind does.
    fn model_section(text: &str) -> Result<Vec<u8>, FieldError> {
        let (kind, body) = model_kind(value(text), &crate::test_registry::REGISTRY)?;
        kind.section(body)
    }

    #[test]
    fn unknown_field_inside_tagged_variant_is_rejected() {
        let err = model_section(
            "kind = 'linear_continuous'\na = [[0.0]]\nb = [[1.0]]\nsubsteps = 3\nc = 1\n",
        )
        .unwrap_err();
        assert_eq!(err.field, "model.c");
        assert!(err.reason.starts_with("unknown field"), "{err:?}");
    }

    #[test]
    fn field_of_other_variant_is_rejected() {
        let err =
            model_section("kind = 'linear_discrete'\na = [[1.0]]\nb = [[1.0]]\nsubsteps = 3\n")
                .unwrap_err();
        assert_eq!(err.field, "model.substeps");
    }

    #[test]
    fn unknown_field_in_empty_variant_is_rejected() {
        let err = RawDisturbance::decode(
            value("kind = 'none'\nbound = [1.0]\n"),
            "vessel[0].disturbance",
            &crate::test_registry::REGISTRY,
        )
        .unwrap_err();
        assert_eq!(err.field, "vessel[0].disturbance.bound");
    }

    #[test]
    fn missing_field_in_variant_names_the_field() {
        let err = RawDelay::decode(
            value("kind = 'uniform'\nmin_ticks = 1\n"),
            "communication.delay",
        )
        .unwrap_err();
        assert_eq!(err.field, "communication.delay.max_ticks");
        assert!(err.reason.starts_with("missing field"), "{err:?}");
    }

    #[test]
    fn wrong_type_in_variant_names_the_element() {
        let err =
            model_section("kind = 'linear_discrete'\na = [[1.0, 'x']]\nb = [[1.0]]\n").unwrap_err();
        assert_eq!(err.field, "model.a[0][1]");
        assert!(err.reason.contains("invalid type"), "{err:?}");
    }

    #[test]
    fn unknown_field_named_like_its_table_is_still_nested() {
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Outer {
            clock: RawClock,
        }
        let err = decode::<Outer>(value("[clock]\nclock = 1\n"), "").unwrap_err();
        assert_eq!(err.field, "clock.clock");
        let err = decode::<RawUniformDisturbance>(value(""), "vessel[0].disturbance").unwrap_err();
        assert_eq!(err.field, "vessel[0].disturbance.bound");
    }

    #[test]
    fn unknown_and_missing_kind() {
        let err = RawDelay::decode(value("kind = 'gaussian'\n"), "d").unwrap_err();
        assert_eq!(err.field, "d.kind");
        assert!(err.reason.contains("unknown kind `gaussian`"), "{err:?}");
        let err = RawDelay::decode(value("ticks = 1\n"), "d").unwrap_err();
        assert_eq!(err.field, "d.kind");
        let err = RawDelay::decode(value("kind = 3\n"), "d").unwrap_err();
        assert_eq!(err.field, "d.kind");
        let err = RawDelay::decode(Value::Integer(3), "d").unwrap_err();
        assert_eq!(err.field, "d");
    }

    #[test]
    fn integers_are_accepted_where_floats_are_expected() {
        let raw: RawUniformDisturbance = decode(value("bound = [1, 0.5]\n"), "d").expect("decodes");
        assert_eq!(raw.bound, vec![1.0, 0.5]);
    }

    #[test]
    fn non_finite_floats_are_rejected_with_path() {
        let t = "x = 1.0\n[m]\na = [[1.0, nan]]\n"
            .parse::<Table>()
            .expect("parses");
        let err = reject_non_finite(&t).unwrap_err();
        assert_eq!(err.field, "m.a[0][1]");
        let t = "y = -inf\n".parse::<Table>().expect("parses");
        assert_eq!(reject_non_finite(&t).unwrap_err().field, "y");
    }
}
