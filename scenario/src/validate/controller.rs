//! Controller parameters.

use crate::error::FieldError;
use crate::raw::RawController;
use crate::types::{ControllerSpec, ModelSpec, Vessel};

/// What `[controller]` is validated against.
pub(crate) struct Fleet<'a> {
    /// The fleet size and the platoon's per-vessel tables.
    pub vessels: &'a [Vessel],
    pub input_bound: f64,
    /// All of it as a plug-in kind sees it.
    pub view: &'a kind::Fleet,
    pub kinds: &'a kind::Registry,
}

/// Decodes and validates `[controller]`.
pub(crate) fn build(value: toml::Value, fleet: Fleet<'_>) -> Result<ControllerSpec, FieldError> {
    let Fleet {
        vessels,
        input_bound,
        view,
        kinds,
    } = fleet;
    let fleet_size = vessels.len();
    Ok(match RawController::decode(value, "controller", kinds)? {
        RawController::Plugin(plugin, body) => ControllerSpec::Plugin(kind::Plugged {
            kind: plugin,
            params: plugin.section(body, view)?,
        }),
        RawController::TubePlatoon(raw) => ControllerSpec::TubePlatoon(super::platoon::controller(
            raw,
            true,
            fleet_size,
            input_bound,
        )?),
        RawController::NominalPlatoon(raw) => ControllerSpec::TubePlatoon(
            super::platoon::controller(raw, false, fleet_size, input_bound)?,
        ),
    })
}

/// Each built-in controller predicts with its own model; a registry kind checks its model
/// itself (`kind::ControllerKind::validate`).
pub(crate) fn check_model(
    controller: &ControllerSpec,
    model: &ModelSpec,
) -> Result<(), FieldError> {
    let needs = match controller {
        ControllerSpec::TubePlatoon(_) => "surge",
        ControllerSpec::Plugin(_) => return Ok(()),
    };
    if model.kind_name() == needs {
        return Ok(());
    }
    Err(kind::fleet::model_mismatch(
        controller.kind_name(),
        &[needs],
        model.kind_name(),
    ))
}
