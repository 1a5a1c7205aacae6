//! The extended state observer (5.14), discretised on the sampled measurements (THESIS-NOTES
//! note 8).
//!
//! With `mu = R(psi) nu`, the model reads `eta' = mu`, `mu' = R M^-1 tau + phi(eta, mu) + w`;
//! the ESO is `eta_hat' = mu_hat + K1 e1`, `mu_hat' = R M^-1 tau + phi + K2 e1 + w_hat`,
//! `w_hat' = K3 e1`, `e1 = eta - eta_hat`. The agent measures the state only every
//! `delta`: at `t_k` it integrates the observer over `[t_{k-1}, t_k]` with `observer_substeps`
//! RK4 steps, the input applied over that period held, and the measurement (which enters
//! through `e1` and `phi`) interpolated linearly between `x(t_{k-1})` and `x(t_k)`. So the
//! estimate used at `t_k` has seen `x(t_k)`.

use crate::auv::{AuvParams, AuvState, Vec3};

use super::backstepping::rotate;

#[derive(Debug, Clone, PartialEq)]
pub struct Observer {
    gains: Vec3,
    substeps: u32,
    /// `(eta_hat, mu_hat, w_hat)`.
    estimate: [f64; 9],
    last: Option<(AuvState, Vec3)>,
}

impl Observer {
    pub fn new(gains: Vec3, substeps: u32) -> Self {
        Self {
            gains,
            substeps: substeps.max(1),
            estimate: [0.0; 9],
            last: None,
        }
    }

    /// The current estimate `w_hat` (earth frame).
    pub fn current(&self) -> Vec3 {
        [self.estimate[6], self.estimate[7], self.estimate[8]]
    }

    /// The estimate `eta_hat = (x, y, psi)`.
    pub fn position(&self) -> Vec3 {
        [self.estimate[0], self.estimate[1], self.estimate[2]]
    }

    /// Takes the measurement at `t_k`; `applied` is the input held over `[t_{k-1}, t_k]`.
    /// The first call initialises `eta_hat = eta`, `mu_hat = R nu`, `w_hat = 0`.
    pub fn update(&mut self, model: &AuvParams, measured: &AuvState, dt: f64) {
        let Some((previous, applied)) = self.last else {
            let mu = rotate(measured[2], &[measured[3], measured[4], measured[5]]);
            self.estimate = [
                measured[0],
                measured[1],
                measured[2],
                mu[0],
                mu[1],
                mu[2],
                0.0,
                0.0,
                0.0,
            ];
            return;
        };
        let h = dt / f64::from(self.substeps);
        let at = |fraction: f64| -> AuvState {
            std::array::from_fn(|i| previous[i] + fraction * (measured[i] - previous[i]))
        };
        let rate = |z: &[f64; 9], fraction: f64| self.rate(model, z, &at(fraction), &applied);
        let mut z = self.estimate;
        for k in 0..self.substeps {
            let f0 = f64::from(k) / f64::from(self.substeps);
            let fh = (f64::from(k) + 0.5) / f64::from(self.substeps);
            let f1 = (f64::from(k) + 1.0) / f64::from(self.substeps);
            let k1 = rate(&z, f0);
            let k2 = rate(&step(&z, h / 2.0, &k1), fh);
            let k3 = rate(&step(&z, h / 2.0, &k2), fh);
            let k4 = rate(&step(&z, h, &k3), f1);
            z = std::array::from_fn(|i| {
                z[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        self.estimate = z;
    }

    /// Remembers the input applied from now on, for the next update.
    pub fn applied(&mut self, measured: &AuvState, input: &Vec3) {
        self.last = Some((*measured, *input));
    }

    fn rate(&self, model: &AuvParams, z: &[f64; 9], x: &AuvState, tau: &Vec3) -> [f64; 9] {
        // R M^-1 tau + phi(eta, mu) is mu' of the nominal model: d/dt (R nu) = r S R nu + R nu'.
        let f = model.derivative(x, tau, &[0.0; 3]);
        let nu_dot = rotate(x[2], &[f[3], f[4], f[5]]);
        let (mu_x, mu_y) = (f[0], f[1]);
        let known = [-x[5] * mu_y + nu_dot[0], x[5] * mu_x + nu_dot[1], nu_dot[2]];
        let [k1, k2, k3] = self.gains;
        let e1: Vec3 = std::array::from_fn(|i| x[i] - z[i]);
        std::array::from_fn(|i| match i {
            0..=2 => z[3 + i] + k1 * e1[i],
            3..=5 => known[i - 3] + k2 * e1[i - 3] + z[6 + i - 3],
            _ => k3 * e1[i - 6],
        })
    }
}

fn step(z: &[f64; 9], h: f64, k: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|i| z[i] + h * k[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_system_is_hurwitz_for_the_printed_gains() {
        // Per axis: s^3 + k1 s^2 + k2 s + k3, Routh-Hurwitz: k1 k2 > k3 (note 8).
        let [k1, k2, k3] = [5.0, 6.0, 8.0];
        assert!(k1 > 0.0 && k3 > 0.0 && k1 * k2 > k3);
    }

    #[test]
    fn estimate_converges_to_a_constant_current() {
        let model = AuvParams::FALCON;
        let w = [0.2, -0.1, 0.05];
        let mut x = [0.0, 0.0, 0.3, 0.4, 0.0, 0.0];
        let mut observer = Observer::new([5.0, 6.0, 8.0], 10);
        let tau = [60.0, 10.0, 0.5];
        let dt = 0.1;
        for k in 0..150 {
            observer.update(&model, &x, dt);
            observer.applied(&x, &tau);
            x = model.integrate(&x, &tau, f64::from(k) * dt, dt, 10, |_, _| w);
        }
        observer.update(&model, &x, dt);
        let estimate = observer.current();
        for i in 0..3 {
            assert!((estimate[i] - w[i]).abs() < 5e-3, "{estimate:?} vs {w:?}");
        }
    }
}
