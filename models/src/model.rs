//! The vessel-model trait: what the plant integrates as the truth and what a model kind gives
//! the runtime (names, units, dimensions, one step of the dynamics).

use std::borrow::Cow;

use nalgebra::DVector;

/// A named component of a state, an input or a disturbance, with its unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Quantity {
    /// Short name for column headers and axis labels (`x`, `v_y`, `psi`, `x3`).
    pub name: Cow<'static, str>,
    /// SI unit (`m`, `m/s`, `rad`, `N`; `1` for a dimensionless value).
    pub unit: Cow<'static, str>,
}

impl Quantity {
    pub const fn new(name: &'static str, unit: &'static str) -> Self {
        Self {
            name: Cow::Borrowed(name),
            unit: Cow::Borrowed(unit),
        }
    }

    /// `prefix1`, `prefix2`, ...: the components of a model that has no names for them.
    pub fn numbered(prefix: &str, count: usize, unit: &'static str) -> Vec<Self> {
        (1..=count)
            .map(|i| Self {
                name: Cow::Owned(format!("{prefix}{i}")),
                unit: Cow::Borrowed(unit),
            })
            .collect()
    }
}

/// A state beyond this magnitude (or non-finite) ends a run as diverged, unless the model says
/// otherwise.
pub const DIVERGENCE_BOUND: f64 = 1e9;

/// One vessel's dynamics, as the plant steps them. The disturbance is additive on the state
/// derivative (continuous models) or on the next state (discrete ones), of the state's length.
pub trait VesselModel: Send + Sync + std::fmt::Debug {
    /// The state's components, in order.
    fn states(&self) -> &[Quantity];
    /// The input's components, in order.
    fn inputs(&self) -> &[Quantity];
    /// The state one sampling period `dt` later, from `x` with input `u` and disturbance `w`
    /// held over the period. Shapes are the model's own (the plant checked them).
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>, dt: f64) -> DVector<f64>;
    /// Whether a state has left the region where a run still means anything.
    fn diverged(&self, x: &DVector<f64>) -> bool {
        x.iter()
            .any(|v| !v.is_finite() || v.abs() > DIVERGENCE_BOUND)
    }
}
