//! Error types.
//!
//! Two levels exist on purpose: [`FieldError`] is what the decoding and
//! validation code produces (it only knows the dotted field path), and
//! [`ScenarioError`] is what callers see (it also knows which file to blame).
//! Keeping the file out of the inner layer lets the same validation code run
//! on a merged document whose fields came from several files.

use std::path::PathBuf;

/// A scenario file could not be loaded: which file, which field, and why.
///
/// `field` is a dotted path into the document (`controller.horizon`,
/// `vessel[2].neighbours`, 0-based array indices as in the file), or one of
/// the pseudo-fields `(file)` (the file could not be read) and `(syntax)`
/// (the file is not valid TOML; `reason` then starts with the line and column).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {field}: {reason}", file.display())]
pub struct ScenarioError {
    /// The file the user has to edit to fix the problem.
    pub file: PathBuf,
    /// Dotted path of the offending field.
    pub field: String,
    /// Human-readable explanation, phrased so it makes sense after `field: `.
    pub reason: String,
}

impl ScenarioError {
    /// Builds an error; a shorthand so call sites stay on one line.
    pub fn new(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Self {
            file: file.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

pub(crate) use kind::section::{join_path, FieldError};

impl ScenarioError {
    /// Attributes a field error to `file`, appending `note` (the "after merging base ..."
    /// hint) so users know the value may come from a base file.
    pub(crate) fn in_file(error: FieldError, file: PathBuf, note: &str) -> Self {
        Self {
            file,
            field: error.field,
            reason: format!("{}{note}", error.reason),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_is_file_field_reason() {
        let e = ScenarioError::new("a.toml", "controller.horizon", "must be >= 1");
        assert_eq!(e.to_string(), "a.toml: controller.horizon: must be >= 1");
    }
}
