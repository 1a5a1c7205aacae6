//! Thesis Chapter 5: distributed Lyapunov-based MPC (DLMPC) for the formation tracking of AUVs
//! with an extended state observer, as the controller kind `dlmpc` and the model kind
//! `auv_3dof`.
//!
//! - [`auv`]: the 3-DOF AUV (5.1)-(5.3) and the ocean current (5.31), which the plant
//!   integrates as the truth ([`model`]) and the agents predict with;
//! - [`params`]: the `[controller]` section and its checks; [`setup`]: one agent's problem and
//!   the virtual leader (5.30);
//! - [`controller`]: the ESO (5.14), the auxiliary backstepping law (5.18), problem (5.25) by
//!   sequential convex programming (one Clarabel QP per agent, built once);
//! - [`diagnostics`]: what only an agent knows (Lyapunov value, ESO estimate), its own bytes;
//! - [`mse`]: Table 5.1's MSE, as the mean over the AUVs and as the book companion's sum over
//!   them;
//! - [`metrics`], [`xy`]: the MSEs, inter-AUV distances and closest approaches, divergence,
//!   `lyapunov.csv`, `observer.csv`, the figures;
//! - [`experiment`]: `fleet reproduce table-5.1`.
//!
//! The scenarios are `scenarios/ch5-*.toml`; `docs/ch5.md` says what the runs show.

pub mod auv;
pub mod controller;
pub mod diagnostics;
pub mod experiment;
pub mod metrics;
pub mod model;
pub mod mse;
pub mod params;
pub mod setup;
pub mod xy;

use std::path::Path;

use kind::{
    Controller, ControllerError, ControllerKind, FieldError, Fleet, KindError, ModelKind, RunView,
};
use msgs::coordinator_to_all::AgentSetup;
use msgs::VesselId;
use serde_json::{Map, Value};

pub use controller::{Dlmpc, DlmpcParams};
pub use model::{AuvKind, AuvModel, AuvSection};
pub use params::{AssumedTrajectory, DlmpcMode, DlmpcSection};
pub use setup::DlmpcSetup;

/// The controller kind.
#[derive(Debug)]
pub struct DlmpcKind;

impl ControllerKind for DlmpcKind {
    const NAME: &'static str = "dlmpc";
    type Params = DlmpcSection;

    fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError> {
        params::validate(params, fleet)
    }

    fn build(
        params: &Self::Params,
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError> {
        Ok(Box::new(Dlmpc::new(&DlmpcParams {
            setup: problem(params, agent)?,
            agent: agent.id.get(),
            sampling_period_s: agent.sampling_period_s,
        })?))
    }

    fn describe(params: &Self::Params) -> String {
        let mode = match params.mode {
            DlmpcMode::Mpc => "mpc",
            DlmpcMode::Auxiliary => "auxiliary",
        };
        format!("{mode} N={}", params.horizon)
    }

    fn metrics(params: &Self::Params, run: &RunView<'_>) -> Map<String, Value> {
        metrics::metrics(params, run)
    }

    fn write_results(
        params: &Self::Params,
        run: &RunView<'_>,
        dir: &Path,
    ) -> Result<(), KindError> {
        metrics::write_files(params, run, dir)
    }

    fn experiments() -> &'static [kind::Experiment] {
        &[experiment::TABLE_5_1_EXPERIMENT]
    }
}

/// One agent's problem: the section with the fleet's AUV, the fleet's input bound `tau_max`
/// and the agent's largest outgoing delay (the broadcast's extension).
pub fn problem(section: &DlmpcSection, agent: &AgentSetup) -> Result<DlmpcSetup, ControllerError> {
    let auv: AuvSection = kind::controller::model_section(agent, AuvKind::NAME)?;
    problem_for(
        section,
        &auv,
        agent.input_bound_inf,
        agent.broadcast_extension,
    )
}

/// [`problem`] from its parts: the fleet's AUV section, `tau_max` and the broadcast's extension.
pub fn problem_for(
    section: &DlmpcSection,
    auv: &AuvSection,
    tau_max: f64,
    broadcast_extension: u32,
) -> Result<DlmpcSetup, ControllerError> {
    let (model, _) = auv
        .params()
        .map_err(|e| ControllerError::invalid("model", e))?;
    let vectors = section
        .vectors()
        .map_err(|e| ControllerError::invalid("controller", e))?;
    let formation = section
        .offsets()
        .into_iter()
        .map(|(id, offset)| {
            Ok(setup::FormationOffset {
                vessel: VesselId::new(u64::from(id))
                    .map_err(|e| ControllerError::invalid("controller.formation", e))?,
                offset,
            })
        })
        .collect::<Result<_, ControllerError>>()?;
    Ok(DlmpcSetup {
        model,
        model_substeps: section.model_substeps,
        model_integrator: section.model_integrator,
        mode: section.mode,
        use_observer: section.use_observer,
        collision_avoidance: section.collision_avoidance,
        horizon: section.horizon as u32,
        tau_max,
        reference: section.reference,
        formation,
        weight_formation: vectors.weight_formation,
        weight_tracking: vectors.weight_tracking,
        weight_input: vectors.weight_input,
        weight_formation_terminal: vectors.weight_formation_terminal,
        weight_tracking_terminal: vectors.weight_tracking_terminal,
        collision_at_terminal: section.collision_at_terminal,
        assumed_trajectory: section.assumed_trajectory,
        collision_gamma: section.collision_gamma,
        collision_smoothness: section.collision_smoothness,
        safety_radius: section.safety_radius,
        gain_kp: vectors.gain_kp,
        gain_kd: vectors.gain_kd,
        gain_lambda: vectors.gain_lambda,
        observer_gains: vectors.observer_gains,
        observer_substeps: section.observer_substeps,
        scp_max_iterations: section.scp_max_iterations,
        broadcast_extension,
    })
}
