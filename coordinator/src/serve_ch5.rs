//! Chapter 5 parts of the setups: the AUV model and the DLMPC controller.

use msgs::auv::AuvParams;
use msgs::dlmpc::{DlmpcMode, DlmpcSetup, FormationOffset, SineReference};
use msgs::{IdError, VesselId};
use scenario::{AuvModelSpec, DlmpcModeSpec, DlmpcSpec, Scenario};

pub fn auv_params(spec: &AuvModelSpec) -> AuvParams {
    AuvParams {
        mass: spec.mass,
        inertia_z: spec.inertia_z,
        added_mass: spec.added_mass,
        linear_damping: spec.linear_damping,
        quadratic_damping: spec.quadratic_damping,
    }
}

pub fn dlmpc_setup(
    scenario: &Scenario,
    spec: &DlmpcSpec,
    broadcast_extension: u32,
) -> Result<DlmpcSetup, IdError> {
    let model = match &scenario.model {
        scenario::ModelSpec::Auv3Dof { params, .. } => auv_params(params),
        // Validation pairs the DLMPC with the AUV model; the printed Falcon is the only other
        // meaningful value.
        _ => AuvParams::FALCON,
    };
    let formation = spec
        .formation
        .iter()
        .map(|&(id, offset)| {
            Ok(FormationOffset {
                vessel: VesselId::new(u64::from(id))?,
                offset,
            })
        })
        .collect::<Result<_, IdError>>()?;
    Ok(DlmpcSetup {
        model,
        model_substeps: spec.model_substeps,
        mode: match spec.mode {
            DlmpcModeSpec::Mpc => DlmpcMode::Mpc,
            DlmpcModeSpec::Auxiliary => DlmpcMode::Auxiliary,
        },
        use_observer: spec.use_observer,
        collision_avoidance: spec.collision_avoidance,
        horizon: spec.horizon as u32,
        tau_max: scenario.input_bound_inf,
        reference: SineReference {
            speed: spec.reference.speed,
            amplitude: spec.reference.amplitude,
            omega: spec.reference.omega,
            phase: spec.reference.phase,
        },
        formation,
        weight_formation: spec.weight_formation,
        weight_tracking: spec.weight_tracking,
        weight_input: spec.weight_input,
        collision_gamma: spec.collision_gamma,
        collision_smoothness: spec.collision_smoothness,
        safety_radius: spec.safety_radius,
        gain_kp: spec.gain_kp,
        gain_kd: spec.gain_kd,
        gain_lambda: spec.gain_lambda,
        observer_gains: spec.observer_gains,
        observer_substeps: spec.observer_substeps,
        scp_max_iterations: spec.scp_max_iterations,
        broadcast_extension,
    })
}
