//! The agent: one OS process per vessel.
//!
//! [`controller`] holds the thesis's controllers (pure numerics, no IPC); [`inbox`] delays the
//! neighbours' broadcasts by each link's delay model; [`schedule`] decides at which ticks the
//! agent computes; [`runtime`] ties them to the bus.

pub mod controller;
pub mod inbox;
pub mod outbox;
pub mod runtime;
pub mod schedule;
mod setup;

pub use setup::controller_params;
