//! `--set key=value`: one field of the merged document changed from the command line (`fleet
//! run`, `fleet sweep`). The value goes into the document before validation, so it is checked
//! exactly like the same value in the file, and `resolved_toml` records what ran.

use std::fmt;
use std::str::FromStr;

use toml::{Table, Value};

/// One `key=value`: a dotted path through the document's tables (`controller.horizon`,
/// `clock.mode`, `seed`) and a TOML value (`10`, `0.5`, `[1, 2]`, `true`). A value that is not
/// TOML is taken as a string, so `clock.mode=realtime` needs no quotes.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    path: Vec<String>,
    value: Value,
    text: String,
}

/// Why a `--set` argument is not a setting.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingError {
    #[error("`{0}` is not KEY=VALUE")]
    NoEquals(String),
    #[error("`{0}`: the key has an empty part (keys are dotted names such as controller.horizon)")]
    EmptyKey(String),
    #[error("`{0}`: `base` chains files and cannot be set from the command line")]
    Base(String),
}

impl FromStr for Setting {
    type Err = SettingError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (key, raw) = text
            .split_once('=')
            .ok_or_else(|| SettingError::NoEquals(text.to_string()))?;
        let path: Vec<String> = key
            .trim()
            .split('.')
            .map(|p| p.trim().to_string())
            .collect();
        if path.iter().any(String::is_empty) {
            return Err(SettingError::EmptyKey(text.to_string()));
        }
        if path.first().is_some_and(|p| p == "base") {
            return Err(SettingError::Base(text.to_string()));
        }
        Ok(Self {
            path,
            value: toml_value(raw.trim()),
            text: text.to_string(),
        })
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// `raw` as a TOML value, or as a string if it is not one.
fn toml_value(raw: &str) -> Value {
    toml::from_str::<Table>(&format!("value = {raw}"))
        .ok()
        .and_then(|mut table| table.remove("value"))
        .unwrap_or_else(|| Value::String(raw.to_string()))
}

impl Setting {
    /// The dotted key (`controller.horizon`).
    pub fn key(&self) -> String {
        self.path.join(".")
    }

    /// The value as it was given (`10`).
    pub fn value_text(&self) -> &str {
        self.text.split_once('=').map_or("", |(_, v)| v.trim())
    }

    /// Puts the value into `table`, creating the tables on its path; `Err` names the part of
    /// the path that is not a table.
    pub(crate) fn apply(&self, table: &mut Table) -> Result<(), String> {
        let (last, parents) = self.path.split_last().ok_or("empty key")?;
        let mut current = table;
        for (depth, part) in parents.iter().enumerate() {
            let entry = current
                .entry(part.clone())
                .or_insert_with(|| Value::Table(Table::new()));
            current = match entry {
                Value::Table(inner) => inner,
                other => {
                    let at = self.path[..=depth].join(".");
                    let what = if other.is_array() {
                        "an array (--set reaches the fields of tables only; set the whole array in a file)"
                    } else {
                        other.type_str()
                    };
                    return Err(format!("`{at}` is {what}, not a table"));
                }
            };
        }
        current.insert(last.clone(), self.value.clone());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn applied(document: &str, setting: &str) -> Result<Table, String> {
        let mut table: Table = toml::from_str(document).expect("toml");
        let setting: Setting = setting.parse().map_err(|e: SettingError| e.to_string())?;
        setting.apply(&mut table)?;
        Ok(table)
    }

    #[test]
    fn values_are_toml_or_else_strings_and_tables_are_created() {
        let table = applied("[controller]\nhorizon = 5\n", "controller.horizon=10").unwrap();
        assert_eq!(table["controller"]["horizon"], Value::Integer(10));
        let table = applied("", "clock.mode=realtime").unwrap();
        assert_eq!(table["clock"]["mode"], Value::String("realtime".into()));
        let table = applied("", "delays.bounds = [1, 3]").unwrap();
        assert_eq!(table["delays"]["bounds"].as_array().map(Vec::len), Some(2));
        let table = applied("", "seed=7").unwrap();
        assert_eq!(table["seed"], Value::Integer(7));
        let table = applied("", "name=\"x = y\"").unwrap();
        assert_eq!(table["name"], Value::String("x = y".into()));
    }

    #[test]
    fn bad_settings_say_what_is_wrong() {
        assert!(applied("", "horizon")
            .unwrap_err()
            .contains("not KEY=VALUE"));
        assert!(applied("", "controller..horizon=3")
            .unwrap_err()
            .contains("empty part"));
        assert!(applied("", "base=other.toml").unwrap_err().contains("base"));
        let error = applied("seed = 3\n", "seed.value=4").unwrap_err();
        assert!(error.contains("`seed` is integer, not a table"), "{error}");
        let error = applied("[[vessel]]\nid = 1\n", "vessel.id=2").unwrap_err();
        assert!(error.contains("`vessel` is an array"), "{error}");
    }
}
