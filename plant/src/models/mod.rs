//! Chapter-specific vessel models.

pub mod surge;
