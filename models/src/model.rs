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

/// What the runtime knows of a model without stepping it: the names and units of its state's,
/// input's and (when they are its own) disturbance's components.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelShape {
    pub states: Vec<Quantity>,
    pub inputs: Vec<Quantity>,
    /// `Some` when the disturbance is not an additive `w` of the state's length.
    pub disturbance: Option<Vec<Quantity>>,
}

/// Two of a model's result columns ([`ModelShape::columns`]) have one name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the model names two of its components `{0}` (state, input and disturbance names must differ, and differ from tick, time_s and vessel)")]
pub struct DuplicateColumn(pub String);

impl ModelShape {
    pub fn of(model: &dyn VesselModel) -> Self {
        Self {
            states: model.states().to_vec(),
            inputs: model.inputs().to_vec(),
            disturbance: model.disturbances().map(<[Quantity]>::to_vec),
        }
    }

    pub fn state_dim(&self) -> usize {
        self.states.len()
    }

    pub fn input_dim(&self) -> usize {
        self.inputs.len()
    }

    /// The disturbance's components: the model's own, or `w_<state>` for an additive one (its
    /// unit left empty: it is the state's per second for a continuous model, the state's for a
    /// discrete one, and the model does not say which).
    pub fn disturbances(&self) -> Vec<Quantity> {
        match &self.disturbance {
            Some(own) => own.clone(),
            None => self
                .states
                .iter()
                .map(|state| Quantity {
                    name: Cow::Owned(format!("w_{}", state.name)),
                    unit: Cow::Borrowed(""),
                })
                .collect(),
        }
    }

    /// What a plant log row has after `tick,time_s,vessel`: the states, the inputs and the
    /// disturbance's components, in that order.
    pub fn components(&self) -> Vec<Quantity> {
        let named = self.states.iter().chain(&self.inputs).cloned();
        named.chain(self.disturbances()).collect()
    }

    /// [`ModelShape::components`], checked to be usable as column names: all different, and
    /// none `tick`, `time_s` or `vessel`.
    pub fn columns(&self) -> Result<Vec<Quantity>, DuplicateColumn> {
        let columns = self.components();
        let mut seen: std::collections::BTreeSet<&str> = ["tick", "time_s", "vessel"].into();
        match columns.iter().find(|q| !seen.insert(&q.name)) {
            Some(duplicate) => Err(DuplicateColumn(duplicate.name.to_string())),
            None => Ok(columns),
        }
    }

    /// Length of every disturbance vector.
    pub fn disturbance_dim(&self) -> usize {
        self.disturbance
            .as_ref()
            .map_or(self.states.len(), Vec::len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(states: &[&'static str], inputs: &[&'static str]) -> ModelShape {
        let quantities =
            |names: &[&'static str]| names.iter().map(|n| Quantity::new(n, "m")).collect();
        ModelShape {
            states: quantities(states),
            inputs: quantities(inputs),
            disturbance: None,
        }
    }

    fn names(columns: &[Quantity]) -> Vec<&str> {
        columns.iter().map(|q| &*q.name).collect()
    }

    #[test]
    fn an_additive_disturbance_is_named_after_the_states() {
        let columns = shape(&["x", "v"], &["u"]).columns().expect("distinct");
        assert_eq!(names(&columns), ["x", "v", "u", "w_x", "w_v"]);
        assert_eq!(columns[3].unit, "");
    }

    #[test]
    fn a_models_own_disturbance_keeps_its_names() {
        let mut own = shape(&["x1", "x2"], &["u"]);
        own.disturbance = Some(vec![Quantity::new("w", "N"), Quantity::new("v", "N s/m")]);
        let columns = own.columns().expect("distinct");
        assert_eq!(names(&columns), ["x1", "x2", "u", "w", "v"]);
        assert_eq!(own.disturbance_dim(), 2);
    }

    #[test]
    fn two_components_of_one_name_are_refused() {
        assert_eq!(
            shape(&["x", "u"], &["u"]).columns(),
            Err(DuplicateColumn("u".into()))
        );
        assert_eq!(
            shape(&["tick"], &["u"]).columns(),
            Err(DuplicateColumn("tick".into()))
        );
    }
}
