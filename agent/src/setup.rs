//! From the wire's controller setup to the controller's own parameters.

use msgs::coordinator_to_all::{AgentSetup, ControllerSetup};

use crate::controller::{BaselineParams, ControllerParams, DlmpcParams, RobustConsensusParams};

pub fn controller_params(setup: &AgentSetup) -> ControllerParams {
    match &setup.controller {
        ControllerSetup::RobustConsensus {
            a,
            b,
            gain_k,
            horizon,
            eta,
            epsilon_squared,
            terminal_weight_s,
            cost_weight_p,
            u_max,
            broadcast_extension,
        } => ControllerParams::RobustConsensus(RobustConsensusParams {
            a: a.to_nalgebra(),
            b: b.to_nalgebra(),
            gain_k: gain_k.to_nalgebra(),
            horizon: *horizon as usize,
            eta: *eta,
            epsilon_squared: *epsilon_squared,
            terminal_weight_s: terminal_weight_s.to_nalgebra(),
            cost_weight_p: cost_weight_p.to_nalgebra(),
            u_max: *u_max,
            fleet_size: setup.fleet_size as usize,
            broadcast_extension: *broadcast_extension as usize,
        }),
        ControllerSetup::Predesigned {
            a,
            b,
            gain_k,
            u_max,
        } => ControllerParams::Predesigned(baseline(a, b, gain_k, *u_max)),
        ControllerSetup::Bounded {
            a,
            b,
            gain_k,
            u_max,
        } => ControllerParams::Bounded(baseline(a, b, gain_k, *u_max)),
        ControllerSetup::Dlmpc(dlmpc) => ControllerParams::Dlmpc(Box::new(DlmpcParams {
            setup: (**dlmpc).clone(),
            agent: setup.id.get(),
            sampling_period_s: setup.sampling_period_s,
        })),
    }
}

fn baseline(
    a: &msgs::Matrix,
    b: &msgs::Matrix,
    gain_k: &msgs::Matrix,
    u_max: f64,
) -> BaselineParams {
    BaselineParams {
        a: a.to_nalgebra(),
        b: b.to_nalgebra(),
        gain_k: gain_k.to_nalgebra(),
        u_max,
    }
}
