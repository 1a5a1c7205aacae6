//! Thesis Chapter 3: the self-triggered min-max DMPC of a fleet of nonlinear oscillators under
//! communication delays (problem (3.4), scheduler (3.6), Algorithm 1), as the controller kind
//! `min_max` and the model kind `oscillator`.
//!
//! - [`model`]: the oscillator of Section 3.5, `d = [w, v]`, which the plant steps as the
//!   truth and the agents predict with;
//! - [`params`]: the `[controller]` section and its checks;
//! - [`controller`]: the per-agent controller (scenario programs solved by sequential convex
//!   programming with Clarabel);
//! - [`metrics`], [`results`]: `mu(t)`, `psi(t)`, `J_bar`, `T_bar`, `mu_psi.csv`, the
//!   triggering-instants and `mu`/`psi` figures, the `|x_1|` constraint's violations;
//! - [`experiment`]: `fleet reproduce table-3.1`.
//!
//! The scenarios are `scenarios/ch3-*.toml`; `docs/ch3.md` says what the runs show.

pub mod controller;
pub mod experiment;
pub mod metrics;
pub mod model;
pub mod params;
pub mod results;

use std::path::Path;

use kind::{
    Controller, ControllerError, ControllerKind, FieldError, Fleet, KindError, ModelKind, RunView,
};
use msgs::coordinator_to_all::AgentSetup;
use serde_json::{Map, Value};

pub use controller::{MinMax, MinMaxParams};
pub use model::{Oscillator, OscillatorKind, OscillatorParams};
pub use params::{MinMaxSection, TriggerCost};

/// The controller kind.
#[derive(Debug)]
pub struct MinMaxKind;

impl ControllerKind for MinMaxKind {
    const NAME: &'static str = "min_max";
    type Params = MinMaxSection;

    fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError> {
        params::validate(params, fleet)
    }

    fn build(
        params: &Self::Params,
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError> {
        Ok(Box::new(MinMax::new(&problem(params, agent)?)?))
    }

    fn describe(params: &Self::Params) -> String {
        let coupling = if params.coupled {
            "distributed"
        } else {
            "decentralised"
        };
        format!(
            "N={} H_bar={} {coupling}",
            params.horizon, params.max_interval
        )
    }

    /// A decentralised run (`coupled = false`) broadcasts nothing.
    fn communicates(params: &Self::Params) -> bool {
        params.coupled
    }

    fn metrics(params: &Self::Params, run: &RunView<'_>) -> Map<String, Value> {
        results::metrics(params, run)
    }

    fn state_violations(params: &Self::Params, run: &RunView<'_>) -> usize {
        results::state_violations(params, run)
    }

    fn write_results(
        params: &Self::Params,
        run: &RunView<'_>,
        dir: &Path,
    ) -> Result<(), KindError> {
        results::write(params, run, dir)
    }

    fn experiments() -> &'static [kind::Experiment] {
        &[experiment::TABLE_3_1]
    }
}

/// One agent's problem (3.4): the section with the fleet's oscillator at the agent's sampling
/// period, the fleet's input bound and the agent's longest outgoing delay `tau_bar` (the zero
/// tail of (3.2) is `H* + tau_bar` long, so every receiver can shift by its delay).
pub fn problem(
    section: &MinMaxSection,
    agent: &AgentSetup,
) -> Result<MinMaxParams, ControllerError> {
    let oscillator: OscillatorParams =
        kind::controller::model_section(agent, OscillatorKind::NAME)?;
    let model = oscillator
        .model(agent.sampling_period_s)
        .map_err(|e| ControllerError::invalid("model", e))?;
    let (n, m) = (agent.state_dim as usize, agent.input_dim as usize);
    let weights = section
        .weights(n, m)
        .map_err(|e| ControllerError::invalid("controller", e))?;
    Ok(MinMaxParams {
        model,
        horizon: section.horizon,
        max_interval: section.max_interval,
        state_weight_q: weights.state_q,
        coupling_weight_q: weights.coupling_q,
        input_weight_r: weights.input_r,
        terminal_weight_p: weights.terminal_p,
        terminal_level: section.terminal_level_squared.sqrt(),
        terminal_gain: weights.terminal_gain,
        h_bar: section.h_bar,
        consistency_bound: section.consistency_bound,
        u_max: agent.input_bound_inf,
        position_max: section.position_max,
        w_bound: section.w_bound,
        v_bound: section.v_bound,
        max_delay_ticks: agent.broadcast_extension as usize,
        coupled: section.coupled,
        max_scp_iterations: section.max_scp_iterations,
        trigger_cost: section.trigger_cost,
    })
}
