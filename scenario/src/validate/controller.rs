//! Controller parameters.

use crate::error::FieldError;
use crate::limits::MAX_HORIZON;
use crate::raw::{RawController, RawRobustConsensus};
use crate::types::{ControllerSpec, Link, ModelSpec, RobustConsensusSpec, Vessel};
use crate::validate::matrix::{shaped, symmetric_positive_definite};
use crate::validate::positive;

/// Dimensions the controller must agree with.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dims {
    pub n: usize,
    pub m: usize,
}

/// What `[controller]` is validated against.
pub(crate) struct Fleet<'a> {
    pub dims: Dims,
    /// The delay bound of the robust controller.
    pub links: &'a [Link],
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
        dims,
        links,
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
        RawController::RobustConsensus(raw) => {
            ControllerSpec::RobustConsensus(robust(raw, dims, links)?)
        }
        RawController::Predesigned(raw) => ControllerSpec::Predesigned {
            gain_k: gain(&raw.gain_k, dims)?,
        },
        RawController::Bounded(raw) => ControllerSpec::Bounded {
            gain_k: gain(&raw.gain_k, dims)?,
        },
        RawController::MinMax(raw) => ControllerSpec::MinMax(super::min_max::build(raw, dims)?),
        RawController::TubePlatoon(raw) => ControllerSpec::TubePlatoon(super::platoon::controller(
            raw,
            true,
            fleet_size,
            input_bound,
        )?),
        RawController::NominalPlatoon(raw) => ControllerSpec::TubePlatoon(
            super::platoon::controller(raw, false, fleet_size, input_bound)?,
        ),
        RawController::Dlmpc(raw) => {
            ControllerSpec::Dlmpc(Box::new(super::dlmpc::dlmpc(*raw, vessels)?))
        }
    })
}

/// The ch. 4 controllers predict with `A`, `B`; the min-max DMPC with the oscillator.
pub(crate) fn check_model(
    controller: &ControllerSpec,
    model: &ModelSpec,
) -> Result<(), FieldError> {
    if let (ModelSpec::Plugin { .. }, false) =
        (model, matches!(controller, ControllerSpec::Plugin(_)))
    {
        let reason = format!(
            "`{}` cannot control a `{}` model (a model kind from the registry is for the \
             controller kinds that name it)",
            controller.kind_name(),
            model.kind_name()
        );
        return Err(FieldError::new("controller.kind", reason));
    }
    let linear = model.linear().is_some();
    if controller.requires_linear_model() == linear {
        return Ok(());
    }
    let needs = if linear {
        "`oscillator`"
    } else {
        "`linear_discrete` or `linear_continuous`"
    };
    let reason = format!(
        "`{}` needs model.kind = {needs}, but the model is `{}`",
        controller.kind_name(),
        model.kind_name()
    );
    Err(FieldError::new("controller.kind", reason))
}

/// K maps a state error (n) to an input (m), hence m x n.
fn gain(rows: &[Vec<f64>], dims: Dims) -> Result<nalgebra::DMatrix<f64>, FieldError> {
    shaped(rows, (dims.m, dims.n), "controller.gain_k", "m x n")
}

fn robust(
    raw: RawRobustConsensus,
    dims: Dims,
    links: &[Link],
) -> Result<RobustConsensusSpec, FieldError> {
    check_horizon(raw.horizon, links)?;
    let gain_k = gain(&raw.gain_k, dims)?;
    let eta = positive(raw.eta, "controller.eta")?;
    let epsilon_squared = positive(raw.epsilon_squared, "controller.epsilon_squared")?;
    let s_field = "controller.terminal_weight_s";
    let terminal_weight_s = shaped(&raw.terminal_weight_s, (dims.n, dims.n), s_field, "n x n")?;
    symmetric_positive_definite(&terminal_weight_s, s_field)?;
    let p_field = "controller.cost_weight_p";
    let cost_weight_p = shaped(&raw.cost_weight_p, (dims.m, dims.m), p_field, "m x m")?;
    symmetric_positive_definite(&cost_weight_p, p_field)?;
    Ok(RobustConsensusSpec {
        horizon: raw.horizon,
        gain_k,
        eta,
        epsilon_squared,
        terminal_weight_s,
        cost_weight_p,
    })
}

/// 1 <= N <= MAX_HORIZON (the QP grows with N; bigger values are typos), and
/// τ_max < N (thesis Assumption 4.3: a neighbour's assumed trajectory must
/// still cover the delayed part of the horizon).
fn check_horizon(horizon: usize, links: &[Link]) -> Result<(), FieldError> {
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
    let worst = links.iter().max_by_key(|l| l.delay.max_ticks());
    if let Some(link) = worst.filter(|l| l.delay.max_ticks() as usize >= horizon) {
        let reason = format!(
            "must exceed the largest link delay (Assumption 4.3: tau_max < N), \
             but link {}->{} can be delayed {} ticks and N = {horizon}",
            link.from,
            link.to,
            link.delay.max_ticks()
        );
        return Err(FieldError::new(field, reason));
    }
    Ok(())
}
