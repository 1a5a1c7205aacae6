//! The auxiliary backstepping law (5.18) and its Lyapunov function (5.10).
//!
//! `eta~ = eta - eta_ir`, `eta_d' = eta_ir' - Lambda eta~`, `nu_d = R^T eta_d'`,
//! `s = eta' - eta_d'`, and
//! `tau_a = M nu_d' + C(nu) nu_d + D(nu) nu_d - R^T K_p eta~ - R^T K_d s - tau_w_hat`,
//! `tau_w_hat = M R^T w_hat`. `V_i,2 = 1/2 eta~' K_p eta~ + 1/2 s' M* s`, `M* = R M R^T`, and
//! along the model `V_dot(tau) = (R^T s)'(tau + tau_w_hat - M nu_d' - C nu_d - D nu_d +
//! R^T K_p eta~) - eta~' K_p Lambda eta~ - s' D* s` (5.11), which is affine in `tau`: the
//! stability constraint (5.25e) `V_dot(tau) <= V_dot(tau_a)` is `g' tau <= g' tau_a` with
//! `g = R^T s`.

use crate::auv::{AuvParams, AuvState, Vec3};

use crate::setup::RefPoint;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub kp: Vec3,
    pub kd: Vec3,
    pub lambda: Vec3,
}

/// Everything the law computes at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxiliaryLaw {
    /// `tau_a` (5.18), not saturated.
    pub tau: Vec3,
    /// `g = R^T s`: `V_dot(tau) = g' tau + const`.
    pub gradient: Vec3,
    /// `V_dot` under `tau_a`, `V_dot(tau) = rate_at_aux + g' (tau - tau_a)`.
    pub rate_at_aux: f64,
    /// `V_i,2` at this instant.
    pub lyapunov: f64,
}

impl AuxiliaryLaw {
    pub fn rate(&self, tau: &Vec3) -> f64 {
        self.rate_at_aux + dot(&self.gradient, &sub(tau, &self.tau))
    }
}

pub fn rotate(psi: f64, v: &Vec3) -> Vec3 {
    let (s, c) = psi.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

pub fn rotate_back(psi: f64, v: &Vec3) -> Vec3 {
    rotate(-psi, v)
}

pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    std::array::from_fn(|i| a[i] - b[i])
}

fn mul(a: &Vec3, b: &Vec3) -> Vec3 {
    std::array::from_fn(|i| a[i] * b[i])
}

/// `S v` with `S = [0, -1, 0; 1, 0, 0; 0, 0, 0]` (`R' = r S R`).
fn skew(v: &Vec3) -> Vec3 {
    [-v[1], v[0], 0.0]
}

/// The law at state `x`, desired point `desired`, estimated current `w_hat` (earth frame).
pub fn auxiliary_law(
    model: &AuvParams,
    gains: &Gains,
    x: &AuvState,
    desired: &RefPoint,
    w_hat: &Vec3,
) -> AuxiliaryLaw {
    let psi = x[2];
    let nu = [x[3], x[4], x[5]];
    let m = model.inertia();
    let eta_err: Vec3 = std::array::from_fn(|i| x[i] - desired.eta[i]);
    let eta_dot = rotate(psi, &nu);
    let eta_d_dot: Vec3 =
        std::array::from_fn(|i| desired.eta_dot[i] - gains.lambda[i] * eta_err[i]);
    let nu_d = rotate_back(psi, &eta_d_dot);
    let s = sub(&eta_dot, &eta_d_dot);
    let eta_d_ddot: Vec3 = std::array::from_fn(|i| {
        desired.eta_ddot[i] - gains.lambda[i] * (eta_dot[i] - desired.eta_dot[i])
    });
    // d/dt (R^T eta_d') = -r R^T S eta_d' + R^T eta_d''.
    let turn = skew(&eta_d_dot);
    let nu_d_dot: Vec3 = {
        let a = rotate_back(psi, &turn);
        let b = rotate_back(psi, &eta_d_ddot);
        std::array::from_fn(|i| -nu[2] * a[i] + b[i])
    };
    let damping = model.damping(&nu);
    let coriolis = model.coriolis_times(&nu, &nu_d);
    let tau_w_hat = mul(&m, &rotate_back(psi, w_hat));
    let kp_err = rotate_back(psi, &mul(&gains.kp, &eta_err));
    let kd_s = rotate_back(psi, &mul(&gains.kd, &s));
    // The model terms of tau_a, M nu_d' + C nu_d + D nu_d.
    let model_terms: Vec3 =
        std::array::from_fn(|i| m[i] * nu_d_dot[i] + coriolis[i] + damping[i] * nu_d[i]);
    let tau: Vec3 = std::array::from_fn(|i| model_terms[i] - kp_err[i] - kd_s[i] - tau_w_hat[i]);
    let g = rotate_back(psi, &s);
    // s' D* s = (R^T s)' D (R^T s).
    let s_d_s: f64 = (0..3).map(|i| g[i] * damping[i] * g[i]).sum();
    let err_kp_lambda: f64 = (0..3)
        .map(|i| eta_err[i] * gains.kp[i] * gains.lambda[i] * eta_err[i])
        .sum();
    let bracket: Vec3 = std::array::from_fn(|i| tau[i] + tau_w_hat[i] - model_terms[i] + kp_err[i]);
    let rate_at_aux = dot(&g, &bracket) - err_kp_lambda - s_d_s;
    let lyapunov = 0.5 * dot(&eta_err, &mul(&gains.kp, &eta_err)) + 0.5 * dot(&g, &mul(&m, &g));
    AuxiliaryLaw {
        tau,
        gradient: g,
        rate_at_aux,
        lyapunov,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::auv::no_current;
    use crate::setup::reference_at;
    use crate::setup::SineReference;

    const REF: SineReference = SineReference {
        speed: 0.5,
        amplitude: 1.0,
        omega: 0.5,
        phase: std::f64::consts::FRAC_PI_2,
    };
    const GAINS: Gains = Gains {
        kp: [1.0; 3],
        kd: [1.0; 3],
        lambda: [1.0; 3],
    };

    #[test]
    fn rate_under_the_law_is_negative_and_matches_the_derivative() {
        // (5.11) under (5.18) with exact w: V_dot = -eta~' Kp Lambda eta~ - s' (D* + Kd*) s < 0.
        let model = AuvParams::FALCON;
        let x = [0.3, 1.8, 0.4, 0.45, 0.05, -0.1];
        let desired = reference_at(&REF, 2.0, [0.0, 1.0]);
        let law = auxiliary_law(&model, &GAINS, &x, &desired, &[0.0; 3]);
        assert!(law.rate_at_aux < 0.0, "{law:?}");
        // Finite-difference V along the nominal model under tau_a.
        let h = 1e-6;
        let next = model.integrate(&x, &law.tau, 2.0, h, 1, no_current);
        let desired_next = reference_at(&REF, 2.0 + h, [0.0, 1.0]);
        let v_next = auxiliary_law(&model, &GAINS, &next, &desired_next, &[0.0; 3]).lyapunov;
        let numeric = (v_next - law.lyapunov) / h;
        assert!(
            (numeric - law.rate_at_aux).abs() < 1e-3 * law.rate_at_aux.abs().max(1.0),
            "{numeric} vs {}",
            law.rate_at_aux
        );
    }

    #[test]
    fn the_law_stabilises_the_nominal_model() {
        let model = AuvParams::FALCON;
        let mut x = [-0.5, -0.5, 3.0 * std::f64::consts::FRAC_PI_4, 0.4, 0.0, 0.0];
        let offset = [0.0, -1.0];
        let dt = 0.1;
        let v0 = auxiliary_law(
            &model,
            &GAINS,
            &x,
            &reference_at(&REF, 0.0, offset),
            &[0.0; 3],
        )
        .lyapunov;
        for k in 0..300 {
            let t = f64::from(k) * dt;
            let law = auxiliary_law(
                &model,
                &GAINS,
                &x,
                &reference_at(&REF, t, offset),
                &[0.0; 3],
            );
            x = model.integrate(&x, &law.tau, t, dt, 10, no_current);
        }
        let end = reference_at(&REF, 30.0, offset);
        let v_end = auxiliary_law(&model, &GAINS, &x, &end, &[0.0; 3]).lyapunov;
        assert!(v_end < 1e-2 * v0, "V from {v0} to {v_end}");
        assert!((x[0] - end.eta[0]).abs() < 0.05 && (x[1] - end.eta[1]).abs() < 0.05);
    }
}
