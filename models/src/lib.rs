//! Vessel models: the [`VesselModel`] trait the plant steps as the truth, the one integrator
//! ([`integrate`]), and the thesis's models shared by the plant and the agents (which predict
//! with them). Pure functions, no allocation in the thesis models' step functions.

pub mod integrate;
mod model;
pub mod vectors;

pub use model::{ModelDisturbance, ModelShape, Quantity, VesselModel, DIVERGENCE_BOUND};
