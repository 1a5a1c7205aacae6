//! The one integrator of continuous vessel models: classic fourth-order Runge-Kutta, at a
//! sub-step of the sampling period, the input and disturbance held (zero-order hold).

use nalgebra::DVector;

/// One classic Runge-Kutta step of `dx/dt = f(x)` over `h`.
pub fn rk4_step(
    f: impl Fn(&DVector<f64>) -> DVector<f64>,
    x: &DVector<f64>,
    h: f64,
) -> DVector<f64> {
    let k1 = f(x);
    let k2 = f(&(x + &k1 * (h / 2.0)));
    let k3 = f(&(x + &k2 * (h / 2.0)));
    let k4 = f(&(x + &k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// `substeps` RK4 steps of `dx/dt = f(x)` over `dt` (at least one).
pub fn rk4(
    f: impl Fn(&DVector<f64>) -> DVector<f64>,
    x: &DVector<f64>,
    dt: f64,
    substeps: u32,
) -> DVector<f64> {
    let substeps = substeps.max(1);
    let h = dt / f64::from(substeps);
    let mut state = x.clone();
    for _ in 0..substeps {
        state = rk4_step(&f, &state, h);
    }
    state
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_matches_the_exponential() {
        // dx/dt = -x: x(1) = e^-1; RK4 with 10 sub-steps is accurate to ~1e-7.
        let next = rk4(|x| -x, &DVector::from_element(1, 1.0), 1.0, 10);
        assert!((next[0] - (-1.0f64).exp()).abs() < 1e-6, "{}", next[0]);
    }
}
