//! Chapter-specific vessel models, one file each.

pub mod surge;
