//! From the wire's controller setup to the agent's controller: a plug-in kind builds its own
//! from its bytes; the built-in kinds through their parameters.

use kind::Registry;
use msgs::coordinator_to_all::{AgentSetup, ControllerSetup};

use crate::controller::{self, Controller, ControllerError, ControllerParams, TubePlatoonParams};

/// The controller of `setup`, built once for the agent's whole run.
pub fn build_controller(
    setup: &AgentSetup,
    kinds: &Registry,
) -> Result<Box<dyn Controller>, ControllerError> {
    if let ControllerSetup::Plugin(plugin) = &setup.controller {
        let kind = kinds.controller(plugin.kind.as_str()).ok_or_else(|| {
            ControllerError::InvalidParameter {
                name: "controller.kind",
                reason: format!("`{}` is not a controller kind of this build", plugin.kind),
            }
        })?;
        return kind.build(&plugin.params, setup);
    }
    let params = controller_params(setup).ok_or_else(|| ControllerError::InvalidParameter {
        name: "controller.kind",
        reason: "no parameters for a built-in kind".into(),
    })?;
    controller::build(&params)
}

/// The parameters of a built-in kind's controller (`None` for a plug-in kind).
pub fn controller_params(setup: &AgentSetup) -> Option<ControllerParams> {
    Some(match &setup.controller {
        ControllerSetup::Plugin(_) => return None,
        ControllerSetup::TubePlatoon(platoon) => {
            ControllerParams::TubePlatoon(Box::new(TubePlatoonParams {
                setup: (**platoon).clone(),
                sampling_period_s: setup.sampling_period_s,
            }))
        }
    })
}
