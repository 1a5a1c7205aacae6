//! The figures of a run: the generic ones from the `figures` crate (a kind draws its own).

pub use ::figures::*;
