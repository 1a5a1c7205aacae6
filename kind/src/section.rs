//! A kind's parameter section: one serde struct that is the TOML section, the validated value
//! and the wire payload. Decoding names the field that is wrong; the checks here are the ones
//! every section needs (finite positive numbers, integer ranges).

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_path_to_error::Segment;

/// What a parameter section must be: read from TOML (`deny_unknown_fields`, so a typo is an
/// error), compared, printed, and sent on the wire as it is.
pub trait Section:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static
{
}

impl<T> Section for T where
    T: Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static
{
}

/// A problem with one field of a (possibly merged) scenario document, before it is known which
/// file to blame: the scenario crate adds the file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct FieldError {
    /// Dotted path into the document (`controller.horizon`, `vessel[2].neighbours`).
    pub field: String,
    /// Phrased so that it reads after `field: `.
    pub reason: String,
}

impl FieldError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Joins a field path prefix and a relative path (`"vessel[1]"` + `"id"`,
/// `"model.a"` + `"[0]"`), so nested decoders can report absolute paths.
pub fn join_path(prefix: &str, rest: &str) -> String {
    if prefix.is_empty() {
        rest.to_string()
    } else if rest.is_empty() {
        prefix.to_string()
    } else if rest.starts_with('[') {
        format!("{prefix}{rest}")
    } else {
        format!("{prefix}.{rest}")
    }
}

/// Deserializes `value` into `T`, turning serde's error into a field path (relative to
/// `prefix`) and a reason.
///
/// serde reports "missing field `x`" at the enclosing struct, so the name is moved into the
/// path; for unknown fields serde_path_to_error already ends the path with the offending key.
/// Both then get a short reason (the list of expected names, if any, in parentheses).
pub fn decode<T: DeserializeOwned>(value: toml::Value, prefix: &str) -> Result<T, FieldError> {
    serde_path_to_error::deserialize(value).map_err(|err| {
        let field = join_path(prefix, &path_string(err.path()));
        let message = err.inner().message();
        let expected = message
            .split_once(", ")
            .map(|(_, r)| format!(" ({r})"))
            .unwrap_or_default();
        if let Some(name) = backticked_after(message, "missing field `") {
            return FieldError::new(join_path(&field, name), format!("missing field{expected}"));
        }
        if backticked_after(message, "unknown field `").is_some() {
            return FieldError::new(field, format!("unknown field{expected}"));
        }
        FieldError::new(field, message)
    })
}

/// The name between `marker` and the next backtick.
fn backticked_after<'a>(message: &'a str, marker: &str) -> Option<&'a str> {
    let rest = message.strip_prefix(marker)?;
    rest.split('`').next()
}

/// Formats a serde path as `a.b[2].c` (0-based indices).
fn path_string(path: &serde_path_to_error::Path) -> String {
    let mut out = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => out.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => out = join_path(&out, key),
            Segment::Unknown => out = join_path(&out, "?"),
        }
    }
    out
}

/// Requires a finite, strictly positive number (periods, bounds, weights).
pub fn positive(x: f64, field: &str) -> Result<f64, FieldError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(FieldError::new(field, format!("is {x}, must be > 0")))
    }
}

/// Requires a finite number >= 0 (physical coefficients that may vanish).
pub fn non_negative(x: f64, field: &str) -> Result<f64, FieldError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(FieldError::new(field, format!("is {x}, must be >= 0")))
    }
}

/// Requires `lo <= x <= hi` (integer settings, and numbers with a documented range).
pub fn in_range<T: PartialOrd + std::fmt::Display>(
    x: T,
    lo: T,
    hi: T,
    field: &str,
) -> Result<T, FieldError> {
    if lo <= x && x <= hi {
        Ok(x)
    } else {
        Err(FieldError::new(
            field,
            format!("is {x}, must be in {lo}..={hi}"),
        ))
    }
}

/// A number as an error message gives it: plainly, or in exponent form when that is shorter
/// (`1e308`, not its 309 digits).
pub fn number(x: f64) -> String {
    let plain = format!("{x}");
    let short = format!("{x:e}");
    if short.len() < plain.len() {
        short
    } else {
        plain
    }
}

/// Requires `lo <= x <= hi` of a real number; the reason gives the range and `unit`.
pub fn real_in_range(
    x: f64,
    (lo, hi): (f64, f64),
    unit: &str,
    field: &str,
) -> Result<f64, FieldError> {
    if (lo..=hi).contains(&x) {
        return Ok(x);
    }
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    Err(FieldError::new(
        field,
        format!(
            "is {}, must be in [{}, {}]{unit}",
            number(x),
            number(lo),
            number(hi)
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_path_handles_empty_and_index_parts() {
        assert_eq!(join_path("", "seed"), "seed");
        assert_eq!(join_path("model", ""), "model");
        assert_eq!(join_path("model.a", "[1]"), "model.a[1]");
        assert_eq!(join_path("vessel[0]", "id"), "vessel[0].id");
    }

    #[test]
    fn ranges_name_the_field_and_the_bounds() {
        assert_eq!(in_range(3, 1, 5, "x"), Ok(3));
        let error = in_range(0.5, 1.0, 2.0, "controller.q").unwrap_err();
        assert_eq!(error.field, "controller.q");
        assert_eq!(error.reason, "is 0.5, must be in 1..=2");
        assert!(positive(f64::NAN, "p").is_err());
        assert!(positive(0.0, "p").is_err());
        assert_eq!(non_negative(0.0, "p"), Ok(0.0));
    }
}
