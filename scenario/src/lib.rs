//! Typed, validated scenario files for the DMPC fleet runtime.
//!
//! This crate is the only place the scenario file format is defined. A
//! scenario is a TOML file (optionally layered on `base` files) describing the
//! vessel model, the fleet and its communication graph, link delays,
//! disturbances and the controller. [`load`] turns it into a [`Scenario`]
//! whose invariants (shapes, ranges, graph properties) are already checked,
//! or into a [`ScenarioError`] naming the file, the field and the reason.
//!
//! See the crate README for the file format and the full list of rules.

mod error;
mod faults;
pub mod limits;
mod processes;
mod raw;
mod settings;
mod source;
mod types;
mod validate;

#[cfg(test)]
mod test_registry;

use std::path::Path;

pub use error::ScenarioError;
pub use faults::{Fault, FaultSpec, MAX_EXTRA_DELAY_TICKS, MAX_FAULTS};
pub use kind::Registry;
pub use processes::{agents_a_fault_takes, AgentProcess};
pub use settings::{Setting, SettingError};
pub use source::{read_text, FileProblem};
pub use types::{
    AgentClock, ClockConfig, ClockMode, ControllerSpec, DelaySpec, DisturbanceSpec, Link,
    ModelSpec, Scenario, StepBudget, Vessel,
};

/// Loads and validates a scenario file (resolving its `base` chain); `kinds` lists the
/// controller and model kinds from plug-in crates (the `kinds` crate's registry).
pub fn load(path: &Path, kinds: &Registry) -> Result<Scenario, ScenarioError> {
    load_with_seed(path, None, kinds)
}

/// Like [`load`], with the CLI `--seed` override: when `seed` is given it
/// replaces the file's `seed` (and is what `resolved_toml` records).
pub fn load_with_seed(
    path: &Path,
    seed: Option<u64>,
    kinds: &Registry,
) -> Result<Scenario, ScenarioError> {
    let text = source::read(path)?;
    load_str(&text, path, seed, kinds)
}

/// What the command line may change in a scenario; applied to the merged document before
/// validation, so `resolved_toml` records what ran.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub seed: Option<u64>,
    /// `--clock`: `clock.mode`.
    pub clock_mode: Option<ClockMode>,
    /// `--time-scale`: `clock.time_scale`.
    pub time_scale: Option<f64>,
    /// `--group`: `processes.agents_per_process`.
    pub agents_per_process: Option<u64>,
    /// `--set key=value`, in order (a later one wins), after the options above.
    pub sets: Vec<Setting>,
}

/// Like [`load`], with the command line's overrides.
pub fn load_with(
    path: &Path,
    overrides: &Overrides,
    kinds: &Registry,
) -> Result<Scenario, ScenarioError> {
    let text = source::read(path)?;
    load_str_with(&text, path, overrides, kinds)
}

/// Loads a scenario from text, as if it were the content of `origin`: errors
/// name `origin`, and a `base` is resolved relative to its directory. Useful
/// to re-load a stored `resolved_toml` or for in-memory tests.
pub fn load_str(
    text: &str,
    origin: &Path,
    seed: Option<u64>,
    kinds: &Registry,
) -> Result<Scenario, ScenarioError> {
    let overrides = Overrides {
        seed,
        ..Overrides::default()
    };
    load_str_with(text, origin, &overrides, kinds)
}

/// [`load_str`] with every command-line override.
pub fn load_str_with(
    text: &str,
    origin: &Path,
    overrides: &Overrides,
    kinds: &Registry,
) -> Result<Scenario, ScenarioError> {
    let mut merged = source::resolve(text, origin, overrides.seed)?;
    source::apply_clock(
        &mut merged.table,
        overrides.clock_mode.map(ClockMode::name),
        overrides.time_scale,
    );
    source::apply_group(&mut merged.table, overrides.agents_per_process);
    for setting in &overrides.sets {
        setting.apply(&mut merged.table).map_err(|reason| {
            ScenarioError::new(origin, setting.key(), format!("--set {setting}: {reason}"))
        })?;
    }
    let note = format!("{}{}", merged.note(), sets_note(&overrides.sets));
    let resolved_toml = toml::to_string(&merged.table).map_err(|e| {
        ScenarioError::new(
            origin,
            "(file)",
            format!("cannot re-serialise the merged document: {e}"),
        )
    })?;
    validate::build(merged.table, resolved_toml, kinds)
        .map_err(|e| ScenarioError::in_file(e, origin.to_path_buf(), &note))
}

/// Suffix for errors, so users know a value may come from the command line.
fn sets_note(sets: &[Setting]) -> String {
    if sets.is_empty() {
        return String::new();
    }
    let sets: Vec<String> = sets.iter().map(|s| format!("--set {s}")).collect();
    format!(" (with {})", sets.join(", "))
}
