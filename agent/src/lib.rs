//! The agent: one OS process per vessel, or per group of vessels.
//!
//! The controllers are the kinds' (crate `kind`, listed by `kinds`); [`inbox`] delays the
//! neighbours' broadcasts by each link's delay model; [`schedule`] decides at which ticks the
//! agent computes; [`step_core`] is what a controller sees at a tick and the step itself, which
//! the lockstep and real-time loops and the in-process runner share; [`runtime`] is one agent
//! on the bus; `group` the agents of a process and what they share; [`lockstep`] drives them
//! at the plant's ticks, [`realtime`] each on its own timer ([`own_clock`]) with wall-clock
//! delays ([`wall_inbox`]); [`slowed`] makes a controller artificially slow, for the tests of
//! compute budgets.

mod first_step;
mod group;
pub mod inbox;
pub mod lockstep;
pub mod outbox;
pub mod own_clock;
mod ports;
pub mod realtime;
pub mod runtime;
pub mod schedule;
mod setup;
pub mod slowed;
pub mod step_core;
mod tick;
pub mod wall_inbox;

pub use ports::receive_setups;
pub use runtime::{AgentError, Start};
pub use setup::build_controller;
