//! The Chapter 5 AUV (thesis (5.1)-(5.3)) as model kind `auv_3dof`: the plant integrates it as
//! the true vessel with the physics of [`crate::auv`], which the DLMPC predicts with too.
//!
//! The plant's choices: the ocean current (5.31) is the model's own disturbance
//! `ocean_current_5_31`, evaluated at every RK4 stage from the stage's time and state (it depends
//! on `u, v, r`; with `integrator = "euler"` at the start of each Euler step); any other
//! disturbance is ignored (the thesis's AUV has only the current); a state outside
//! [`DIVERGENCE`] ends the run.

use kind::section::{in_range, positive};
use kind::{FieldError, ModelKind};
use models::{Advanced, ModelDisturbance, PeriodInput, Quantity, VesselModel};
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::auv::{no_current, ocean_current_5_31, AuvParams, AuvState, Integrator, Vec3};
use crate::params::{fixed, non_negative};

/// The name a vessel's `disturbance.kind` gives the current (5.31).
pub const OCEAN_CURRENT: &str = "ocean_current_5_31";
/// RK4 sub-steps per sampling period when the section gives none, and their range.
pub const DEFAULT_SUBSTEPS: u32 = 10;
pub const MAX_SUBSTEPS: u32 = 10_000;

static STATES: [Quantity; 6] = [
    Quantity::new("x", "m"),
    Quantity::new("y", "m"),
    Quantity::new("psi", "rad"),
    Quantity::new("u", "m/s"),
    Quantity::new("v", "m/s"),
    Quantity::new("r", "rad/s"),
];
static INPUTS: [Quantity; 3] = [
    Quantity::new("X", "N"),
    Quantity::new("Y", "N"),
    Quantity::new("N", "N m"),
];
/// What the plant logs as the disturbance: the current (5.31) at the period's start, the
/// earth-frame acceleration it adds to `(x, y, psi)` (zeros without it).
static CURRENT: [Quantity; 3] = [
    Quantity::new("w_x", "m/s^2"),
    Quantity::new("w_y", "m/s^2"),
    Quantity::new("w_psi", "rad/s^2"),
];

/// `[model] kind = "auv_3dof"`: `M = diag(m - X_u', m - Y_v', I_z - N_r')` must be positive,
/// damping coefficients `>= 0`, `substeps` in `1..=10000` (default 10), `integrator` `"rk4"`
/// (default) or `"euler"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuvSection {
    /// `m > 0`, kg.
    pub mass: f64,
    /// `I_z > 0`, kg m^2.
    pub inertia_z: f64,
    /// `X_u', Y_v', N_r'` (three numbers).
    pub added_mass: Vec<f64>,
    /// `X_u, Y_v, N_r >= 0`.
    pub linear_damping: Vec<f64>,
    /// `D_u, D_v, D_r >= 0`.
    pub quadratic_damping: Vec<f64>,
    #[serde(default)]
    pub substeps: Option<u32>,
    /// How the plant integrates each sub-step; `"euler"` with `substeps = 1` is the book
    /// companion code's plant.
    #[serde(default)]
    pub integrator: Integrator,
}

impl AuvSection {
    /// The physics and the plant's RK4 sub-steps, checked.
    pub fn params(&self) -> Result<(AuvParams, u32), FieldError> {
        let mass = positive(self.mass, "model.mass")?;
        let inertia_z = positive(self.inertia_z, "model.inertia_z")?;
        let added_mass = fixed::<3>(&self.added_mass, "model.added_mass")?;
        let rigid = [mass, mass, inertia_z];
        if let Some(i) = (0..3).find(|&i| rigid[i] - added_mass[i] <= 0.0) {
            return Err(FieldError::new(
                format!("model.added_mass[{i}]"),
                "makes the inertia M (rigid body minus added mass) non-positive",
            ));
        }
        let params = AuvParams {
            mass,
            inertia_z,
            added_mass,
            linear_damping: non_negative::<3>(&self.linear_damping, "model.linear_damping")?,
            quadratic_damping: non_negative::<3>(
                &self.quadratic_damping,
                "model.quadratic_damping",
            )?,
        };
        let substeps = in_range(
            self.substeps.unwrap_or(DEFAULT_SUBSTEPS),
            1,
            MAX_SUBSTEPS,
            "model.substeps",
        )?;
        Ok((params, substeps))
    }
}

/// The model kind.
#[derive(Debug)]
pub struct AuvKind;

impl ModelKind for AuvKind {
    const NAME: &'static str = "auv_3dof";
    type Params = AuvSection;
    type Vessel = kind::NoVesselTable;

    fn own_disturbances() -> &'static [&'static str] {
        &[OCEAN_CURRENT]
    }

    fn build(
        params: &Self::Params,
        _: Option<&Self::Vessel>,
        _sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError> {
        let integrator = params.integrator;
        let (params, substeps) = params.params()?;
        Ok(Box::new(AuvModel {
            params,
            substeps,
            integrator,
        }))
    }
}

/// The AUV as the plant steps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuvModel {
    pub params: AuvParams,
    pub substeps: u32,
    pub integrator: Integrator,
}

impl VesselModel for AuvModel {
    fn states(&self) -> &[Quantity] {
        &STATES
    }

    fn inputs(&self) -> &[Quantity] {
        &INPUTS
    }

    fn disturbances(&self) -> Option<&[Quantity]> {
        Some(&CURRENT)
    }

    /// The nominal model: an additive disturbance is not meaningful for the AUV.
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, _w: &DVector<f64>, dt: f64) -> DVector<f64> {
        let stepping = (self.integrator, self.substeps);
        step(&self.params, stepping, x, u, (0.0, dt), false).0
    }

    /// With the current (5.31) evaluated at every stage, or without any disturbance; logs the
    /// current at the period's start (zeros without).
    fn advance(
        &self,
        x: &DVector<f64>,
        input: PeriodInput<'_>,
        disturbance: ModelDisturbance<'_>,
        (time_s, dt): (f64, f64),
    ) -> Advanced {
        let with_current = matches!(disturbance, ModelDisturbance::Own(OCEAN_CURRENT));
        let u = input.nominal();
        let stepping = (self.integrator, self.substeps);
        let (next, current) = step(&self.params, stepping, x, u, (time_s, dt), with_current);
        Advanced {
            next,
            disturbance: Some(current),
            substeps: None,
        }
    }

    fn diverged(&self, x: &DVector<f64>) -> bool {
        diverged(x)
    }
}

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
    (integrator, substeps): (Integrator, u32),
    x: &DVector<f64>,
    tau: &DVector<f64>,
    (time_s, dt): (f64, f64),
    with_current: bool,
) -> (DVector<f64>, DVector<f64>) {
    let state: AuvState = std::array::from_fn(|i| x[i]);
    let input: Vec3 = std::array::from_fn(|i| tau[i]);
    let current = if with_current {
        ocean_current_5_31
    } else {
        no_current
    };
    let next = params.advance(integrator, &state, &input, (time_s, dt), substeps, current);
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
        let rk4 = (Integrator::Rk4, 10);
        let (calm, w0) = step(&p, rk4, &x, &tau, (1.0, 0.1), false);
        let (rough, w) = step(&p, rk4, &x, &tau, (1.0, 0.1), true);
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
