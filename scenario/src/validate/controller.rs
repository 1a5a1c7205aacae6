//! The `[controller]` section: a registry kind's, validated by the kind against the fleet.

use crate::error::FieldError;
use crate::raw::controller_kind;
use crate::types::ControllerSpec;

/// Decodes `[controller]` and has its kind validate it against `fleet`.
pub(crate) fn build(
    value: toml::Value,
    fleet: &kind::Fleet,
    kinds: &kind::Registry,
) -> Result<ControllerSpec, FieldError> {
    let (plugin, body) = controller_kind(value, kinds)?;
    Ok(kind::Plugged {
        kind: plugin,
        params: plugin.section(body, fleet)?,
    })
}
