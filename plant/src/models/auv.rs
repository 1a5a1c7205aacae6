//! The Chapter 5 AUV (thesis (5.1)-(5.3)) as the plant integrates it.
//!
//! The model itself is `msgs::auv` (the agent predicts with the same code); here are the
//! plant's choices: the ocean current (5.31) is evaluated at every RK4 stage from the stage's
//! time and state (it depends on `u, v, r`), and a state outside [`DIVERGENCE`] ends the run.

use msgs::auv::{no_current, ocean_current_5_31, AuvParams, AuvState, Vec3};
use nalgebra::DVector;

/// Bounds beyond which an AUV run is declared diverged. The Falcon cruises below 1 m/s; ten
/// times that, a kilometre from the origin, or a yaw rate of 10 rad/s is no formation tracking
/// any more, and well before the numbers can overflow.
#[derive(Debug, Clone, Copy)]
pub struct DivergenceBound {
    pub position_m: f64,
    pub speed_m_s: f64,
    pub yaw_rate_rad_s: f64,
    pub heading_rad: f64,
}

pub const DIVERGENCE: DivergenceBound = DivergenceBound {
    position_m: 1.0e3,
    speed_m_s: 10.0,
    yaw_rate_rad_s: 10.0,
    heading_rad: 1.0e3,
};

pub fn diverged(x: &DVector<f64>) -> bool {
    let b = &DIVERGENCE;
    let limits = [
        b.position_m,
        b.position_m,
        b.heading_rad,
        b.speed_m_s,
        b.speed_m_s,
        b.yaw_rate_rad_s,
    ];
    x.len() != 6
        || x.iter()
            .zip(limits)
            .any(|(v, limit)| !v.is_finite() || v.abs() > limit)
}

/// One tick of the AUV; returns the next state and the current at the tick's start (logged).
pub fn step(
    params: &AuvParams,
    substeps: u32,
    x: &DVector<f64>,
    tau: &DVector<f64>,
    time_s: f64,
    dt: f64,
    with_current: bool,
) -> (DVector<f64>, DVector<f64>) {
    let state: AuvState = std::array::from_fn(|i| x[i]);
    let input: Vec3 = std::array::from_fn(|i| tau[i]);
    let current = if with_current {
        ocean_current_5_31
    } else {
        no_current
    };
    let next = params.integrate(&state, &input, time_s, dt, substeps, current);
    (
        DVector::from_column_slice(&next),
        DVector::from_column_slice(&current(time_s, &state)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn current_changes_the_motion_and_is_logged() {
        let x = DVector::from_vec(vec![0.0, 2.0, 1.57, 0.5, 0.0, 0.0]);
        let tau = DVector::zeros(3);
        let p = AuvParams::FALCON;
        let (calm, w0) = step(&p, 10, &x, &tau, 1.0, 0.1, false);
        let (rough, w) = step(&p, 10, &x, &tau, 1.0, 0.1, true);
        assert_eq!(w0, DVector::zeros(3));
        // (5.31) at u = 0.5, v = r = 0, t = 1: [0.3 sin 0.7, 0.15 + 0.2 sin 0.6, -0.2 sin 0.9].
        assert!((w[1] - (0.15 + 0.2 * 0.6f64.sin())).abs() < 1e-12);
        assert!((&calm - &rough).amax() > 1e-4);
        assert!(!diverged(&rough));
        let mut far = rough.clone();
        far[3] = 11.0;
        assert!(diverged(&far));
    }
}
