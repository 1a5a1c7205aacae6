//! Generic numerics for the controller kinds: what every kind that solves with Clarabel shares.
//!
//! - [`status`]: Clarabel's termination status as the wire's `SolveStatus`.

pub mod status;
