//! One agent's problem: the section with the agent's place in the platoon, its own surge
//! parameters and its predecessor's (the model's vessel tables), and their gains and tubes.

use kind::controller::{model_section, vessel_table};
use kind::{ControllerError, ModelKind};
use msgs::coordinator_to_all::AgentSetup;

use crate::params::{AncillaryGains, NominalStart, PlatoonSection, PlatoonWeights};
use crate::profile::SpeedProfile;
use crate::surge::{SurgeKind, SurgeParams, SurgeSection, SurgeTable};

/// A platoon member the controller models: the own vessel or its predecessor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatoonMember {
    /// 0 for the lead ASV.
    pub index: u32,
    pub surge: SurgeParams,
    /// Bound on this member's nominal input, N (tightened in the robust variant).
    pub nominal_input_bound: f64,
    /// `e^x_max` of this member (0 without a tube).
    pub tube_position_bound: f64,
}

/// One agent's problem (robust when `ancillary` is set, the nominal baseline otherwise).
#[derive(Debug, Clone, PartialEq)]
pub struct TubePlatoonSetup {
    pub own: PlatoonMember,
    pub predecessor: Option<PlatoonMember>,
    pub ancillary: Option<AncillaryGains>,
    pub nominal_start: NominalStart,
    pub reference_speed: SpeedProfile,
    pub spacing_m: f64,
    pub safe_distance_m: f64,
    pub horizon: u32,
    pub terminal_level: f64,
    pub assumed_bound: f64,
    pub weights: PlatoonWeights,
    /// `K_t` of the terminal law `kappa(z, t) = u_ff(t) - K_t z` (candidate (6.16)).
    pub terminal_gain: [f64; 2],
    pub scp_max_iterations: u32,
    pub scp_tolerance: f64,
    /// Points of the nominal trajectory handed to the plant per interval (>= 2).
    pub plan_points: u32,
}

/// The problem of the agent `agent` under `section`.
pub fn problem(
    section: &PlatoonSection,
    agent: &AgentSetup,
) -> Result<TubePlatoonSetup, ControllerError> {
    let _: SurgeSection = model_section(agent, SurgeKind::NAME)?;
    let index = agent.fleet_index as usize;
    let member = |index: usize, table: &[u8]| -> Result<PlatoonMember, ControllerError> {
        let table: SurgeTable = vessel_table(table)?;
        let gains = section.ancillary.as_ref().and_then(|a| a.get(index));
        Ok(PlatoonMember {
            index: index as u32,
            surge: SurgeParams::of(&table),
            nominal_input_bound: gains.map_or(agent.input_bound_inf, |g| g.nominal_input_bound),
            tube_position_bound: gains.map_or(0.0, |g| g.tube_position_bound),
        })
    };
    // Validation made the platoon a chain: a follower's one neighbour is its predecessor.
    let predecessor = match (index.checked_sub(1), agent.neighbours.first()) {
        (Some(previous), Some(neighbour)) => Some(member(previous, &neighbour.model_vessel)?),
        (None, None) => None,
        _ => {
            return Err(ControllerError::invalid(
                "neighbours",
                "a platoon follower listens to its predecessor, the leader to none",
            ))
        }
    };
    let ancillary = match &section.ancillary {
        Some(table) => Some(table.get(index).ok_or_else(|| {
            ControllerError::invalid("controller.ancillary", "no entry for this vessel")
        })?),
        None => None,
    };
    Ok(TubePlatoonSetup {
        own: member(index, &agent.model.vessel)?,
        predecessor,
        ancillary,
        nominal_start: section.nominal_start,
        reference_speed: SpeedProfile::of(&section.reference_speed),
        spacing_m: section.spacing_m,
        safe_distance_m: section.safe_distance_m,
        horizon: section.horizon as u32,
        terminal_level: section.terminal_level,
        assumed_bound: section.assumed_bound,
        weights: section.weights,
        terminal_gain: section.terminal_gain,
        scp_max_iterations: section.scp_max_iterations,
        scp_tolerance: section.scp_tolerance,
        plan_points: section.plan_points,
    })
}
