//! Thesis Chapter 6: tube-based DMPC platooning of heterogeneous surface vessels, as the
//! controller kinds `tube_platoon` (robust, with the ancillary law and tube) and
//! `nominal_platoon` (the baseline without), and the model kind `surge`.
//!
//! - [`surge`]: the surge model (6.2) with each vessel's own parameters, which the plant
//!   integrates with the ancillary law evaluated at every RK4 stage;
//! - [`params`]: the `[controller]` section and its checks; [`setup`]: one agent's problem;
//!   [`profile`]: the reference speed (6.26);
//! - [`controller`]: problem (6.11) by sequential convex programming (one Clarabel QP per
//!   agent, built once) and the ancillary plan handed to the plant;
//! - [`metrics`], [`figures`]: spacing margin, tube errors, applied inputs, `tube.csv`,
//!   Figures 6.2-6.4;
//! - [`experiment`]: `fleet reproduce fig-6`.
//!
//! With a compute budget (`step_budget_ms`) the SCP starts no iteration after the step's
//! deadline and each subproblem gets the time left as Clarabel's `time_limit`; a step cut short
//! applies its last iterate if it meets (6.11d), (6.11e), (6.11j), (6.11k), else the candidate
//! (6.16) (the shifted previous plan, or the terminal law before any), with status `MaxTime`.
//!
//! The scenarios are `scenarios/ch6-*.toml`; `docs/ch6.md` says what the runs show.

pub mod controller;
pub mod experiment;
pub mod figures;
pub mod metrics;
pub mod params;
pub mod profile;
pub mod setup;
pub mod surge;

use std::path::Path;

use kind::{Controller, ControllerError, ControllerKind, FieldError, Fleet, KindError, RunView};
use msgs::coordinator_to_all::AgentSetup;
use serde_json::{Map, Value};

pub use controller::{TubePlatoon, TubePlatoonParams};
pub use params::PlatoonSection;
pub use surge::{SurgeKind, SurgeModel, SurgeTable};

/// The robust controller kind: problem (6.11) with the ancillary law (6.12)-(6.13).
#[derive(Debug)]
pub struct TubePlatoonKind;

/// The baseline: the same problem without an ancillary law or tube.
#[derive(Debug)]
pub struct NominalPlatoonKind;

fn build(
    section: &PlatoonSection,
    agent: &AgentSetup,
) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(Box::new(TubePlatoon::new(&TubePlatoonParams {
        setup: setup::problem(section, agent)?,
        sampling_period_s: agent.sampling_period_s,
    })?))
}

fn describe(section: &PlatoonSection) -> String {
    format!("N={}", section.horizon)
}

macro_rules! platoon_kind {
    ($kind:ty, $name:literal, $robust:literal) => {
        impl ControllerKind for $kind {
            const NAME: &'static str = $name;
            type Params = PlatoonSection;

            fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError> {
                params::validate(params, fleet, $robust)
            }

            fn build(
                params: &Self::Params,
                agent: &AgentSetup,
            ) -> Result<Box<dyn Controller>, ControllerError> {
                build(params, agent)
            }

            fn describe(params: &Self::Params) -> String {
                describe(params)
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
                if $robust {
                    &[experiment::FIG_6_EXPERIMENT]
                } else {
                    &[]
                }
            }
        }
    };
}

platoon_kind!(TubePlatoonKind, "tube_platoon", true);
platoon_kind!(NominalPlatoonKind, "nominal_platoon", false);
