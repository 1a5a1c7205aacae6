//! Chapter 6 parts of the setups: each vessel's surge model for the plant, and the platoon
//! controller (own member, predecessor copy) for each agent.

use msgs::coordinator_to_all::{ControllerSetup, ModelSetup};
use msgs::tube_platoon::{
    AncillaryGains, NominalStart, PlatoonMember, PlatoonWeights, SpeedProfile, SurgeParams,
    TubePlatoonSetup,
};
use scenario::{NominalStartSpec, Scenario, SurgeSpec, TubePlatoonSpec};

fn surge(spec: &SurgeSpec) -> SurgeParams {
    SurgeParams {
        mass_x: spec.mass_x,
        linear_drag: spec.linear_drag,
        quadratic_drag: spec.quadratic_drag,
    }
}

/// The plant's model of a vessel of a surge scenario (validation put parameters on each).
pub fn surge_model(vessel: &scenario::Vessel, substeps: u32) -> Option<ModelSetup> {
    vessel.surge.as_ref().map(|s| ModelSetup::Surge {
        params: surge(s),
        substeps,
    })
}

/// The member at `index` of the platoon (vessels in id order), as the controllers model it.
fn member(scenario: &Scenario, spec: &TubePlatoonSpec, index: usize) -> Option<PlatoonMember> {
    let vessel = scenario.vessels.get(index)?;
    let gains = spec.ancillary.as_ref().and_then(|a| a.get(index));
    Some(PlatoonMember {
        index: index as u32,
        surge: surge(vessel.surge.as_ref()?),
        nominal_input_bound: gains.map_or(scenario.input_bound_inf, |g| g.nominal_input_bound),
        tube_position_bound: gains.map_or(0.0, |g| g.tube_position_bound),
    })
}

pub fn controller(scenario: &Scenario, spec: &TubePlatoonSpec, vessel_id: u16) -> ControllerSetup {
    let index = scenario
        .vessels
        .iter()
        .position(|v| v.id == vessel_id)
        .unwrap_or(0);
    let w = &spec.weights;
    let own = member(scenario, spec, index);
    let setup = TubePlatoonSetup {
        // Validation guarantees a surge table on every vessel of a platoon scenario.
        own: own.unwrap_or(PlatoonMember {
            index: index as u32,
            surge: SurgeParams {
                mass_x: 1.0,
                linear_drag: 0.0,
                quadratic_drag: 0.0,
            },
            nominal_input_bound: scenario.input_bound_inf,
            tube_position_bound: 0.0,
        }),
        predecessor: index.checked_sub(1).and_then(|p| member(scenario, spec, p)),
        ancillary: spec
            .ancillary
            .as_ref()
            .and_then(|a| a.get(index))
            .map(|g| AncillaryGains {
                k_p: g.k_p,
                k_d: g.k_d,
                nominal_input_bound: g.nominal_input_bound,
                tube_position_bound: g.tube_position_bound,
            }),
        nominal_start: match spec.nominal_start {
            NominalStartSpec::Propagated => NominalStart::Propagated,
            NominalStartSpec::Measured => NominalStart::Measured,
        },
        reference_speed: SpeedProfile {
            breakpoints: spec.reference_speed.clone(),
        },
        spacing_m: spec.spacing_m,
        safe_distance_m: spec.safe_distance_m,
        horizon: spec.horizon as u32,
        terminal_level: spec.terminal_level,
        assumed_bound: spec.assumed_bound,
        weights: PlatoonWeights {
            q: w.q,
            q_pred: w.q_pred,
            p: w.p,
            p_pred: w.p_pred,
            h: w.h,
            f: w.f,
            r: w.r,
            r_pred: w.r_pred,
        },
        terminal_gain: spec.terminal_gain,
        scp_max_iterations: spec.scp_max_iterations,
        scp_tolerance: spec.scp_tolerance,
        plan_points: spec.plan_points,
    };
    ControllerSetup::TubePlatoon(Box::new(setup))
}
