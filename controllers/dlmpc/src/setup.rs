//! One agent's problem in a Chapter 5 scenario: DLMPC formation tracking of AUVs (problem
//! (5.25)), the auxiliary backstepping law (5.18) and the ESO (5.14); and the virtual leader
//! (5.30) every agent and the metrics compute from time.

use msgs::VesselId;

use crate::auv::{AuvParams, Integrator, Vec3};
pub use crate::params::{AssumedTrajectory, DlmpcMode, SineReference};

/// `p_i - p_r -> d_ir` for one vessel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationOffset {
    pub vessel: VesselId,
    pub offset: [f64; 2],
}

/// Built by [`crate::problem`] from the section, the fleet's model and the agent's setup.
#[derive(Debug, Clone, PartialEq)]
pub struct DlmpcSetup {
    pub model: AuvParams,
    /// Sub-steps of the predictions per sampling period and how each is integrated.
    pub model_substeps: u32,
    pub model_integrator: Integrator,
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
    /// The state weights at the last predicted state.
    pub weight_formation_terminal: [f64; 6],
    pub weight_tracking_terminal: [f64; 6],
    /// Whether the collision cost is charged at the last predicted state too.
    pub collision_at_terminal: bool,
    pub assumed_trajectory: AssumedTrajectory,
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

// ---- the virtual leader (5.30) and its augmentation (Section 5.2.2) ----
// Computed from time: every AUV knows it (node 0 is in every N_i); the coordinator uses the
// same code for the tracking errors.

/// The desired trajectory of one AUV at one instant: `eta_ir = eta_r + (d_ir, 0)` and its
/// derivatives, and the reference velocity `nu_r = (u_r, v_r = 0, r_r)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefPoint {
    pub eta: Vec3,
    pub eta_dot: Vec3,
    pub eta_ddot: Vec3,
    pub nu: Vec3,
}

/// `x_r = speed t`, `y_r = amplitude sin(omega t + phase)`; with `speed > 0` the path never
/// stops, so `psi_r = atan2(y_r', x_r')` and `r_r` are smooth (Assumption 5.2).
pub fn reference_at(reference: &SineReference, t: f64, offset: [f64; 2]) -> RefPoint {
    let SineReference {
        speed,
        amplitude,
        omega,
        phase,
    } = *reference;
    let angle = omega * t + phase;
    let (sin, cos) = angle.sin_cos();
    let (x, y) = (speed * t, amplitude * sin);
    let (xd, yd) = (speed, amplitude * omega * cos);
    let (xdd, ydd) = (0.0, -amplitude * omega * omega * sin);
    let (xddd, yddd) = (0.0, -amplitude * omega.powi(3) * cos);
    let speed_sq = xd * xd + yd * yd;
    let turn = xd * ydd - yd * xdd;
    let r = turn / speed_sq;
    let turn_dot = xd * yddd - yd * xddd;
    let speed_sq_dot = 2.0 * (xd * xdd + yd * ydd);
    let r_dot = (turn_dot * speed_sq - turn * speed_sq_dot) / (speed_sq * speed_sq);
    RefPoint {
        eta: [x + offset[0], y + offset[1], yd.atan2(xd)],
        eta_dot: [xd, yd, r],
        eta_ddot: [xdd, ydd, r_dot],
        nu: [speed_sq.sqrt(), 0.0, r],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS: SineReference = SineReference {
        speed: 0.5,
        amplitude: 1.0,
        omega: 0.5,
        phase: std::f64::consts::FRAC_PI_2,
    };

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-5;
        for t in [0.0, 1.3, 4.0, 11.7] {
            let (a, b, c) = (
                reference_at(&THESIS, t - h, [0.0, 1.0]),
                reference_at(&THESIS, t, [0.0, 1.0]),
                reference_at(&THESIS, t + h, [0.0, 1.0]),
            );
            for i in 0..3 {
                let d = (c.eta[i] - a.eta[i]) / (2.0 * h);
                assert!((d - b.eta_dot[i]).abs() < 1e-6, "t={t} i={i}");
                let dd = (c.eta_dot[i] - a.eta_dot[i]) / (2.0 * h);
                assert!((dd - b.eta_ddot[i]).abs() < 1e-6, "t={t} i={i}");
            }
        }
        let start = reference_at(&THESIS, 0.0, [-1.0, 0.0]);
        assert!((start.eta[0] + 1.0).abs() < 1e-12 && (start.eta[1] - 1.0).abs() < 1e-12);
        assert!(start.eta[2].abs() < 1e-12);
        assert_eq!(start.nu[0], 0.5);
    }
}
