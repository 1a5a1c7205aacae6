//! The wire between the fleet's processes.
//!
//! Every message that crosses a process boundary is defined here, in a module named by its
//! direction (`plant_to_agent`, `agent_to_agent`, ...). Call sites use [`encode`] and [`decode`]
//! and never name the codec. Decoding is strict: a wrong protocol version, trailing bytes, a
//! length that does not match its dimension, or a NaN/infinity is an error, so a bad message is
//! dropped at the edge of the process that received it.

mod codec;
mod ids;
mod matrix;
mod packed;

pub mod agent_to_agent;
pub mod agent_to_coordinator;
pub mod agent_to_plant;
pub mod clock;
pub mod coordinator_to_all;
pub mod faults;
pub mod plant_to_agent;
pub mod plant_to_coordinator;

pub use codec::{
    decode, decode_section, encode, encode_into, encode_section, encoded_len, peek, DecodeError,
    Validate, ValidationError, PROTOCOL_VERSION,
};
pub use ids::{IdError, KindName, RunId, VesselId};
pub use matrix::{Matrix, StateVec};
