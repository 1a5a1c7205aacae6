//! The three Chapter 4 controller kinds behind `kind::ControllerKind`: `robust_consensus` (the
//! proposed protocol) and the baselines `predesigned` (\[68\]) and `bounded` (\[169\]). They
//! predict with the fleet's linear model (`linear_discrete` or `linear_continuous`), and their
//! analysis needs an undirected, connected graph.

use kind::matrix::{matrix, shaped, symmetric_positive_definite, Rows};
use kind::section::positive;
use std::path::Path;

use kind::{
    Controller, ControllerError, ControllerKind, FieldError, Fleet, KindError, ModelKind, RunView,
};
use msgs::coordinator_to_all::AgentSetup;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::{BaselineParams, Bounded, Predesigned, RobustConsensus, RobustConsensusParams};

/// Largest prediction horizon `N`: the QP grows with it; bigger values are typos.
pub const MAX_HORIZON: usize = 500;

/// `[controller] kind = "robust_consensus"`: problem (4.16).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustConsensusSection {
    /// `N`, in `1..=500`, and above every link's largest delay (Assumption 4.3).
    pub horizon: usize,
    /// `K`, m x n, `+` sign convention.
    pub gain_k: Rows,
    /// `eta > 0`: the radius of the estimation error set.
    pub eta: f64,
    /// `epsilon^2 > 0` of the terminal set (4.14).
    pub epsilon_squared: f64,
    /// `S`, n x n, symmetric positive definite.
    pub terminal_weight_s: Rows,
    /// `P`, m x m, symmetric positive definite.
    pub cost_weight_p: Rows,
}

/// `[controller] kind = "predesigned"` or `"bounded"`: the gain alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainSection {
    /// `K` (`K'` for the bounded protocol), m x n.
    pub gain_k: Rows,
}

/// K maps a state error (n) to an input (m), hence m x n.
fn gain(rows: &Rows, fleet: &Fleet) -> Result<DMatrix<f64>, FieldError> {
    shaped(
        rows,
        (fleet.input_dim, fleet.state_dim),
        "controller.gain_k",
        "m x n",
    )
}

/// The controllers predict with `A` and `B`: the model must be linear.
fn linear_model(kind: &str, fleet: &Fleet) -> Result<(), FieldError> {
    if linear::matrices(&fleet.model, &fleet.model_params).is_some() {
        return Ok(());
    }
    let linear = [
        linear::LinearDiscreteKind::NAME,
        linear::LinearContinuousKind::NAME,
    ];
    Err(kind::fleet::model_mismatch(kind, &linear, &fleet.model))
}

/// 1 <= N <= MAX_HORIZON, and tau_max < N (thesis Assumption 4.3: a neighbour's assumed
/// trajectory must still cover the delayed part of the horizon).
fn check_horizon(horizon: usize, fleet: &Fleet) -> Result<(), FieldError> {
    let field = "controller.horizon";
    if horizon == 0 {
        return Err(FieldError::new(field, "must be >= 1"));
    }
    if horizon > MAX_HORIZON {
        return Err(FieldError::new(
            field,
            format!("is {horizon}, at most {MAX_HORIZON} is supported"),
        ));
    }
    let worst = fleet.links.iter().max_by_key(|l| l.max_delay_ticks);
    if let Some(link) = worst.filter(|l| l.max_delay_ticks as usize >= horizon) {
        let reason = format!(
            "must exceed the largest link delay (Assumption 4.3: tau_max < N), \
             but link {}->{} can be delayed {} ticks and N = {horizon}",
            link.from, link.to, link.max_delay_ticks
        );
        return Err(FieldError::new(field, reason));
    }
    Ok(())
}

/// `(A, B)` of the agent's vessel model.
fn agent_model(agent: &AgentSetup) -> Result<(DMatrix<f64>, DMatrix<f64>), ControllerError> {
    let model = &agent.model.model;
    linear::matrices(model.kind.as_str(), &model.params).ok_or_else(|| {
        ControllerError::InvalidParameter {
            name: "model",
            reason: "the Chapter 4 controllers need a linear model".into(),
        }
    })
}

/// The proposed controller's parameters for one agent.
pub fn robust_consensus_params(
    section: &RobustConsensusSection,
    agent: &AgentSetup,
) -> Result<RobustConsensusParams, ControllerError> {
    let (a, b) = agent_model(agent)?;
    let rows = |rows: &Rows, name| {
        matrix(rows, name).map_err(|e| ControllerError::InvalidParameter {
            name: "controller",
            reason: e.to_string(),
        })
    };
    Ok(RobustConsensusParams {
        a,
        b,
        gain_k: rows(&section.gain_k, "controller.gain_k")?,
        horizon: section.horizon,
        eta: section.eta,
        epsilon_squared: section.epsilon_squared,
        terminal_weight_s: rows(&section.terminal_weight_s, "controller.terminal_weight_s")?,
        cost_weight_p: rows(&section.cost_weight_p, "controller.cost_weight_p")?,
        u_max: agent.input_bound_inf,
        fleet_size: agent.fleet_size as usize,
        broadcast_extension: agent.broadcast_extension as usize,
    })
}

/// The proposed controller's parameters from an agent's whole setup (its controller section
/// must be `robust_consensus`): for benchmarks and tests that build the controller themselves.
pub fn robust_consensus_params_of(
    agent: &AgentSetup,
) -> Result<RobustConsensusParams, ControllerError> {
    let invalid = |reason: String| ControllerError::InvalidParameter {
        name: "controller",
        reason,
    };
    let setup = &agent.controller;
    if setup.kind.as_str() != RobustConsensusKind::NAME {
        return Err(invalid(format!("`{}`, not `robust_consensus`", setup.kind)));
    }
    let section: RobustConsensusSection =
        kind::decode_params(&setup.params).map_err(|e| invalid(e.to_string()))?;
    robust_consensus_params(&section, agent)
}

/// A baseline's parameters for one agent.
pub fn baseline_params(
    section: &GainSection,
    agent: &AgentSetup,
) -> Result<BaselineParams, ControllerError> {
    let (a, b) = agent_model(agent)?;
    let gain_k = matrix(&section.gain_k, "controller.gain_k").map_err(|e| {
        ControllerError::InvalidParameter {
            name: "controller",
            reason: e.to_string(),
        }
    })?;
    Ok(BaselineParams {
        a,
        b,
        gain_k,
        u_max: agent.input_bound_inf,
    })
}

/// The robust DMPC consensus protocol of Section 4.4.
#[derive(Debug)]
pub struct RobustConsensusKind;

impl ControllerKind for RobustConsensusKind {
    const NAME: &'static str = "robust_consensus";
    type Params = RobustConsensusSection;

    fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError> {
        check_horizon(params.horizon, fleet)?;
        gain(&params.gain_k, fleet)?;
        positive(params.eta, "controller.eta")?;
        positive(params.epsilon_squared, "controller.epsilon_squared")?;
        let (n, m) = (fleet.state_dim, fleet.input_dim);
        let s_field = "controller.terminal_weight_s";
        let s = shaped(&params.terminal_weight_s, (n, n), s_field, "n x n")?;
        symmetric_positive_definite(&s, s_field)?;
        let p_field = "controller.cost_weight_p";
        let p = shaped(&params.cost_weight_p, (m, m), p_field, "m x m")?;
        symmetric_positive_definite(&p, p_field)?;
        linear_model(Self::NAME, fleet)
    }

    fn build(
        params: &Self::Params,
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError> {
        Ok(Box::new(RobustConsensus::new(&robust_consensus_params(
            params, agent,
        )?)?))
    }

    fn describe(params: &Self::Params) -> String {
        format!("N={}", params.horizon)
    }

    fn needs_connected_undirected_graph(_: &Self::Params) -> bool {
        true
    }

    fn metrics(_: &Self::Params, run: &RunView<'_>) -> Map<String, Value> {
        crate::disagreement::metrics(run)
    }

    fn write_results(_: &Self::Params, run: &RunView<'_>, dir: &Path) -> Result<(), KindError> {
        crate::disagreement::write_files(run, dir)
    }

    fn experiments() -> &'static [kind::Experiment] {
        &[crate::experiment::CH4]
    }

    fn scaled_fleets() -> &'static [kind::ScaledFleet] {
        &[crate::scale::EXAMPLE_1_FLEET]
    }
}

/// A baseline kind: the gain alone, built into `$controller`.
macro_rules! baseline_kind {
    ($(#[$doc:meta])* $kind:ident, $name:literal, $controller:ident) => {
        $(#[$doc])*
        #[derive(Debug)]
        pub struct $kind;

        impl ControllerKind for $kind {
            const NAME: &'static str = $name;
            type Params = GainSection;

            fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError> {
                gain(&params.gain_k, fleet)?;
                linear_model(Self::NAME, fleet)
            }

            fn build(
                params: &Self::Params,
                agent: &AgentSetup,
            ) -> Result<Box<dyn Controller>, ControllerError> {
                Ok(Box::new($controller::new(&baseline_params(params, agent)?)?))
            }

            fn needs_connected_undirected_graph(_: &Self::Params) -> bool {
                true
            }

            fn metrics(_: &Self::Params, run: &RunView<'_>) -> Map<String, Value> {
                crate::disagreement::metrics(run)
            }

            fn write_results(
                _: &Self::Params,
                run: &RunView<'_>,
                dir: &Path,
            ) -> Result<(), KindError> {
                crate::disagreement::write_files(run, dir)
            }
        }
    };
}

baseline_kind!(
    /// The unconstrained protocol of \[68\].
    PredesignedKind,
    "predesigned",
    Predesigned
);
baseline_kind!(
    /// The saturated protocol of \[169\].
    BoundedKind,
    "bounded",
    Bounded
);
