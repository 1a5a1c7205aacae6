//! The two plug-in traits, their type-erased forms, and the registry that lists them.
//!
//! A kind is written against the typed traits ([`ControllerKind`], [`ModelKind`]), whose
//! parameter section is one serde struct. The runtime only sees the erased forms
//! ([`DynControllerKind`], [`DynModelKind`]): a section travels as the kind's own bytes behind
//! its name, and only the kind decodes them.

use std::marker::PhantomData;
use std::path::Path;

use models::{ModelShape, VesselModel};
use msgs::coordinator_to_all::AgentSetup;
use serde_json::{Map, Value};

use crate::controller::{Controller, ControllerError};
use crate::experiment::{Experiment, ScaledFleet};
use crate::fleet::Fleet;
use crate::run::RunView;
use crate::section::{decode, FieldError, Section};

/// A controller kind: its `[controller]` section, the controller it builds for each agent, and
/// what it adds to a run's results.
pub trait ControllerKind: Send + Sync + 'static {
    /// The `kind = "..."` of `[controller]` that selects it (see `msgs::KindName`).
    const NAME: &'static str;
    /// The rest of `[controller]`: the TOML section, the validated value and the wire payload.
    type Params: Section;

    /// Checks the section against the fleet it runs in (model, dimensions, graph, delays);
    /// errors name the field (`controller.horizon`).
    fn validate(params: &Self::Params, fleet: &Fleet) -> Result<(), FieldError>;
    /// One agent's controller, built once; its `step` runs every tick the agent computes.
    fn build(
        params: &Self::Params,
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError>;
    /// A few words after the kind's name in `fleet validate` and the logs (`N=10`).
    fn describe(_params: &Self::Params) -> String {
        String::new()
    }
    /// Whether agents exchange trajectories; without, no agent is served neighbours.
    fn communicates(_params: &Self::Params) -> bool {
        true
    }
    /// Whether the kind's analysis needs an undirected, connected graph (checked by the
    /// scenario with the usual messages).
    fn needs_connected_undirected_graph(_params: &Self::Params) -> bool {
        false
    }
    /// Numbers for `summary.json`'s `metrics`, beside the generic ones. Only what depends on
    /// the scenario and the seed, never on timing: two runs must give the same object.
    fn metrics(_params: &Self::Params, _run: &RunView<'_>) -> Map<String, Value> {
        Map::new()
    }
    /// Rows of the plant log that break the kind's state constraint (`summary.json`'s
    /// `constraints.state_violations`); 0 for a kind without one.
    fn state_violations(_params: &Self::Params, _run: &RunView<'_>) -> usize {
        0
    }
    /// Writes the kind's own result files into `dir` and figures into `dir/figures` (which
    /// exists). A figure that cannot be drawn is the kind's to log; a file it cannot write
    /// is an error.
    fn write_results(
        _params: &Self::Params,
        _run: &RunView<'_>,
        _dir: &Path,
    ) -> Result<(), KindError> {
        Ok(())
    }
    /// Its `fleet reproduce` experiments.
    fn experiments() -> &'static [Experiment] {
        &[]
    }
    /// The fleets of any size it generates for `fleet bench scale`.
    fn scaled_fleets() -> &'static [ScaledFleet] {
        &[]
    }
}

/// A vessel model kind: its `[model]` section, the table each vessel may have of its own, and
/// the model it builds.
pub trait ModelKind: Send + Sync + 'static {
    /// The `kind = "..."` of `[model]` that selects it.
    const NAME: &'static str;
    /// The key of each vessel's own table of the model's parameters (`hull` for
    /// `[[vessel]] hull = { ... }`), when the fleet's vessels differ; `None` when one `[model]`
    /// section describes them all.
    const VESSEL_KEY: Option<&'static str> = None;
    /// The rest of `[model]`.
    type Params: Section;
    /// A vessel's own table ([`NoVesselTable`] without [`ModelKind::VESSEL_KEY`]).
    type Vessel: Section;

    /// Disturbances the model evaluates itself, by the name a vessel's `disturbance.kind` gives
    /// them (they depend on the state, so only its integrator can): none by default.
    fn own_disturbances() -> &'static [&'static str] {
        &[]
    }
    /// Checks a vessel's own table; errors name its fields relative to it (`added_mass`).
    fn check_vessel(_vessel: &Self::Vessel) -> Result<(), FieldError> {
        Ok(())
    }
    /// Validates the section (errors name `model.<field>`) and builds the model of one vessel
    /// (its own table when the kind has one), stepped at the sampling period
    /// `sampling_period_s`.
    fn build(
        params: &Self::Params,
        vessel: Option<&Self::Vessel>,
        sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, FieldError>;
}

/// The [`ModelKind::Vessel`] of a kind whose vessels have no table of their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoVesselTable {}

/// Why a kind could not do its part of a run's results.
#[derive(Debug, thiserror::Error)]
pub enum KindError {
    #[error("the {kind} section's bytes: {source}")]
    Params {
        kind: &'static str,
        #[source]
        source: msgs::DecodeError,
    },
    #[error("writing {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl KindError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

/// [`ControllerKind`] as the runtime sees it: every call takes the section's bytes.
pub trait DynControllerKind: Send + Sync {
    fn name(&self) -> &'static str;
    /// Decodes `[controller]` without its `kind` (errors under `controller.`), validates it and
    /// returns its wire bytes.
    fn section(&self, body: toml::Value, fleet: &Fleet) -> Result<Vec<u8>, FieldError>;
    fn describe(&self, params: &[u8]) -> String;
    fn communicates(&self, params: &[u8]) -> bool;
    fn needs_connected_undirected_graph(&self, params: &[u8]) -> bool;
    fn build(
        &self,
        params: &[u8],
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError>;
    fn metrics(&self, params: &[u8], run: &RunView<'_>) -> Result<Map<String, Value>, KindError>;
    fn state_violations(&self, params: &[u8], run: &RunView<'_>) -> Result<usize, KindError>;
    fn write_results(&self, params: &[u8], run: &RunView<'_>, dir: &Path) -> Result<(), KindError>;
    fn experiments(&self) -> &'static [Experiment];
    fn scaled_fleets(&self) -> &'static [ScaledFleet];
}

/// [`ModelKind`] as the runtime sees it.
pub trait DynModelKind: Send + Sync {
    fn name(&self) -> &'static str;
    fn own_disturbances(&self) -> &'static [&'static str];
    /// [`ModelKind::VESSEL_KEY`].
    fn vessel_key(&self) -> Option<&'static str>;
    /// Decodes `[model]` without its `kind` (errors under `model.`) and returns its wire bytes.
    fn section(&self, body: toml::Value) -> Result<Vec<u8>, FieldError>;
    /// Validates one vessel's model: decodes its own table (found under `path`, the vessel's
    /// `vessel_key` entry; required when the kind has a key), builds the model and returns
    /// the table's bytes (empty without a key) with the model's shape.
    fn vessel(
        &self,
        params: &[u8],
        table: Option<toml::Value>,
        path: &str,
        sampling_period_s: f64,
    ) -> Result<(Vec<u8>, ModelShape), FieldError>;
    /// The model of a section's bytes and a vessel's.
    fn build(
        &self,
        params: &[u8],
        vessel: &[u8],
        sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, ModelBuildError>;
}

/// A model section the plant received could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelBuildError {
    #[error("the {kind} section's bytes: {source}")]
    Params {
        kind: &'static str,
        #[source]
        source: msgs::DecodeError,
    },
    #[error("the {kind} section: {source}")]
    Invalid {
        kind: &'static str,
        #[source]
        source: FieldError,
    },
}

/// The erased form of a [`ControllerKind`]; the registry lists `&ControllerPlugin::<K>::NEW`.
pub struct ControllerPlugin<K>(PhantomData<fn() -> K>);

impl<K> ControllerPlugin<K> {
    pub const NEW: Self = Self(PhantomData);
}

/// The erased form of a [`ModelKind`]; the registry lists `&ModelPlugin::<K>::NEW`.
pub struct ModelPlugin<K>(PhantomData<fn() -> K>);

impl<K> ModelPlugin<K> {
    pub const NEW: Self = Self(PhantomData);
}

impl<K: ControllerKind> std::fmt::Debug for ControllerPlugin<K> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ControllerPlugin({})", K::NAME)
    }
}

impl<K: ModelKind> std::fmt::Debug for ModelPlugin<K> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ModelPlugin({})", K::NAME)
    }
}

impl<K: ControllerKind> ControllerPlugin<K> {
    fn params(bytes: &[u8]) -> Result<K::Params, KindError> {
        msgs::decode_section(bytes).map_err(|source| KindError::Params {
            kind: K::NAME,
            source,
        })
    }
}

impl<K: ControllerKind> DynControllerKind for ControllerPlugin<K> {
    fn name(&self) -> &'static str {
        K::NAME
    }

    fn section(&self, body: toml::Value, fleet: &Fleet) -> Result<Vec<u8>, FieldError> {
        let params: K::Params = decode(body, "controller")?;
        K::validate(&params, fleet)?;
        Ok(msgs::encode_section(&params))
    }

    fn describe(&self, params: &[u8]) -> String {
        Self::params(params).map_or_else(|e| e.to_string(), |p| K::describe(&p))
    }

    fn communicates(&self, params: &[u8]) -> bool {
        Self::params(params).is_ok_and(|p| K::communicates(&p))
    }

    fn needs_connected_undirected_graph(&self, params: &[u8]) -> bool {
        Self::params(params).is_ok_and(|p| K::needs_connected_undirected_graph(&p))
    }

    fn build(
        &self,
        params: &[u8],
        agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError> {
        let params = Self::params(params).map_err(|e| ControllerError::InvalidParameter {
            name: K::NAME,
            reason: e.to_string(),
        })?;
        K::build(&params, agent)
    }

    fn metrics(&self, params: &[u8], run: &RunView<'_>) -> Result<Map<String, Value>, KindError> {
        Ok(K::metrics(&Self::params(params)?, run))
    }

    fn state_violations(&self, params: &[u8], run: &RunView<'_>) -> Result<usize, KindError> {
        Ok(K::state_violations(&Self::params(params)?, run))
    }

    fn write_results(&self, params: &[u8], run: &RunView<'_>, dir: &Path) -> Result<(), KindError> {
        K::write_results(&Self::params(params)?, run, dir)
    }

    fn experiments(&self) -> &'static [Experiment] {
        K::experiments()
    }

    fn scaled_fleets(&self) -> &'static [ScaledFleet] {
        K::scaled_fleets()
    }
}

impl<K: ModelKind> ModelPlugin<K> {
    /// A vessel's table from its bytes: none without a key.
    fn vessel_params(bytes: &[u8]) -> Result<Option<K::Vessel>, ModelBuildError> {
        if K::VESSEL_KEY.is_none() {
            return Ok(None);
        }
        Self::params_of(bytes).map(Some)
    }

    /// A section's bytes, as the kind's `T`.
    fn params_of<T: Section>(bytes: &[u8]) -> Result<T, ModelBuildError> {
        msgs::decode_section(bytes).map_err(|source| ModelBuildError::Params {
            kind: K::NAME,
            source,
        })
    }
}

impl<K: ModelKind> DynModelKind for ModelPlugin<K> {
    fn name(&self) -> &'static str {
        K::NAME
    }

    fn own_disturbances(&self) -> &'static [&'static str] {
        K::own_disturbances()
    }

    fn vessel_key(&self) -> Option<&'static str> {
        K::VESSEL_KEY
    }

    fn section(&self, body: toml::Value) -> Result<Vec<u8>, FieldError> {
        let params: K::Params = decode(body, "model")?;
        Ok(msgs::encode_section(&params))
    }

    fn vessel(
        &self,
        params: &[u8],
        table: Option<toml::Value>,
        path: &str,
        sampling_period_s: f64,
    ) -> Result<(Vec<u8>, ModelShape), FieldError> {
        let params: K::Params =
            Self::params_of(params).map_err(|e| FieldError::new("model", e.to_string()))?;
        let vessel: Option<K::Vessel> = match (K::VESSEL_KEY, table) {
            (None, _) => None,
            (Some(key), None) => {
                return Err(FieldError::new(
                    path,
                    format!(
                        "missing table: the `{}` model needs each vessel's `{key}` parameters",
                        K::NAME
                    ),
                ))
            }
            (Some(_), Some(table)) => {
                let vessel = decode(table, path)?;
                K::check_vessel(&vessel).map_err(|e| {
                    FieldError::new(crate::section::join_path(path, &e.field), e.reason)
                })?;
                Some(vessel)
            }
        };
        let model = K::build(&params, vessel.as_ref(), sampling_period_s)?;
        let bytes = vessel.map_or_else(Vec::new, |v| msgs::encode_section(&v));
        let shape = ModelShape::of(model.as_ref());
        // The results name their columns after the model's components.
        shape
            .columns()
            .map_err(|e| FieldError::new("model.kind", e.to_string()))?;
        Ok((bytes, shape))
    }

    fn build(
        &self,
        params: &[u8],
        vessel: &[u8],
        sampling_period_s: f64,
    ) -> Result<Box<dyn VesselModel>, ModelBuildError> {
        let params: K::Params = Self::params_of(params)?;
        let vessel = Self::vessel_params(vessel)?;
        K::build(&params, vessel.as_ref(), sampling_period_s).map_err(|source| {
            ModelBuildError::Invalid {
                kind: K::NAME,
                source,
            }
        })
    }
}

/// Every kind the runtime can run: one list, in the `kinds` crate.
#[derive(Clone, Copy)]
pub struct Registry {
    pub controllers: &'static [&'static dyn DynControllerKind],
    pub models: &'static [&'static dyn DynModelKind],
}

impl Registry {
    pub fn controller(&self, name: &str) -> Option<&'static dyn DynControllerKind> {
        self.controllers.iter().copied().find(|k| k.name() == name)
    }

    pub fn model(&self, name: &str) -> Option<&'static dyn DynModelKind> {
        self.models.iter().copied().find(|k| k.name() == name)
    }

    /// The experiment `name` of any controller kind.
    pub fn experiment(&self, name: &str) -> Option<&'static Experiment> {
        self.experiments().find(|e| e.name == name)
    }

    /// Every controller kind's experiments.
    pub fn experiments(&self) -> impl Iterator<Item = &'static Experiment> + '_ {
        self.controllers.iter().flat_map(|k| k.experiments())
    }

    /// Every controller kind's scaled fleets, in registry order.
    pub fn scaled_fleets(&self) -> impl Iterator<Item = &'static ScaledFleet> + '_ {
        self.controllers.iter().flat_map(|k| k.scaled_fleets())
    }

    /// The scaled fleet `name`, or the registry's first without a name.
    pub fn scaled_fleet(&self, name: Option<&str>) -> Option<&'static ScaledFleet> {
        self.scaled_fleets()
            .find(|f| name.is_none_or(|name| f.name == name))
    }

    pub fn controller_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.controllers.iter().map(|k| k.name())
    }

    pub fn model_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.models.iter().map(|k| k.name())
    }

    /// The model kind that evaluates the disturbance `name` itself, if any does.
    pub fn disturbance_owner(&self, name: &str) -> Option<&'static dyn DynModelKind> {
        self.models
            .iter()
            .copied()
            .find(|k| k.own_disturbances().contains(&name))
    }
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("controllers", &self.controller_names().collect::<Vec<_>>())
            .field("models", &self.model_names().collect::<Vec<_>>())
            .finish()
    }
}

/// A validated plug-in section: the kind, and its parameters as the kind's bytes.
pub struct Plugged<K: ?Sized + 'static> {
    pub kind: &'static K,
    pub params: Vec<u8>,
}

macro_rules! plugged_by_name {
    ($dyn_kind:ty) => {
        impl std::fmt::Debug for $dyn_kind {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl Clone for Plugged<$dyn_kind> {
            fn clone(&self) -> Self {
                Self {
                    kind: self.kind,
                    params: self.params.clone(),
                }
            }
        }

        impl std::fmt::Debug for Plugged<$dyn_kind> {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.debug_struct("Plugged")
                    .field("kind", &self.kind.name())
                    .field("params", &format_args!("{} bytes", self.params.len()))
                    .finish()
            }
        }

        impl PartialEq for Plugged<$dyn_kind> {
            fn eq(&self, other: &Self) -> bool {
                self.kind.name() == other.kind.name() && self.params == other.params
            }
        }
    };
}

plugged_by_name!(dyn DynControllerKind);

impl Plugged<dyn DynControllerKind> {
    /// The `kind` name used in scenario files.
    pub fn kind_name(&self) -> &'static str {
        self.kind.name()
    }

    /// Whether the kind's analysis needs an undirected, connected communication graph.
    pub fn requires_connected_undirected_graph(&self) -> bool {
        self.kind.needs_connected_undirected_graph(&self.params)
    }

    /// Whether agents exchange trajectories: a decentralised controller has no neighbours at
    /// all, though the scenario's graph stays for the metrics.
    pub fn communicates(&self) -> bool {
        self.kind.communicates(&self.params)
    }
}
plugged_by_name!(dyn DynModelKind);
