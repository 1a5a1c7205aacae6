//! The 3-DOF AUV model of thesis Chapter 5, (5.1)-(5.3), and the ocean current (5.31).
//!
//! The plant integrates it as the true vessel ([`crate::model`]) and the agent's DLMPC predicts
//! with it (the nominal model, `w = 0`).
//!
//! State `x = (x, y, psi, u, v, r)`, input `tau = (X, Y, N)` in the body frame. The current
//! `w` is an earth-frame acceleration entering as `tau_w = M R(psi)^T w`, so
//! `nu' = M^-1 (tau - C(nu) nu - D(nu) nu) + R(psi)^T w`.

use models::integrate::{rk4, Stage};
use serde::{Deserialize, Serialize};

pub type AuvState = [f64; 6];
pub type Vec3 = [f64; 3];

/// How a sampling period is integrated, by the plant (`[model] integrator`) or by the
/// predictions (`[controller] model_integrator`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classic fourth-order Runge-Kutta at each sub-step.
    #[default]
    Rk4,
    /// Explicit Euler at each sub-step, `x+ = x + h f(t, x)`: what the book companion code
    /// (MPC4AMVs, `AUV.dynamics_discrete`) uses for its plant and its predictions, at one
    /// sub-step of the sampling period.
    Euler,
}

/// Falcon AUV parameters (thesis Section 5.4.1, from \[129\]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AuvParams {
    /// Rigid-body mass `m` (kg) and yaw inertia `I_z` (kg m^2).
    pub mass: f64,
    pub inertia_z: f64,
    /// Added-mass derivatives `X_u', Y_v', N_r'` (negative numbers as printed).
    pub added_mass: Vec3,
    /// Linear damping `X_u, Y_v, N_r`.
    pub linear_damping: Vec3,
    /// Quadratic damping `D_u, D_v, D_r` (multiplied by `|u|, |v|, |r|`).
    pub quadratic_damping: Vec3,
}

impl AuvParams {
    /// The values printed in Section 5.4.1.
    pub const FALCON: Self = Self {
        mass: 116.0,
        inertia_z: 13.1,
        added_mass: [-167.6, -477.2, -15.9],
        linear_damping: [26.9, 35.8, 3.5],
        quadratic_damping: [241.3, 503.8, 76.9],
    };

    /// `M = diag(m - X_u', m - Y_v', I_z - N_r')`.
    pub fn inertia(&self) -> Vec3 {
        [
            self.mass - self.added_mass[0],
            self.mass - self.added_mass[1],
            self.inertia_z - self.added_mass[2],
        ]
    }

    /// `D(nu) = diag(X_u + D_u |u|, Y_v + D_v |v|, N_r + D_r |r|)`.
    pub fn damping(&self, nu: &Vec3) -> Vec3 {
        std::array::from_fn(|i| self.linear_damping[i] + self.quadratic_damping[i] * nu[i].abs())
    }

    /// `C(nu) nu` with `C = [0, 0, -M_y v; 0, 0, M_x u; M_y v, -M_x u, 0]`.
    pub fn coriolis_times(&self, nu: &Vec3, times: &Vec3) -> Vec3 {
        let [mx, my, _] = self.inertia();
        let (u, v) = (nu[0], nu[1]);
        [
            -my * v * times[2],
            mx * u * times[2],
            my * v * times[0] - mx * u * times[1],
        ]
    }

    /// `dx/dt = f(x, tau, w)` of (5.3).
    pub fn derivative(&self, x: &AuvState, tau: &Vec3, w: &Vec3) -> AuvState {
        let (c, s) = (x[2].cos(), x[2].sin());
        let nu = [x[3], x[4], x[5]];
        let m = self.inertia();
        let d = self.damping(&nu);
        let cnu = self.coriolis_times(&nu, &nu);
        // R^T w: the current seen in the body frame.
        let w_body = [c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2]];
        [
            c * nu[0] - s * nu[1],
            s * nu[0] + c * nu[1],
            nu[2],
            (tau[0] - cnu[0] - d[0] * nu[0]) / m[0] + w_body[0],
            (tau[1] - cnu[1] - d[1] * nu[1]) / m[1] + w_body[1],
            (tau[2] - cnu[2] - d[2] * nu[2]) / m[2] + w_body[2],
        ]
    }

    /// Integrates over `dt` with `substeps` classic RK4 steps, `tau` held; `current(t, x)` gives
    /// the current at each stage (zero for the nominal model).
    pub fn integrate(
        &self,
        x: &AuvState,
        tau: &Vec3,
        t0: f64,
        dt: f64,
        substeps: u32,
        current: impl Fn(f64, &AuvState) -> Vec3,
    ) -> AuvState {
        let derivative = |stage: Stage, x: &AuvState| self.derivative(x, tau, &current(stage.t, x));
        rk4(derivative, x, (t0, dt), substeps)
    }

    /// Like [`Self::integrate`], with the integrator chosen: RK4 is exactly
    /// [`Self::integrate`]; Euler takes `substeps` explicit Euler steps, the current evaluated
    /// at each step's start.
    pub fn advance(
        &self,
        integrator: Integrator,
        x: &AuvState,
        tau: &Vec3,
        (t0, dt): (f64, f64),
        substeps: u32,
        current: impl Fn(f64, &AuvState) -> Vec3,
    ) -> AuvState {
        match integrator {
            Integrator::Rk4 => self.integrate(x, tau, t0, dt, substeps, current),
            Integrator::Euler => {
                let substeps = substeps.max(1);
                let h = dt / f64::from(substeps);
                let mut state = *x;
                for k in 0..substeps {
                    let t = t0 + h * f64::from(k);
                    let f = self.derivative(&state, tau, &current(t, &state));
                    state = std::array::from_fn(|i| state[i] + h * f[i]);
                }
                state
            }
        }
    }
}

/// An angle mapped to (-pi, pi]: heading errors are compared modulo a turn.
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let a = (angle + PI).rem_euclid(TAU) - PI;
    if a <= -PI {
        a + TAU
    } else {
        a
    }
}

/// The ocean current of thesis (5.31) at time `t` (s) and state `x`, earth frame.
pub fn ocean_current_5_31(t: f64, x: &AuvState) -> Vec3 {
    let (u, v, r) = (x[3], x[4], x[5]);
    [
        0.5 * v.powi(3) + 0.3 * (0.7 * t).sin(),
        0.6 * u * r + 0.3 * u + 0.2 * (0.6 * t).sin(),
        -0.5 * v * v - u * r - 0.2 * (0.9 * t).sin(),
    ]
}

/// No current: the nominal model of the predictions (5.25b).
pub fn no_current(_t: f64, _x: &AuvState) -> Vec3 {
    [0.0; 3]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falcon_inertia_is_as_printed() {
        assert_eq!(AuvParams::FALCON.inertia(), [283.6, 593.2, 29.0]);
    }

    #[test]
    fn surge_decays_and_coriolis_does_no_work() {
        let p = AuvParams::FALCON;
        let x = [0.0, 0.0, 0.0, 0.4, 0.1, 0.2];
        let next = p.integrate(&x, &[0.0; 3], 0.0, 0.1, 10, no_current);
        assert!(next[3] < 0.4 && next[3] > 0.3, "{next:?}");
        // nu' C(nu) nu = 0 (property P-2).
        let nu = [0.4, 0.1, 0.2];
        let c = p.coriolis_times(&nu, &nu);
        assert!((nu[0] * c[0] + nu[1] * c[1] + nu[2] * c[2]).abs() < 1e-12);
    }

    /// One Euler step is `x + dt f(x)` exactly, as the companion code's `dynamics_discrete`
    /// computes it: `u' = (M_y/M_x) v r - (X_u/M_x) u - (D_u/M_x) u|u| + F_u/M_x`, etc.
    #[test]
    fn one_euler_step_is_the_companion_codes_discrete_model() {
        let p = AuvParams::FALCON;
        let x = [
            -0.5,
            -0.5,
            3.0 * std::f64::consts::FRAC_PI_4,
            0.6,
            0.1,
            -0.2,
        ];
        let tau = [100.0, -50.0, 5.0];
        let next = p.advance(Integrator::Euler, &x, &tau, (0.0, 0.1), 1, no_current);
        let [mx, my, mpsi] = p.inertia();
        let (u, v, r) = (x[3], x[4], x[5]);
        let by_hand = [
            x[0] + 0.1 * (u * x[2].cos() - v * x[2].sin()),
            x[1] + 0.1 * (u * x[2].sin() + v * x[2].cos()),
            x[2] + 0.1 * r,
            u + 0.1 * (my / mx * v * r - 26.9 / mx * u - 241.3 / mx * u * u.abs() + tau[0] / mx),
            v + 0.1 * (-mx / my * u * r - 35.8 / my * v - 503.8 / my * v * v.abs() + tau[1] / my),
            r + 0.1
                * ((mx - my) / mpsi * u * v - 3.5 / mpsi * r - 76.9 / mpsi * r * r.abs()
                    + tau[2] / mpsi),
        ];
        for i in 0..6 {
            assert!(
                (next[i] - by_hand[i]).abs() < 1e-12,
                "{i}: {next:?} vs {by_hand:?}"
            );
        }
        let rk4 = p.advance(Integrator::Rk4, &x, &tau, (0.0, 0.1), 1, no_current);
        assert_eq!(rk4, p.integrate(&x, &tau, 0.0, 0.1, 1, no_current));
        assert!(
            (rk4[3] - next[3]).abs() > 1e-6,
            "the two integrators differ"
        );
    }

    #[test]
    fn current_enters_as_earth_frame_acceleration() {
        // At rest with psi = pi/2 a current along earth x accelerates the vessel along -body v.
        let p = AuvParams::FALCON;
        let x = [0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0];
        let f = p.derivative(&x, &[0.0; 3], &[1.0, 0.0, 0.0]);
        assert!(f[3].abs() < 1e-12 && (f[4] + 1.0).abs() < 1e-12, "{f:?}");
    }
}
