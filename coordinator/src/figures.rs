//! The figures of a run: the generic ones from the `figures` crate, and the chapters' own.

pub use ::figures::*;

pub use crate::figures_platoon as platoon;
