//! One predicted stage of problem (5.25): the residuals the costs (5.24) weigh and the
//! Jacobians of one sampling period of the nominal model that the SCP linearises with.

use crate::auv::{wrap_angle, AuvState, Vec3};
use nalgebra::{Matrix6, SMatrix};

use super::scp::ScpConfig;

pub fn quad(residual: &[f64; 6], w: &[f64; 6]) -> f64 {
    (0..6).map(|i| w[i] * residual[i] * residual[i]).sum()
}

/// `x_i - x_ir`, heading difference wrapped to (-pi, pi].
pub fn tracking_residual(x: &AuvState, reference: &AuvState) -> [f64; 6] {
    let mut r: [f64; 6] = std::array::from_fn(|i| x[i] - reference[i]);
    r[2] = wrap_angle(r[2]);
    r
}

/// `x_i - x_j^a - (d_ij, 0)`, heading difference wrapped.
pub fn formation_residual(x: &AuvState, xj: &AuvState, offset: [f64; 2]) -> [f64; 6] {
    let mut r: [f64; 6] = std::array::from_fn(|i| x[i] - xj[i]);
    r[0] -= offset[0];
    r[1] -= offset[1];
    r[2] = wrap_angle(r[2]);
    r
}

/// Forward-difference Jacobians of one sampling period of the nominal model.
pub fn jacobians(c: &ScpConfig, x: &AuvState, tau: &Vec3) -> (Matrix6<f64>, SMatrix<f64, 6, 3>) {
    let step = |x: &AuvState, tau: &Vec3| c.predict(x, tau);
    let base = step(x, tau);
    let mut a = Matrix6::zeros();
    for j in 0..6 {
        let h = 1e-6 * (1.0 + x[j].abs());
        let mut xp = *x;
        xp[j] += h;
        let f = step(&xp, tau);
        for i in 0..6 {
            a[(i, j)] = (f[i] - base[i]) / h;
        }
    }
    let mut b = SMatrix::<f64, 6, 3>::zeros();
    for j in 0..3 {
        let h = 1e-3 * (1.0 + tau[j].abs());
        let mut tp = *tau;
        tp[j] += h;
        let f = step(x, &tp);
        for i in 0..6 {
            b[(i, j)] = (f[i] - base[i]) / h;
        }
    }
    (a, b)
}
