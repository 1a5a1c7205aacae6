//! Vessel models shared by the plant (which integrates them as the truth) and the agents
//! (which predict with them). Pure functions, no allocation in the step functions.

pub mod auv;
pub mod oscillator;
pub mod vectors;

pub use oscillator::Oscillator;
