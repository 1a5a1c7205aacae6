//! The plant: owner of the vessels' true states and of the fleet's clock.
//!
//! [`dynamics`] steps each vessel (discrete models exactly, continuous ones with RK4 sub-steps),
//! [`disturbance`] produces the scenario's disturbance signals from seeded per-vessel streams,
//! [`vessel`] holds each vessel's state and the input sequence its agent sent last, and
//! [`lockstep`] runs the tick protocol over the bus, [`realtime`] the wall-clock one.

pub mod disturbance;
pub mod dynamics;
pub mod lockstep;
mod ready;
pub mod realtime;
mod roster;
pub mod vessel;
