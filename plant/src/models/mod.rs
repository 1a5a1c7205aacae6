//! Nonlinear vessel models, one file each.

pub mod auv;
