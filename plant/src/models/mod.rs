//! Chapter-specific vessel models, one file each.

pub mod auv;
pub mod surge;
