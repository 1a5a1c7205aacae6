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
mod platoon;
mod raw;
mod raw_ch5;
mod raw_platoon;
mod source;
mod types;
mod types_ch5;
mod validate;

use std::path::Path;

pub use error::ScenarioError;
pub use faults::{Fault, FaultSpec, MAX_EXTRA_DELAY_TICKS, MAX_FAULTS};
pub use platoon::{
    AncillarySpec, NominalStartSpec, PlatoonWeightsSpec, SurgeSpec, TubePlatoonSpec,
};
pub use types::{
    ClockConfig, ClockMode, ControllerSpec, DelaySpec, DisturbanceSpec, Link, MinMaxSpec,
    ModelSpec, RobustConsensusSpec, Scenario, TriggerCost, Vessel,
};
pub use types_ch5::{AuvModelSpec, DlmpcModeSpec, DlmpcSpec, SineReferenceSpec};

/// Loads and validates a scenario file (resolving its `base` chain).
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    load_with_seed(path, None)
}

/// Like [`load`], with the CLI `--seed` override: when `seed` is given it
/// replaces the file's `seed` (and is what `resolved_toml` records).
pub fn load_with_seed(path: &Path, seed: Option<u64>) -> Result<Scenario, ScenarioError> {
    let text = source::read(path)?;
    load_str(&text, path, seed)
}

/// Loads a scenario from text, as if it were the content of `origin`: errors
/// name `origin`, and a `base` is resolved relative to its directory. Useful
/// to re-load a stored `resolved_toml` or for in-memory tests.
pub fn load_str(text: &str, origin: &Path, seed: Option<u64>) -> Result<Scenario, ScenarioError> {
    let merged = source::resolve(text, origin, seed)?;
    let note = merged.note();
    let resolved_toml = toml::to_string(&merged.table).map_err(|e| {
        ScenarioError::new(
            origin,
            "(file)",
            format!("cannot re-serialise the merged document: {e}"),
        )
    })?;
    validate::build(merged.table, resolved_toml).map_err(|e| e.in_file(origin.to_path_buf(), &note))
}
