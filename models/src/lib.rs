//! Vessel models: the [`VesselModel`] trait the plant steps as the truth, the one integrator
//! ([`integrate`]) and its form with an ancillary law ([`ancillary`]), and the thesis's models
//! shared by the plant and the agents (which predict with them). Pure functions, no allocation
//! in the thesis models' step functions.

pub mod ancillary;
pub mod integrate;
mod model;
pub mod vectors;

pub use ancillary::PeriodInput;
pub use model::{Advanced, ModelDisturbance, ModelShape, Quantity, VesselModel, DIVERGENCE_BOUND};
