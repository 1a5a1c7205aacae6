//! From the wire's controller setup to the agent's controller: a plug-in kind builds its own
//! from its bytes; the built-in kinds through their parameters.

use kind::Registry;
use models::Oscillator;
use msgs::coordinator_to_all::{AgentSetup, ControllerSetup, MinMaxSetup};

use crate::controller::{
    self, Controller, ControllerError, ControllerParams, DlmpcParams, MinMaxParams,
    TubePlatoonParams,
};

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
        ControllerSetup::Dlmpc(dlmpc) => ControllerParams::Dlmpc(Box::new(DlmpcParams {
            setup: (**dlmpc).clone(),
            agent: setup.id.get(),
            sampling_period_s: setup.sampling_period_s,
        })),
        ControllerSetup::TubePlatoon(platoon) => {
            ControllerParams::TubePlatoon(Box::new(TubePlatoonParams {
                setup: (**platoon).clone(),
                sampling_period_s: setup.sampling_period_s,
            }))
        }
        ControllerSetup::MinMax(min_max) => {
            ControllerParams::MinMax(Box::new(min_max_params(min_max, setup.sampling_period_s)))
        }
    })
}

/// The prediction model is discrete at the agent's sampling period (Section 3.5).
fn min_max_params(setup: &MinMaxSetup, sampling_period_s: f64) -> MinMaxParams {
    MinMaxParams {
        model: Oscillator {
            mass: setup.mass,
            stiffness: setup.stiffness,
            damping: setup.damping,
            sampling_period_s,
        },
        horizon: setup.horizon as usize,
        max_interval: setup.max_interval as usize,
        state_weight_q: setup.state_weight_q.to_nalgebra(),
        coupling_weight_q: setup.coupling_weight_q.to_nalgebra(),
        input_weight_r: setup.input_weight_r.to_nalgebra(),
        terminal_weight_p: setup.terminal_weight_p.to_nalgebra(),
        terminal_level: setup.terminal_level,
        terminal_gain: setup.terminal_gain.to_nalgebra(),
        h_bar: setup.h_bar,
        consistency_bound: setup.consistency_bound,
        u_max: setup.u_max,
        position_max: setup.position_max,
        w_bound: setup.w_bound,
        v_bound: setup.v_bound,
        max_delay_ticks: setup.max_delay_ticks as usize,
        coupled: setup.coupled,
        max_scp_iterations: setup.max_scp_iterations as usize,
        trigger_cost: setup.trigger_cost,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::coordinator_to_all::TriggerCost;
    use msgs::Matrix;

    fn matrix(rows: u32, cols: u32, data: &[f64]) -> Matrix {
        Matrix {
            rows,
            cols,
            data: data.to_vec(),
        }
    }

    #[test]
    fn min_max_setup_maps_every_field_and_takes_t_from_the_agent() {
        let setup = MinMaxSetup {
            mass: 1.0,
            stiffness: 0.33,
            damping: 1.1,
            horizon: 5,
            max_interval: 4,
            state_weight_q: matrix(2, 2, &[0.6, 0.0, 0.0, 0.6]),
            coupling_weight_q: matrix(2, 2, &[0.5, 0.0, 0.0, 0.5]),
            input_weight_r: matrix(1, 1, &[1.0]),
            terminal_weight_p: matrix(2, 2, &[8.05, 2.9, 2.9, 3.48]),
            terminal_level: 6.0f64.sqrt(),
            terminal_gain: matrix(1, 2, &[-0.87, -1.04]),
            h_bar: 1.1,
            consistency_bound: 3.58,
            u_max: 4.0,
            position_max: 1.95,
            w_bound: 0.1,
            v_bound: 0.15,
            max_delay_ticks: 3,
            coupled: false,
            max_scp_iterations: 10,
            trigger_cost: TriggerCost::WorstCase,
        };
        let params = min_max_params(&setup, 0.3);
        assert_eq!(params.model, Oscillator::thesis());
        assert_eq!((params.horizon, params.max_interval), (5, 4));
        assert_eq!(params.terminal_weight_p[(0, 1)], 2.9);
        assert_eq!(params.terminal_gain[(0, 1)], -1.04);
        assert_eq!(params.input_weight_r[(0, 0)], 1.0);
        assert!(!params.coupled);
        // x*(0..=N) plus the longest zero tail H_bar + tau_bar: 6 + 4 + 3.
        assert_eq!(params.broadcast_len(), 13);
    }
}
