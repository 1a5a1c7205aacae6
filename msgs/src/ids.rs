//! Validated identifiers. A value of these types is always well formed, so the rest of the
//! code never re-checks a run id or a vessel id.

use std::fmt;

use serde::{Deserialize, Deserializer, Serialize};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IdError {
    #[error("run id {0:?} must be 1-40 characters of a-z, 0-9 and '-'")]
    BadRunId(String),
    #[error("vessel id must be between 1 and 65535, got {0}")]
    BadVesselId(u64),
    #[error("kind name {0:?} must be 1-40 characters of a-z, 0-9 and '_', starting with a letter")]
    BadKindName(String),
}

/// Names one fleet run. It is part of every service name and of the shared-memory prefix, so it
/// is restricted to characters that are valid in both.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct RunId(String);

impl RunId {
    pub const MAX_LEN: usize = 40;

    pub fn new(value: impl Into<String>) -> Result<Self, IdError> {
        let value = value.into();
        let valid_char = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-';
        if value.is_empty() || value.len() > Self::MAX_LEN || !value.chars().all(valid_char) {
            return Err(IdError::BadRunId(value));
        }
        Ok(Self(value))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for RunId {
    type Err = IdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

impl<'de> Deserialize<'de> for RunId {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let raw = String::deserialize(deserializer)?;
        Self::new(raw).map_err(serde::de::Error::custom)
    }
}

/// One vessel, and the agent process that controls it. Never zero: id 0 is reserved for a
/// virtual leader in later chapters of the thesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct VesselId(u16);

impl VesselId {
    /// The smallest id.
    pub const FIRST: VesselId = VesselId(1);

    pub fn new(value: u64) -> Result<Self, IdError> {
        match u16::try_from(value) {
            Ok(id) if id > 0 => Ok(Self(id)),
            _ => Err(IdError::BadVesselId(value)),
        }
    }

    pub fn get(self) -> u16 {
        self.0
    }
}

impl fmt::Display for VesselId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::str::FromStr for VesselId {
    type Err = IdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let value: u64 = s.parse().map_err(|_| IdError::BadVesselId(0))?;
        Self::new(value)
    }
}

impl<'de> Deserialize<'de> for VesselId {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let raw = u16::deserialize(deserializer)?;
        Self::new(u64::from(raw)).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_restricted() {
        assert!(RunId::new("ring-20261214").is_ok());
        for bad in ["", "Upper", "with space", "dots.", &"x".repeat(41)] {
            assert!(RunId::new(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn vessel_zero_and_overflow_are_rejected() {
        assert!(VesselId::new(0).is_err());
        assert!(VesselId::new(70_000).is_err());
        assert_eq!(VesselId::new(7).map(VesselId::get), Ok(7));
    }
}

/// Names a controller kind or a vessel model kind (the `kind` of a scenario's `[controller]` or
/// `[model]` section), as the registry lists it.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct KindName(String);

impl KindName {
    pub const MAX_LEN: usize = 40;

    pub fn new(value: impl Into<String>) -> Result<Self, IdError> {
        let value = value.into();
        let valid_char = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_';
        let starts_with_letter = value.starts_with(|c: char| c.is_ascii_lowercase());
        if !starts_with_letter || value.len() > Self::MAX_LEN || !value.chars().all(valid_char) {
            return Err(IdError::BadKindName(value));
        }
        Ok(Self(value))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for KindName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for KindName {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let raw = String::deserialize(deserializer)?;
        Self::new(raw).map_err(serde::de::Error::custom)
    }
}
