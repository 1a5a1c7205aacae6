//! The decoupled surge model of thesis (6.2), the model kind `surge`: state `q = [x, mu]`,
//! input the surge force, disturbance `[w_x (m/s), w (N)]`, each vessel with its own
//! parameters (`[[vessel]] surge = { ... }`, the columns of Table 6.2). The plant integrates it
//! with RK4 at `substeps` per period, a sine disturbance evaluated at every stage, and the
//! ancillary law (6.12)-(6.13) of a fresh plan evaluated at every stage too
//! (`models::ancillary`).

use kind::section::{in_range, positive};
use kind::{FieldError, ModelKind};
use models::ancillary::rk4_with_input;
use models::{Advanced, ModelDisturbance, PeriodInput, Quantity, VesselModel};
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// Default RK4 sub-steps per sampling period.
pub const DEFAULT_SUBSTEPS: u32 = 10;
/// Most RK4 sub-steps per sampling period.
pub const MAX_SUBSTEPS: u32 = 10_000;

/// `[model] kind = "surge"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurgeSection {
    /// RK4 sub-steps per sampling period, in `1..=10 000` (default 10).
    pub substeps: Option<u32>,
}

/// `[[vessel]] surge = { ... }`: one vessel's row of thesis Table 6.2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurgeTable {
    /// `m_i`, kg, > 0.
    pub mass: f64,
    /// `X_udot`, kg (printed negative); `mass - added_mass > 0`.
    pub added_mass: f64,
    /// `X_u`, kg/s, <= 0.
    pub linear_drag: f64,
    /// `X_|u|u`, kg/m, <= 0.
    pub quadratic_drag: f64,
}

/// The model kind.
#[derive(Debug)]
pub struct SurgeKind;

impl ModelKind for SurgeKind {
    const NAME: &'static str = "surge";
    const VESSEL_KEY: Option<&'static str> = Some("surge");
    type Params = SurgeSection;
    type Vessel = SurgeTable;

    fn check_vessel(table: &SurgeTable) -> Result<(), FieldError> {
        positive(table.mass, "mass")?;
        let mass_x = table.mass - table.added_mass;
        if !(mass_x.is_finite() && mass_x > 0.0) {
            let reason = format!("mass - added_mass = {mass_x}, must be > 0");
            return Err(FieldError::new("added_mass", reason));
        }
        for (value, name) in [
            (table.linear_drag, "linear_drag"),
            (table.quadratic_drag, "quadratic_drag"),
        ] {
            if !(value.is_finite() && value <= 0.0) {
                let reason = format!("is {value}, a drag coefficient must be <= 0 (thesis sign)");
                return Err(FieldError::new(name, reason));
            }
        }
        Ok(())
    }

    fn build(
        params: &SurgeSection,
        vessel: Option<&SurgeTable>,
        _sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError> {
        let substeps = params.substeps.unwrap_or(DEFAULT_SUBSTEPS);
        let substeps = in_range(substeps, 1, MAX_SUBSTEPS, "model.substeps")?;
        let table = vessel.ok_or_else(|| FieldError::new("vessel", "missing `surge` table"))?;
        Ok(Box::new(SurgeModel {
            params: SurgeParams::of(table),
            substeps,
        }))
    }
}

/// One vessel's surge dynamics, as the plant steps them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurgeModel {
    pub params: SurgeParams,
    pub substeps: u32,
}

static STATES: [Quantity; 2] = [Quantity::new("x", "m"), Quantity::new("mu", "m/s")];
static INPUTS: [Quantity; 1] = [Quantity::new("tau", "N")];

impl SurgeModel {
    /// `q' = [mu + w_x, a(mu, tau + w)]` with the disturbance `w(t)`.
    fn integrate(
        &self,
        x: &DVector<f64>,
        input: PeriodInput<'_>,
        disturbance: &dyn Fn(f64) -> DVector<f64>,
        period: (f64, f64),
    ) -> Advanced {
        let params = self.params;
        let f = |t: f64, q: &[f64], u: &[f64]| {
            let w = disturbance(t);
            vec![q[1] + w[0], params.acceleration(q[1], u[0] + w[1])]
        };
        let (next, substeps) = rk4_with_input(&f, input, x.as_slice(), period, self.substeps);
        Advanced {
            next: DVector::from_vec(next),
            disturbance: None,
            substeps,
        }
    }
}

impl VesselModel for SurgeModel {
    fn states(&self) -> &[Quantity] {
        &STATES
    }

    fn inputs(&self) -> &[Quantity] {
        &INPUTS
    }

    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>, dt: f64) -> DVector<f64> {
        let held = |_: f64| w.clone();
        self.integrate(x, PeriodInput::Held(u), &held, (0.0, dt))
            .next
    }

    fn advance(
        &self,
        x: &DVector<f64>,
        input: PeriodInput<'_>,
        disturbance: ModelDisturbance<'_>,
        period: (f64, f64),
    ) -> Advanced {
        match disturbance {
            ModelDisturbance::OfTime { at, .. } => self.integrate(x, input, at, period),
            ModelDisturbance::Held(w) => {
                let held = |_: f64| w.clone();
                self.integrate(x, input, &held, period)
            }
            // The surge model has no disturbance of its own; validation refuses one.
            ModelDisturbance::Own(_) => {
                let calm = |_: f64| DVector::zeros(2);
                self.integrate(x, input, &calm, period)
            }
        }
    }

    fn takes_ancillary_laws(&self) -> bool {
        true
    }
}

/// One vessel's surge parameters (thesis (6.2), Table 6.2), as the controllers know them.
#[derive(Debug, Clone, Copy, PartialEq)]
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

    /// The parameters of a vessel's (checked) table.
    pub fn of(table: &SurgeTable) -> Self {
        Self {
            mass_x: table.mass - table.added_mass,
            linear_drag: table.linear_drag,
            quadratic_drag: table.quadratic_drag,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::agent_to_plant::AncillaryPlan;

    const ASV0: SurgeModel = SurgeModel {
        params: SurgeParams {
            mass_x: 17.0,
            linear_drag: -0.72,
            quadratic_drag: -2.05,
        },
        substeps: 10,
    };

    fn run(input: PeriodInput<'_>, push: f64) -> Advanced {
        let x = DVector::from_vec(vec![0.0, 1.0]);
        let at = move |_: f64| DVector::from_vec(vec![0.0, push]);
        let sample = at(0.0);
        let w = ModelDisturbance::OfTime {
            sample: &sample,
            at: &at,
        };
        ASV0.advance(&x, input, w, (0.0, 0.1))
    }

    #[test]
    fn holding_force_keeps_the_speed() {
        let u = DVector::from_element(1, ASV0.params.holding_force(1.0, 0.0));
        assert!((u[0] - 2.77).abs() < 1e-12);
        let advanced = run(PeriodInput::Held(&u), 0.0);
        let q = &advanced.next;
        assert!((q[1] - 1.0).abs() < 1e-12 && (q[0] - 0.1).abs() < 1e-12);
        assert!(advanced.substeps.is_none());
    }

    #[test]
    fn feedback_pulls_towards_the_nominal_and_is_recorded() {
        let u = DVector::from_element(1, ASV0.params.holding_force(1.0, 0.0));
        // Nominal: at x = 0.1 m ahead, cruising at 1 m/s over the interval.
        let plan = AncillaryPlan {
            nominal_states: vec![vec![0.1, 1.0], vec![0.2, 1.0]],
            gain: vec![vec![13.0, 23.0]],
        };
        let advanced = run(
            PeriodInput::Ancillary {
                u_bar: &u,
                plan: &plan,
            },
            0.0,
        );
        let summary = advanced.substeps.expect("a plan gives a summary");
        assert!(
            advanced.next[1] > 1.0,
            "the vessel speeds up to catch the nominal"
        );
        // At the start: feedback = -13 * (0 - 0.1) = 1.3 N.
        assert!((summary.max_abs_feedback - 1.3).abs() < 1e-9, "{summary:?}");
        assert!((summary.max_abs_input - (u[0] + 1.3)).abs() < 1e-9);
        assert!((summary.max_abs_deviation[0] - 0.1).abs() < 1e-9);
    }

    #[test]
    fn a_zero_gain_applies_u_bar_and_measures_the_drift() {
        let u = DVector::from_element(1, ASV0.params.holding_force(1.0, 0.0));
        let plan = AncillaryPlan {
            nominal_states: vec![vec![0.0, 1.0], vec![0.05, 1.0], vec![0.1, 1.0]],
            gain: vec![vec![0.0, 0.0]],
        };
        let advanced = run(
            PeriodInput::Ancillary {
                u_bar: &u,
                plan: &plan,
            },
            5.0,
        );
        let summary = advanced.substeps.expect("summary");
        let q = &advanced.next;
        assert_eq!(summary.max_abs_feedback, 0.0);
        assert!((summary.mean_input[0] - u[0]).abs() < 1e-12);
        assert!((summary.max_abs_input - u[0]).abs() < 1e-12);
        // 5 N on 17 kg for 0.1 s: about 0.029 m/s faster than nominal.
        assert!((summary.max_abs_deviation[1] - (q[1] - 1.0)).abs() < 1e-12);
        assert!((q[1] - 1.0 - 5.0 / 17.0 * 0.1).abs() < 2e-3, "{}", q[1]);
    }

    #[test]
    fn tables_are_checked_field_by_field() {
        let good = SurgeTable {
            mass: 17.6,
            added_mass: -1.2,
            linear_drag: -0.7,
            quadratic_drag: -2.0,
        };
        assert!(SurgeKind::check_vessel(&good).is_ok());
        let drag = SurgeTable {
            linear_drag: 0.5,
            ..good
        };
        assert_eq!(
            SurgeKind::check_vessel(&drag).unwrap_err().field,
            "linear_drag"
        );
        let light = SurgeTable {
            added_mass: 20.0,
            ..good
        };
        assert_eq!(
            SurgeKind::check_vessel(&light).unwrap_err().field,
            "added_mass"
        );
    }
}
