//! The plug-in API of the fleet runtime: what a controller kind and a vessel model kind give
//! it, so that a new controller or model is one crate and one line in the registry (`kinds`).
//!
//! - [`ControllerKind`]: a `[controller]` section (one serde struct, [`Section`]), its
//!   validation against the [`Fleet`], the per-agent [`Controller`], its metrics and result
//!   files over a finished run ([`RunView`]), its `fleet reproduce` experiments
//!   ([`Experiment`]);
//! - [`ModelKind`]: a `[model]` section and the [`models::VesselModel`] it builds, which the
//!   plant steps as the truth;
//! - [`Registry`]: the kinds a build knows, looked up by name.
//!
//! The generic crates (scenario, coordinator, agent, plant) see only the erased forms
//! ([`DynControllerKind`], [`DynModelKind`]): a section crosses the wire as the kind's own
//! bytes behind its name. `docs/EXTENDING.md` walks through writing a kind.

pub mod checks;
pub mod controller;
mod csv_file;
pub mod experiment;
pub mod fleet;
pub mod matrix;
mod registry;
pub mod run;
pub mod section;
#[cfg(feature = "testing")]
pub mod testing;

pub use controller::{Controller, ControllerError, NeighbourInfo, StepContext, StepOutcome};
pub use csv_file::{csv_io_error, write_csv, write_csv_io};
pub use experiment::{Experiment, ExperimentRun, ScaledFleet};
pub use fleet::{Fleet, FleetLink, FleetVessel};
pub use models::ModelShape;
pub use registry::{
    ControllerKind, ControllerPlugin, DynControllerKind, DynModelKind, KindError, ModelBuildError,
    ModelKind, ModelPlugin, NoVesselTable, Plugged, Registry,
};
pub use run::{RunView, TrajectoryRecord};
pub use section::{FieldError, Section};

/// The results folder's `schema_version` (docs/RESULTS.md): raised whenever a key or column a
/// reader relies on is renamed, moved or changes meaning (adding one does not raise it). Here so
/// that every crate that writes or reads results (the coordinator, `fleet`, the figures, a
/// kind) agrees on it.
pub const RESULTS_SCHEMA_VERSION: u32 = 1;

/// A section's bytes as they cross the wire (the messages' codec, strict: nothing left over).
pub use msgs::{decode_section as decode_params, encode_section as encode_params};
