//! From the wire's controller setup to the agent's controller: its kind builds it from its
//! bytes.

use kind::{Controller, ControllerError, Registry};
use msgs::coordinator_to_all::AgentSetup;

/// The controller of `setup`, built once for the agent's whole run (made slow for a test when
/// [`crate::slowed::SLOW_STEP_ENV`] says so).
pub fn build_controller(
    setup: &AgentSetup,
    kinds: &Registry,
) -> Result<Box<dyn Controller>, ControllerError> {
    let name = setup.controller.kind.as_str();
    let kind = kinds.controller(name).ok_or_else(|| {
        ControllerError::invalid(
            "controller.kind",
            format!("`{name}` is not a controller kind of this build"),
        )
    })?;
    let controller = kind.build(&setup.controller.params, setup)?;
    Ok(match crate::slowed::from_env()? {
        Some(extra) => {
            tracing::warn!(
                ?extra,
                "every step is slowed for a test ({})",
                crate::slowed::SLOW_STEP_ENV
            );
            Box::new(crate::slowed::Slowed::new(controller, extra))
        }
        None => controller,
    })
}
