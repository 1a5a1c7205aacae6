//! Chapter 6 (tube-based DMPC platooning): the leader's speed profile, the controller's setup,
//! the ancillary plan an agent hands the plant for one sampling interval, and what the plant
//! records of it per tick.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, ValidationError};

/// Most points an ancillary plan may carry for one interval.
pub const MAX_PLAN_POINTS: usize = 1_000;

/// The desired speed `mu_0(t)` of the platoon's reference, piecewise linear through
/// `(time_s, speed)` breakpoints (times strictly increasing, the first at 0), held after the
/// last. Thesis (6.26) with the continuous reading of THESIS-NOTES note 9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedProfile {
    pub breakpoints: Vec<(f64, f64)>,
}

impl SpeedProfile {
    /// `mu_0(t)`.
    pub fn speed(&self, t: f64) -> f64 {
        let points = &self.breakpoints;
        let Some(&(_, first)) = points.first() else {
            return 0.0;
        };
        if t <= points[0].0 {
            return first;
        }
        for pair in points.windows(2) {
            let ((t0, v0), (t1, v1)) = (pair[0], pair[1]);
            if t <= t1 {
                return v0 + (v1 - v0) * (t - t0) / (t1 - t0);
            }
        }
        points.last().map_or(0.0, |p| p.1)
    }

    /// `x_0(t) = int_0^t mu_0`, exact for the piecewise-linear profile.
    pub fn position(&self, t: f64) -> f64 {
        let points = &self.breakpoints;
        let mut x = 0.0;
        for pair in points.windows(2) {
            let ((t0, v0), (t1, _)) = (pair[0], pair[1]);
            if t <= t0 {
                return x;
            }
            let end = t.min(t1);
            x += (v0 + self.speed(end)) * 0.5 * (end - t0);
            if t <= t1 {
                return x;
            }
        }
        let (t_last, v_last) = points.last().copied().unwrap_or((0.0, 0.0));
        x + v_last * (t - t_last).max(0.0)
    }

    /// `d mu_0 / dt` (right derivative at a breakpoint).
    pub fn acceleration(&self, t: f64) -> f64 {
        for pair in self.breakpoints.windows(2) {
            let ((t0, v0), (t1, v1)) = (pair[0], pair[1]);
            if t >= t0 && t < t1 {
                return (v1 - v0) / (t1 - t0);
            }
        }
        0.0
    }

    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        let field = "controller.reference_speed";
        let first = self.breakpoints.first();
        if first.is_none_or(|p| p.0 != 0.0) {
            return Err(ValidationError::new(field, "must start at time 0"));
        }
        for (t, v) in &self.breakpoints {
            check_finite(field, [*t, *v])?;
        }
        if self.breakpoints.windows(2).any(|w| w[1].0 <= w[0].0) {
            return Err(ValidationError::new(field, "times must increase strictly"));
        }
        Ok(())
    }
}

/// One vessel's surge parameters (thesis (6.2), Table 6.2), as the controllers know them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurgeParams {
    /// `M_x = m - X_udot`, kg, > 0.
    pub mass_x: f64,
    /// `X_u`, kg/s, <= 0.
    pub linear_drag: f64,
    /// `X_|u|u`, kg/m, <= 0.
    pub quadratic_drag: f64,
}

impl SurgeParams {
    /// Surge acceleration `(X_u mu + X_|u|u |mu| mu + force) / M_x`.
    pub fn acceleration(&self, speed: f64, force: f64) -> f64 {
        (self.linear_drag * speed + self.quadratic_drag * speed.abs() * speed + force) / self.mass_x
    }

    /// The force that holds `speed` with acceleration `accel`: `M_x a - X_u mu - X_|u|u |mu| mu`.
    pub fn holding_force(&self, speed: f64, accel: f64) -> f64 {
        self.mass_x * accel - self.linear_drag * speed - self.quadratic_drag * speed.abs() * speed
    }

    pub(crate) fn check(&self, field: &'static str) -> Result<(), ValidationError> {
        check_finite(field, [self.mass_x, self.linear_drag, self.quadratic_drag])?;
        if self.mass_x <= 0.0 || self.linear_drag > 0.0 || self.quadratic_drag > 0.0 {
            return Err(ValidationError::new(
                field,
                "need mass_x > 0 and drag coefficients <= 0",
            ));
        }
        Ok(())
    }
}

/// The ancillary law of the robust variant (thesis (6.12)-(6.13)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AncillaryGains {
    pub k_p: f64,
    pub k_d: f64,
    /// Tightened bound on the nominal input, N (thesis Section 6.5, note 10).
    pub nominal_input_bound: f64,
    /// `e^x_max`: the tube half-width in position assumed by `d_hat_safe`, m.
    pub tube_position_bound: f64,
}

/// A platoon member the controller models: the own vessel or its predecessor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlatoonMember {
    /// 0 for the lead ASV.
    pub index: u32,
    pub surge: SurgeParams,
    /// Bound on this member's nominal input, N (tightened in the robust variant).
    pub nominal_input_bound: f64,
    /// `e^x_max` of this member (0 without a tube).
    pub tube_position_bound: f64,
}

/// Cost weights of (6.10): diagonal `2 x 2` weights as `[position, velocity]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlatoonWeights {
    pub q: [f64; 2],
    pub q_pred: [f64; 2],
    pub p: [f64; 2],
    pub p_pred: [f64; 2],
    pub h: [f64; 2],
    pub f: [f64; 2],
    pub r: f64,
    pub r_pred: f64,
}

/// Where the nominal state starts at each sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NominalStart {
    /// Tube MPC: `z_bar(t_k) = z_bar*(t_k | t_{k-1})`, the nominal system evolves on its own.
    Propagated,
    /// `z_bar(t_k) = z(t_k)`: the nominal plan restarts from the measurement.
    Measured,
}

/// The Chapter 6 controller (robust when `ancillary` is set, the nominal baseline otherwise).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TubePlatoonSetup {
    pub own: PlatoonMember,
    pub predecessor: Option<PlatoonMember>,
    pub ancillary: Option<AncillaryGains>,
    pub nominal_start: NominalStart,
    pub reference_speed: SpeedProfile,
    pub spacing_m: f64,
    pub safe_distance_m: f64,
    pub horizon: u32,
    pub terminal_level: f64,
    pub assumed_bound: f64,
    pub weights: PlatoonWeights,
    /// `K_t` of the terminal law `kappa(z, t) = u_ff(t) - K_t z` (candidate (6.16)).
    pub terminal_gain: [f64; 2],
    pub scp_max_iterations: u32,
    pub scp_tolerance: f64,
    /// Points of the nominal trajectory handed to the plant per interval (>= 2).
    pub plan_points: u32,
}

impl TubePlatoonSetup {
    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        self.reference_speed.check()?;
        self.own.surge.check("controller.own.surge")?;
        if let Some(p) = &self.predecessor {
            p.surge.check("controller.predecessor.surge")?;
        }
        let w = &self.weights;
        let mut numbers = vec![
            self.spacing_m,
            self.safe_distance_m,
            self.terminal_level,
            self.assumed_bound,
            self.scp_tolerance,
            w.r,
            w.r_pred,
            self.own.nominal_input_bound,
            self.own.tube_position_bound,
        ];
        for pair in [w.q, w.q_pred, w.p, w.p_pred, w.h, w.f, self.terminal_gain] {
            numbers.extend(pair);
        }
        if let Some(g) = &self.ancillary {
            numbers.extend([g.k_p, g.k_d, g.nominal_input_bound, g.tube_position_bound]);
        }
        check_finite("controller", &numbers)?;
        if numbers.iter().any(|x| *x < 0.0) {
            return Err(ValidationError::new("controller", "negative parameter"));
        }
        if self.horizon == 0 || self.plan_points < 2 || self.plan_points as usize > MAX_PLAN_POINTS
        {
            return Err(ValidationError::new(
                "controller",
                "horizon or plan points out of range",
            ));
        }
        Ok(())
    }
}

/// What the plant applies over one sampling interval `[t_k, t_k + T)` besides `u_bar =
/// inputs[0]`: `u(t) = u_bar - gain (q(t) - q_bar(t))`, `q_bar` interpolated linearly between
/// `nominal_states`, which are evenly spaced over the interval, first at `t_k`, last at
/// `t_k + T`. A zero gain makes the plant apply `u_bar` and only measure the deviation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AncillaryPlan {
    pub nominal_states: Vec<Vec<f64>>,
    /// `m x n`, row by row.
    pub gain: Vec<Vec<f64>>,
}

impl AncillaryPlan {
    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        let points = self.nominal_states.len();
        if !(2..=MAX_PLAN_POINTS).contains(&points) {
            return Err(ValidationError::new(
                "ancillary.nominal_states",
                format!("{points} points, need 2..={MAX_PLAN_POINTS}"),
            ));
        }
        let n = self.nominal_states[0].len();
        if n == 0 || self.nominal_states.iter().any(|s| s.len() != n) {
            return Err(ValidationError::new(
                "ancillary.nominal_states",
                "states of unequal or zero length",
            ));
        }
        if self.gain.is_empty() || self.gain.iter().any(|row| row.len() != n) {
            return Err(ValidationError::new(
                "ancillary.gain",
                "rows must have the state's length",
            ));
        }
        self.nominal_states
            .iter()
            .chain(&self.gain)
            .try_for_each(|v| check_finite("ancillary", v))
    }
}

/// What the plant saw of an ancillary plan over one tick, at every RK4 stage evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubstepSummary {
    /// `q_bar(t_k)` and `q_bar(t_k + T)` of the plan.
    pub nominal_start: Vec<f64>,
    pub nominal_end: Vec<f64>,
    /// Largest `|u|` applied (every component, every stage evaluation).
    pub max_abs_input: f64,
    /// Largest `|u - u_bar|` (the ancillary part).
    pub max_abs_feedback: f64,
    /// The applied input averaged over the tick (RK4's quadrature weights).
    pub mean_input: f64,
    /// Largest `|q - q_bar|` per state component, at the sub-step grid points.
    pub max_abs_deviation: Vec<f64>,
}

impl SubstepSummary {
    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        for v in [
            &self.nominal_start,
            &self.nominal_end,
            &self.max_abs_deviation,
        ] {
            check_finite("rows.substeps", v)?;
        }
        check_finite(
            "rows.substeps",
            [self.max_abs_input, self.max_abs_feedback, self.mean_input],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_profile() -> SpeedProfile {
        SpeedProfile {
            breakpoints: vec![
                (0.0, 1.0),
                (1.6, 1.0),
                (2.0, 1.56),
                (3.9, 1.56),
                (4.4, 0.76),
                (6.0, 0.76),
            ],
        }
    }

    #[test]
    fn profile_follows_note_9() {
        let p = thesis_profile();
        assert!((p.speed(1.8) - (1.0 + 1.4 * 0.2)).abs() < 1e-12);
        assert!((p.speed(4.0) - (1.56 - 1.6 * 0.1)).abs() < 1e-12);
        assert!((p.acceleration(1.7) - 1.4).abs() < 1e-12);
        assert!((p.acceleration(4.0) + 1.6).abs() < 1e-12);
        assert_eq!(p.speed(100.0), 0.76);
        // position is the integral: check against a fine midpoint sum
        let (mut x, h) = (0.0, 1e-4);
        for k in 0..50_000 {
            x += p.speed((k as f64 + 0.5) * h) * h;
        }
        assert!(
            (p.position(5.0) - x).abs() < 1e-6,
            "{} {x}",
            p.position(5.0)
        );
        assert!(p.check().is_ok());
    }

    #[test]
    fn bad_plans_are_refused() {
        let good = AncillaryPlan {
            nominal_states: vec![vec![0.0, 1.0], vec![0.1, 1.0]],
            gain: vec![vec![10.0, 20.0]],
        };
        assert!(good.check().is_ok());
        let mut one_point = good.clone();
        one_point.nominal_states.pop();
        assert!(one_point.check().is_err());
        let mut ragged = good.clone();
        ragged.gain[0].pop();
        assert!(ragged.check().is_err());
        let mut nan = good;
        nan.nominal_states[1][0] = f64::NAN;
        assert!(nan.check().is_err());
    }
}
