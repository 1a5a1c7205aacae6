//! A run's generic figures (states and inputs) redrawn from its results folder alone, as PNG
//! or SVG: what `fleet plot` draws, for one run or several overlaid.
//!
//! What is read: `summary.json` (`scenario`, `metrics.input_bound`, and, from
//! `schema_version` 1 on, the `model` block's state and input names and units) and
//! `trajectories.csv` (header `tick,time_s,vessel,` then the model's names; a run without a
//! `model` block has `x1..xn,u1..um,w1..wd` and no units). A figure of up to
//! [`LINES_UP_TO`] vessels draws each vessel; beyond that the median, the 10-90 % and
//! min-max bands and the [`OUTLIERS`] vessels farthest from the median, named.

mod compose;
mod load;
mod spread;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

pub use compose::{Figure, LINES_UP_TO, OUTLIERS};
pub use load::SCHEMA_VERSION;

use crate::layered::StackedFigure;
use crate::output::render_as;
pub use crate::output::Format;
use crate::{ensure_font, FigureError};
use compose::Composed;
use load::RunData;

/// Why a run's figures could not be drawn. Every variant names the file or folder at fault.
#[derive(Debug, thiserror::Error)]
pub enum RunFigureError {
    #[error(
        "{dir} is not a run's results folder: it has neither summary.json nor trajectories.csv"
    )]
    NotARun { dir: PathBuf },
    #[error("{path} is missing")]
    MissingFile { path: PathBuf },
    #[error("{path} is not a regular file")]
    NotAFile { path: PathBuf },
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a run summary: {source}")]
    Summary {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{path} has schema_version {version}; this fleet reads up to {SCHEMA_VERSION}")]
    NewerSchema { path: PathBuf, version: u64 },
    #[error("{path} is not valid CSV: {source}")]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    #[error("{path}: column {index} should be {expected}, {}", found_text(.found))]
    Column {
        path: PathBuf,
        /// 1-based, as a spreadsheet counts.
        index: usize,
        expected: String,
        found: Option<String>,
    },
    #[error("{path} line {line}: column `{column}` holds `{value}`, not a number of its type")]
    Value {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
    },
    #[error("{path} has no rows")]
    NoRows { path: PathBuf },
    #[error("unknown figure `{name}` (known: {})", known_figures())]
    UnknownFigure { name: String },
    #[error("{dir}'s model has no {figure}")]
    NoSuchColumns { dir: PathBuf, figure: &'static str },
    #[error("{first} and {other} cannot be overlaid: {reason}")]
    Mismatch {
        first: PathBuf,
        other: PathBuf,
        reason: String,
    },
    #[error("no run to draw")]
    NoRuns,
    #[error("cannot create the figures folder {dir}: {source}")]
    CreateDir {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Figure(#[from] FigureError),
}

fn found_text(found: &Option<String>) -> String {
    match found {
        Some(name) => format!("found `{name}`"),
        None => "found none".to_string(),
    }
}

/// The names `only` takes, comma-separated.
fn known_figures() -> String {
    let names: Vec<&str> = Figure::ALL.iter().map(|f| f.name()).collect();
    names.join(", ")
}

/// The figure named `name`, or an error listing the known ones.
pub fn figure_named(name: &str) -> Result<Figure, RunFigureError> {
    Figure::ALL
        .into_iter()
        .find(|f| f.name() == name)
        .ok_or_else(|| RunFigureError::UnknownFigure { name: name.into() })
}

/// Redraws the run in `run_dir`'s figures into `out_dir` (created if need be) as
/// `states.<format>` and `inputs.<format>`, or only the figure named `only` ("states",
/// "inputs"); returns the files written. A model without inputs has no inputs figure (an
/// error only when it is asked for by name).
pub fn draw(
    run_dir: &Path,
    out_dir: &Path,
    format: Format,
    only: Option<&str>,
) -> Result<Vec<PathBuf>, RunFigureError> {
    draw_runs(&[run_dir], out_dir, format, only)
}

/// As [`draw`] for one run; several are overlaid, a colour per run, its folder's name in the
/// legend (with more than [`LINES_UP_TO`] vessels, each run's median and 10-90 % band). The
/// runs must have the same model.
pub fn draw_runs(
    run_dirs: &[&Path],
    out_dir: &Path,
    format: Format,
    only: Option<&str>,
) -> Result<Vec<PathBuf>, RunFigureError> {
    let figures = match only {
        Some(name) => vec![figure_named(name)?],
        None => Figure::ALL.to_vec(),
    };
    let runs = run_dirs
        .iter()
        .map(|dir| load::load(dir))
        .collect::<Result<Vec<_>, _>>()?;
    check_same_model(run_dirs, &runs)?;
    ensure_font()?;
    std::fs::create_dir_all(out_dir).map_err(|source| RunFigureError::CreateDir {
        dir: out_dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    for figure in figures {
        let composed = match runs.as_slice() {
            [] => return Err(RunFigureError::NoRuns),
            [run] => compose::one_run(run, figure),
            several => compose::overlay(several, figure),
        };
        let Some(composed) = composed else {
            if only.is_some() {
                return Err(RunFigureError::NoSuchColumns {
                    dir: run_dirs[0].to_path_buf(),
                    figure: figure.name(),
                });
            }
            continue;
        };
        let path = out_dir.join(format!("{}.{}", figure.name(), format.extension()));
        render_as(&path, format, &layout(composed)?)?;
        written.push(path);
    }
    Ok(written)
}

fn layout(composed: Composed) -> Result<StackedFigure, FigureError> {
    StackedFigure::new(composed.title, composed.legend, composed.panels).map_err(|e| {
        FigureError::Drawing {
            path: PathBuf::from("(legend layout)"),
            source: Box::new(e),
        }
    })
}

/// Overlaid runs share their state and input dimensions, and their model's kind where both
/// name it.
fn check_same_model(dirs: &[&Path], runs: &[RunData]) -> Result<(), RunFigureError> {
    let (Some(first), Some(first_dir)) = (runs.first(), dirs.first()) else {
        return Err(RunFigureError::NoRuns);
    };
    for (run, dir) in runs.iter().zip(dirs).skip(1) {
        let (a, b) = (&first.model, &run.model);
        let reason = if a.states.len() != b.states.len() || a.inputs.len() != b.inputs.len() {
            Some(format!(
                "{} states and {} inputs against {} and {}",
                a.states.len(),
                a.inputs.len(),
                b.states.len(),
                b.inputs.len()
            ))
        } else if let (Some(ka), Some(kb)) = (&a.kind, &b.kind) {
            (ka != kb).then(|| format!("model `{ka}` against `{kb}`"))
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(RunFigureError::Mismatch {
                first: first_dir.to_path_buf(),
                other: dir.to_path_buf(),
                reason,
            });
        }
    }
    Ok(())
}
