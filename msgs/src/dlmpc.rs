//! The agent's part of a Chapter 5 scenario: DLMPC formation tracking of AUVs (problem (5.25)),
//! the auxiliary backstepping law (5.18) and the ESO (5.14).

use serde::{Deserialize, Serialize};

use crate::auv::{AuvParams, Vec3};
use crate::codec::{check_finite, ValidationError};
use crate::ids::VesselId;

/// What computes the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DlmpcMode {
    /// Problem (5.25) by sequential convex programming.
    Mpc,
    /// The auxiliary law (5.18) alone.
    Auxiliary,
}

/// The virtual leader (5.30): `x_r = speed t`, `y_r = amplitude sin(omega t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SineReference {
    pub speed: f64,
    pub amplitude: f64,
    pub omega: f64,
    pub phase: f64,
}

/// `p_i - p_r -> d_ir` for one vessel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FormationOffset {
    pub vessel: VesselId,
    pub offset: [f64; 2],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DlmpcSetup {
    pub model: AuvParams,
    /// RK4 sub-steps of the predictions per sampling period.
    pub model_substeps: u32,
    pub mode: DlmpcMode,
    /// With the ESO, the auxiliary law subtracts the estimated current; without, it uses zero.
    pub use_observer: bool,
    /// Whether the collision cost (5.23) is in the objective.
    pub collision_avoidance: bool,
    /// Prediction horizon in sampling periods (`T = N delta`).
    pub horizon: u32,
    pub tau_max: f64,
    pub reference: SineReference,
    /// Every vessel's formation offset (an agent needs its neighbours' for `d_ij`).
    pub formation: Vec<FormationOffset>,
    /// Diagonals of `Q_i` (formation), `Q'_i` (tracking), `R_i` (input).
    pub weight_formation: [f64; 6],
    pub weight_tracking: [f64; 6],
    pub weight_input: Vec3,
    /// Collision cost (5.23): `Gamma`, smoothness `k_i`, safety radius `R`.
    pub collision_gamma: f64,
    pub collision_smoothness: f64,
    pub safety_radius: f64,
    /// Backstepping gains: diagonals of `K_p`, `K_d`, `Lambda`.
    pub gain_kp: Vec3,
    pub gain_kd: Vec3,
    pub gain_lambda: Vec3,
    /// ESO gains `k1, k2, k3` and its sub-steps per sampling period.
    pub observer_gains: Vec3,
    pub observer_substeps: u32,
    pub scp_max_iterations: u32,
    /// Extra predicted states broadcast beyond the horizon (largest outgoing link delay).
    pub broadcast_extension: u32,
}

impl DlmpcSetup {
    pub(crate) fn check(&self, n: usize, m: usize) -> Result<(), ValidationError> {
        if (n, m) != (6, 3) {
            return Err(ValidationError::new(
                "controller",
                "DLMPC needs n = 6, m = 3",
            ));
        }
        self.model.check()?;
        let r = &self.reference;
        let mut all = vec![
            self.tau_max,
            r.speed,
            r.amplitude,
            r.omega,
            r.phase,
            self.collision_gamma,
            self.collision_smoothness,
            self.safety_radius,
        ];
        all.extend(self.weight_formation);
        all.extend(self.weight_tracking);
        all.extend(self.weight_input);
        all.extend(self.gain_kp);
        all.extend(self.gain_kd);
        all.extend(self.gain_lambda);
        all.extend(self.observer_gains);
        all.extend(self.formation.iter().flat_map(|f| f.offset));
        check_finite("controller.dlmpc", &all)?;
        if self.horizon == 0 || self.tau_max <= 0.0 {
            return Err(ValidationError::new(
                "controller",
                "horizon and tau_max must be positive",
            ));
        }
        Ok(())
    }
}
