//! The one integrator of continuous vessel models: classic fourth-order Runge-Kutta at a
//! sub-step of the sampling period. The plant integrates the truth with it and the agents
//! predict with it; a state is a fixed-size array (the kinds' small models, no allocation)
//! or a vector (models sized by the scenario).

use nalgebra::DVector;

/// Where in a step the derivative is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    /// The stage's time: `t`, `t + h/2`, `t + h/2`, `t + h`.
    pub t: f64,
    /// Its multiplicity in the step's slope `k1 + 2 k2 + 2 k3 + k4` (1, 2, 2, 1), so that a
    /// quantity evaluated at every stage (an input) can be averaged over the step as RK4 does.
    pub weight: f64,
}

/// A state RK4 can step: `x + a k` and `x + h/6 (k1 + 2 k2 + 2 k3 + k4)`, component-wise in
/// that order, so that every state type gives the same bits.
pub trait OdeState: Sized {
    fn shifted(&self, a: f64, k: &Self) -> Self;
    fn advanced(&self, h: f64, k: [&Self; 4]) -> Self;
}

fn advanced_component(x: f64, h: f64, k: [f64; 4]) -> f64 {
    x + h / 6.0 * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
}

impl<const N: usize> OdeState for [f64; N] {
    fn shifted(&self, a: f64, k: &Self) -> Self {
        std::array::from_fn(|i| self[i] + a * k[i])
    }

    fn advanced(&self, h: f64, k: [&Self; 4]) -> Self {
        std::array::from_fn(|i| advanced_component(self[i], h, k.map(|k| k[i])))
    }
}

impl OdeState for Vec<f64> {
    fn shifted(&self, a: f64, k: &Self) -> Self {
        self.iter().zip(k).map(|(x, k)| x + a * k).collect()
    }

    fn advanced(&self, h: f64, k: [&Self; 4]) -> Self {
        (0..self.len())
            .map(|i| advanced_component(self[i], h, k.map(|k| k[i])))
            .collect()
    }
}

impl OdeState for DVector<f64> {
    fn shifted(&self, a: f64, k: &Self) -> Self {
        self.zip_map(k, |x, k| x + a * k)
    }

    fn advanced(&self, h: f64, k: [&Self; 4]) -> Self {
        DVector::from_fn(self.len(), |i, _| {
            advanced_component(self[i], h, k.map(|k| k[i]))
        })
    }
}

/// One classic Runge-Kutta step of `dx/dt = f(stage, x)` from `(t, x)` over `h`.
pub fn rk4_step<S: OdeState>(f: &mut impl FnMut(Stage, &S) -> S, t: f64, x: &S, h: f64) -> S {
    let stage = |t, weight| Stage { t, weight };
    let k1 = f(stage(t, 1.0), x);
    let k2 = f(stage(t + h / 2.0, 2.0), &x.shifted(h / 2.0, &k1));
    let k3 = f(stage(t + h / 2.0, 2.0), &x.shifted(h / 2.0, &k2));
    let k4 = f(stage(t + h, 1.0), &x.shifted(h, &k3));
    x.advanced(h, [&k1, &k2, &k3, &k4])
}

/// `substeps` RK4 steps (at least one) of `dx/dt = f(stage, x)` over `[t0, t0 + dt]`, calling
/// `visit(k, x)` at every sub-step grid point `k = 0..=substeps`.
pub fn rk4_visiting<S: OdeState + Clone>(
    mut f: impl FnMut(Stage, &S) -> S,
    x: &S,
    (t0, dt): (f64, f64),
    substeps: u32,
    mut visit: impl FnMut(usize, &S),
) -> S {
    let substeps = substeps.max(1);
    let h = dt / f64::from(substeps);
    let mut state = x.clone();
    visit(0, &state);
    for k in 0..substeps {
        state = rk4_step(&mut f, t0 + h * f64::from(k), &state, h);
        visit(k as usize + 1, &state);
    }
    state
}

/// `substeps` RK4 steps (at least one) of `dx/dt = f(stage, x)` over `[t0, t0 + dt]`.
pub fn rk4<S: OdeState + Clone>(
    f: impl FnMut(Stage, &S) -> S,
    x: &S,
    span: (f64, f64),
    substeps: u32,
) -> S {
    rk4_visiting(f, x, span, substeps, |_, _| {})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_matches_the_exponential() {
        // dx/dt = -x: x(1) = e^-1; RK4 with 10 sub-steps is accurate to ~1e-7.
        let next = rk4(
            |_, x: &DVector<f64>| -x,
            &DVector::from_element(1, 1.0),
            (0.0, 1.0),
            10,
        );
        assert!((next[0] - (-1.0f64).exp()).abs() < 1e-6, "{}", next[0]);
    }

    #[test]
    fn every_state_type_gives_the_same_bits() {
        // dx/dt = (x1, -x0 + sin t): time-varying, so the stages' times matter too.
        let f = |s: Stage, x: &[f64]| vec![x[1], -x[0] + s.t.sin()];
        let x0 = [0.3, -1.7];
        let span = (0.25, 0.1);
        let array = rk4(
            |s, x: &[f64; 2]| <[f64; 2]>::try_from(f(s, x)).unwrap_or_default(),
            &x0,
            span,
            7,
        );
        let vec = rk4(|s, x: &Vec<f64>| f(s, x), &x0.to_vec(), span, 7);
        let dvector = rk4(
            |s, x: &DVector<f64>| DVector::from_vec(f(s, x.as_slice())),
            &DVector::from_row_slice(&x0),
            span,
            7,
        );
        assert_eq!(array.to_vec(), vec);
        assert_eq!(dvector.as_slice(), vec.as_slice());
    }

    #[test]
    fn the_stage_weights_average_a_constant_and_a_line_exactly() {
        // Integrating u(t) = 3 + 2t with the stages' weights is Simpson's rule: exact.
        let mut sum = 0.0;
        let h = 0.5;
        rk4_step(
            &mut |s: Stage, x: &[f64; 1]| {
                sum += s.weight * h / 6.0 * (3.0 + 2.0 * s.t);
                *x
            },
            1.0,
            &[0.0],
            h,
        );
        assert!(
            (sum - (3.0 * h + (1.5f64.powi(2) - 1.0))).abs() < 1e-15,
            "{sum}"
        );
    }
}
