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

/// The disturbance over one period, as the plant hands it to [`VesselModel::advance`].
#[derive(Clone, Copy)]
pub enum ModelDisturbance<'a> {
    /// Drawn at the period's start and held (a random disturbance, one draw a tick).
    Held(&'a DVector<f64>),
    /// A function of time (a sine): `sample` is its value at the period's start, which a model
    /// that holds its disturbance uses; `at(t)` its value at any time of the period, for a
    /// model that evaluates it at its integrator's stages.
    OfTime {
        sample: &'a DVector<f64>,
        at: &'a dyn Fn(f64) -> DVector<f64>,
    },
    /// One of the model's own disturbances, by name.
    Own(&'a str),
}

impl ModelDisturbance<'_> {
    /// The value held over the period (`None` for a model's own disturbance).
    pub fn sample(&self) -> Option<&DVector<f64>> {
        match self {
            Self::Held(w) | Self::OfTime { sample: w, .. } => Some(w),
            Self::Own(_) => None,
        }
    }
}

impl std::fmt::Debug for ModelDisturbance<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Held(w) => f.debug_tuple("Held").field(w).finish(),
            Self::OfTime { sample, .. } => {
                f.debug_struct("OfTime").field("sample", sample).finish()
            }
            Self::Own(name) => f.debug_tuple("Own").field(name).finish(),
        }
    }
}

/// A vessel one period later, as [`VesselModel::advance`] leaves it.
#[derive(Debug, Clone, PartialEq)]
pub struct Advanced {
    pub next: DVector<f64>,
    /// The disturbance to log when it is not the held one (a model's own).
    pub disturbance: Option<DVector<f64>>,
    /// What an ancillary law applied over the period, when the model evaluated one.
    pub substeps: Option<msgs::plant_to_coordinator::SubstepSummary>,
}

/// A state beyond this magnitude (or non-finite) ends a run as diverged, unless the model says
/// otherwise.
pub const DIVERGENCE_BOUND: f64 = 1e9;

/// One vessel's dynamics, as the plant steps them. The disturbance is additive on the state
/// derivative (continuous models) or on the next state (discrete ones), of the state's length,
/// unless the model names its own components ([`VesselModel::disturbances`]).
pub trait VesselModel: Send + Sync + std::fmt::Debug {
    /// The state's components, in order.
    fn states(&self) -> &[Quantity];
    /// The input's components, in order.
    fn inputs(&self) -> &[Quantity];
    /// The disturbance's components when they are not an additive `w` of the state's length
    /// (`d = [w, v]`: a force and a damping uncertainty, say).
    fn disturbances(&self) -> Option<&[Quantity]> {
        None
    }
    /// The state one sampling period `dt` later, from `x` with input `u` and disturbance `w`
    /// held over the period. Shapes are the model's own (the plant checked them).
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>, dt: f64) -> DVector<f64>;
    /// How the plant moves the vessel over `[time_s, time_s + dt)`. By default the input and
    /// the disturbance are held through [`VesselModel::step`] (an ancillary law applies its
    /// nominal input only, and records nothing). A model with disturbances of its own
    /// ([`ModelDisturbance::Own`], named by its model kind) evaluates them inside its
    /// integrator; one that takes ancillary laws ([`VesselModel::takes_ancillary_laws`])
    /// evaluates the law at its integrator's stages and returns what it applied.
    fn advance(
        &self,
        x: &DVector<f64>,
        input: crate::PeriodInput<'_>,
        disturbance: ModelDisturbance<'_>,
        (time_s, dt): (f64, f64),
    ) -> Advanced {
        let _ = time_s;
        let next = match disturbance.sample() {
            Some(w) => self.step(x, input.nominal(), w, dt),
            // Validation gives own disturbances only to the model that names them.
            None => x.clone(),
        };
        Advanced {
            next,
            disturbance: None,
            substeps: None,
        }
    }
    /// Whether [`VesselModel::advance`] evaluates an ancillary law at its integrator's stages
    /// (robust MPC); the plant refuses plans for a model that does not.
    fn takes_ancillary_laws(&self) -> bool {
        false
    }
    /// Whether a state has left the region where a run still means anything.
    fn diverged(&self, x: &DVector<f64>) -> bool {
        x.iter()
            .any(|v| !v.is_finite() || v.abs() > DIVERGENCE_BOUND)
    }
}

/// What the runtime knows of a model without stepping it: its dimensions, and its
/// disturbance's names when they are its own.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelShape {
    pub state_dim: usize,
    pub input_dim: usize,
    /// `Some(names)` when the disturbance is not an additive `w` of the state's length.
    pub disturbance: Option<Vec<String>>,
}

impl ModelShape {
    pub fn of(model: &dyn VesselModel) -> Self {
        Self {
            state_dim: model.states().len(),
            input_dim: model.inputs().len(),
            disturbance: model
                .disturbances()
                .map(|d| d.iter().map(|q| q.name.to_string()).collect()),
        }
    }

    /// Length of every disturbance vector.
    pub fn disturbance_dim(&self) -> usize {
        self.disturbance.as_ref().map_or(self.state_dim, Vec::len)
    }
}
