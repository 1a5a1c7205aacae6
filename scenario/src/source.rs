//! Turning files into one merged TOML table: reading, syntax errors, the
//! `base` chain, deep merging and the seed override.
//!
//! Errors here are [`ScenarioError`]s directly, because at this stage we know
//! exactly which file is at fault (a syntax error in a base names the base).

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use crate::error::ScenarioError;
use crate::limits::{MAX_BASE_DEPTH, MAX_FILE_BYTES};

/// The merged document of a child file and its bases.
#[derive(Debug)]
pub(crate) struct Merged {
    pub table: Table,
    /// The base files that were merged in, nearest first (empty without `base`).
    pub bases: Vec<PathBuf>,
}

impl Merged {
    /// Suffix for errors in the merged document, so users know a value may
    /// come from a base file rather than the file they are looking at.
    pub fn note(&self) -> String {
        if self.bases.is_empty() {
            return String::new();
        }
        let names: Vec<String> = self.bases.iter().map(|p| p.display().to_string()).collect();
        format!(" (after merging base {})", names.join(", "))
    }
}

/// Reads a file, blaming the pseudo-field `(file)` when that fails.
pub(crate) fn read(path: &Path) -> Result<String, ScenarioError> {
    read_text(path, MAX_FILE_BYTES).map_err(|problem| {
        let reason = match problem {
            FileProblem::Io(e) => format!("cannot read file: {e}"),
            other => other.to_string(),
        };
        ScenarioError::new(path, "(file)", reason)
    })
}

/// Why a file's text cannot be had.
#[derive(Debug, thiserror::Error)]
pub enum FileProblem {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("is not a regular file")]
    NotRegular,
    #[error("is larger than {} MiB", .limit >> 20)]
    TooLarge { limit: u64 },
    #[error("is not UTF-8 text")]
    NotText,
}

/// The text of a regular file of at most `limit` bytes; a device (`/dev/zero`, `/dev/full`
/// behind a link), a pipe or a folder is refused before it is read, so nothing is read
/// without end. Every file the runtime reads back goes through here.
pub fn read_text(path: &Path, limit: u64) -> Result<String, FileProblem> {
    use std::io::Read;
    let file = std::fs::File::open(path)?;
    if !file.metadata()?.is_file() {
        return Err(FileProblem::NotRegular);
    }
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(FileProblem::TooLarge { limit });
    }
    String::from_utf8(bytes).map_err(|_| FileProblem::NotText)
}

/// Parses TOML text, reporting syntax errors as field `(syntax)` with a
/// 1-based line and column (a byte span alone is useless to a person).
pub(crate) fn parse(text: &str, file: &Path) -> Result<Table, ScenarioError> {
    text.parse::<Table>().map_err(|e| {
        let position = e
            .span()
            .map(|span| {
                let (line, column) = line_column(text, span.start);
                format!("line {line}, column {column}: ")
            })
            .unwrap_or_default();
        let message = e.message().trim().replace('\n', "; ");
        ScenarioError::new(file, "(syntax)", format!("{position}{message}"))
    })
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut line = 1;
    let mut column = 1;
    for (index, ch) in text.char_indices() {
        if index >= offset {
            break;
        }
        if ch == '\n' {
            line += 1;
            column = 1;
        } else {
            column += 1;
        }
    }
    (line, column)
}

/// Parses `text` (the content of `origin`), follows its `base` chain, merges
/// everything and applies the seed override.
pub(crate) fn resolve(
    text: &str,
    origin: &Path,
    seed: Option<u64>,
) -> Result<Merged, ScenarioError> {
    let mut layers = vec![parse(text, origin)?];
    let mut files = vec![origin.to_path_buf()];
    while let (Some(layer), Some(current)) = (layers.last_mut(), files.last().cloned()) {
        let Some(base) = take_base(layer, &current)? else {
            break;
        };
        let base_path = base_path(&current, &base);
        check_chain(&files, &base_path, &current)?;
        let base_text = read_text(&base_path, MAX_FILE_BYTES).map_err(|problem| {
            let base = base_path.display();
            let reason = match problem {
                FileProblem::Io(e) => format!("cannot read base file {base}: {e}"),
                other => format!("base file {base} {other}"),
            };
            ScenarioError::new(&current, "base", reason)
        })?;
        layers.push(parse(&base_text, &base_path)?);
        files.push(base_path);
    }
    let mut table = Table::new();
    for layer in layers.into_iter().rev() {
        merge_into(&mut table, layer);
    }
    apply_seed(&mut table, seed, origin)?;
    files.remove(0);
    Ok(Merged {
        table,
        bases: files,
    })
}

/// Removes and returns the `base` key of a layer, which must be a string if
/// present (removed so the merged document is self-contained).
fn take_base(layer: &mut Table, file: &Path) -> Result<Option<String>, ScenarioError> {
    match layer.remove("base") {
        None => Ok(None),
        Some(Value::String(base)) => Ok(Some(base)),
        Some(other) => {
            let reason = format!(
                "expected a string (path of the base file), found {}",
                other.type_str()
            );
            Err(ScenarioError::new(file, "base", reason))
        }
    }
}

/// A base path is relative to the directory of the file that names it, so
/// scenario directories can be moved around as a whole.
fn base_path(current: &Path, base: &str) -> PathBuf {
    match current.parent() {
        Some(dir) => dir.join(base),
        None => PathBuf::from(base),
    }
}

/// The canonical path when it exists, so `./a.toml` and `a.toml` compare equal.
fn identity(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Errors if following `base_path` would exceed the depth limit or revisit
/// a file of the chain (naming the whole cycle, so it can be broken).
fn check_chain(files: &[PathBuf], base_path: &Path, current: &Path) -> Result<(), ScenarioError> {
    if files.len() > MAX_BASE_DEPTH {
        let reason = format!("chain of base files is deeper than {MAX_BASE_DEPTH}");
        return Err(ScenarioError::new(current, "base", reason));
    }
    let id = identity(base_path);
    let Some(start) = files.iter().position(|f| identity(f) == id) else {
        return Ok(());
    };
    let mut chain: Vec<String> = files
        .iter()
        .skip(start)
        .map(|f| f.display().to_string())
        .collect();
    chain.push(base_path.display().to_string());
    let reason = format!("cycle in base files: {}", chain.join(" -> "));
    Err(ScenarioError::new(current, "base", reason))
}

/// Deep-merges `overlay` into `target`: tables merge key by key, everything
/// else (including arrays such as `vessel`) is replaced whole, because
/// concatenating fleets or matrix rows is never what a scenario author means.
pub(crate) fn merge_into(target: &mut Table, overlay: Table) {
    for (key, value) in overlay {
        match (target.get_mut(&key), value) {
            (Some(Value::Table(existing)), Value::Table(child)) => merge_into(existing, child),
            (_, value) => {
                target.insert(key, value);
            }
        }
    }
}

/// Applies the CLI `--seed` override. TOML integers are i64, so larger seeds
/// cannot be stored in `resolved_toml` and are rejected rather than wrapped.
fn apply_seed(table: &mut Table, seed: Option<u64>, origin: &Path) -> Result<(), ScenarioError> {
    let Some(seed) = seed else { return Ok(()) };
    let value = i64::try_from(seed).map_err(|_| {
        let reason = format!(
            "seed override {seed} exceeds the TOML integer range (at most {})",
            i64::MAX
        );
        ScenarioError::new(origin, "seed", reason)
    })?;
    table.insert("seed".to_string(), Value::Integer(value));
    Ok(())
}

/// Applies the CLI `--clock` and `--time-scale` overrides to `[clock]` (created if absent; a
/// `clock` that is not a table is left for validation to refuse).
pub(crate) fn apply_clock(table: &mut Table, mode: Option<&str>, time_scale: Option<f64>) {
    if mode.is_none() && time_scale.is_none() {
        return;
    }
    let clock = table
        .entry("clock")
        .or_insert_with(|| Value::Table(Table::new()));
    let Value::Table(clock) = clock else { return };
    if let Some(mode) = mode {
        clock.insert("mode".to_string(), Value::String(mode.to_string()));
    }
    if let Some(scale) = time_scale {
        clock.insert("time_scale".to_string(), Value::Float(scale));
    }
}

/// `--group`: `[processes] agents_per_process`.
pub(crate) fn apply_group(table: &mut Table, agents_per_process: Option<u64>) {
    let Some(k) = agents_per_process else { return };
    let processes = table
        .entry("processes")
        .or_insert_with(|| Value::Table(Table::new()));
    if let Value::Table(processes) = processes {
        // Beyond i64 it is out of range anyway: validation says so.
        let k = i64::try_from(k).unwrap_or(i64::MAX);
        processes.insert("agents_per_process".to_string(), Value::Integer(k));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        parse(text, Path::new("t.toml")).expect("test TOML parses")
    }

    #[test]
    fn syntax_error_names_line_and_column() {
        let err = parse("a = 1\nb = = 2\n", Path::new("x.toml")).unwrap_err();
        assert_eq!(err.field, "(syntax)");
        assert!(err.reason.starts_with("line 2, column "), "{err}");
    }

    #[test]
    fn line_column_counts_characters() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("é\nx", 3), (2, 1));
    }

    #[test]
    fn merge_is_deep_for_tables_and_replaces_arrays() {
        let mut base = table("x = 1\n[t]\na = 1\nb = 2\n[[v]]\nid = 1\n[[v]]\nid = 2\n");
        let child = table("[t]\nb = 3\n[[v]]\nid = 9\n");
        merge_into(&mut base, child);
        assert_eq!(base["x"].as_integer(), Some(1));
        assert_eq!(base["t"]["a"].as_integer(), Some(1));
        assert_eq!(base["t"]["b"].as_integer(), Some(3));
        let v = base["v"].as_array().expect("array");
        assert_eq!(v.len(), 1);
        assert_eq!(v[0]["id"].as_integer(), Some(9));
    }

    #[test]
    fn scalar_replaces_table_and_vice_versa() {
        let mut base = table("[t]\na = 1\n");
        merge_into(&mut base, table("t = 5\n"));
        assert_eq!(base["t"].as_integer(), Some(5));
    }

    #[test]
    fn seed_override_is_inserted_and_range_checked() {
        let merged = resolve("seed = 1\n", Path::new("s.toml"), Some(42)).expect("resolves");
        assert_eq!(merged.table["seed"].as_integer(), Some(42));
        let err = resolve("seed = 1\n", Path::new("s.toml"), Some(u64::MAX)).unwrap_err();
        assert_eq!(err.field, "seed");
    }

    #[test]
    fn base_must_be_a_string() {
        let err = resolve("base = 3\n", Path::new("s.toml"), None).unwrap_err();
        assert_eq!(err.field, "base");
        assert!(err.reason.contains("expected a string"), "{err}");
    }

    #[test]
    fn missing_base_names_the_child_file() {
        let err = resolve(
            "base = \"does-not-exist.toml\"\n",
            Path::new("dir/s.toml"),
            None,
        )
        .unwrap_err();
        assert_eq!(err.file, PathBuf::from("dir/s.toml"));
        assert_eq!(err.field, "base");
        assert!(err.reason.contains("dir/does-not-exist.toml"), "{err}");
    }

    #[test]
    fn note_lists_bases() {
        let merged = Merged {
            table: Table::new(),
            bases: vec![PathBuf::from("b.toml"), PathBuf::from("c.toml")],
        };
        assert_eq!(merged.note(), " (after merging base b.toml, c.toml)");
    }
}
