//! A run's results folder read back: `summary.json` (the scenario's name, the model's names
//! and units, the input bound) and `trajectories.csv` (every vessel's states and inputs).

use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::path::Path;

use serde::Deserialize;

use super::RunFigureError;

pub(crate) const SUMMARY: &str = "summary.json";
pub(crate) const TRAJECTORIES: &str = "trajectories.csv";
/// The newest `summary.json` layout this reads: the one this build writes.
pub const SCHEMA_VERSION: u64 = kind::RESULTS_SCHEMA_VERSION as u64;
/// The columns in front of the model's in `trajectories.csv`.
const LEADING: [&str; 3] = ["tick", "time_s", "vessel"];

/// A state, input or disturbance column: its name and unit (`None`: none, or not known).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub(crate) struct Column {
    pub name: String,
    pub unit: Option<String>,
}

impl Column {
    /// "x [m]", or just the name without a unit.
    pub(crate) fn axis_label(&self) -> String {
        match self.unit.as_deref() {
            Some(unit) if !unit.is_empty() => format!("{} [{unit}]", self.name),
            _ => self.name.clone(),
        }
    }

    /// The columns `x1..xn` a run without a model block has.
    fn positional(symbol: char, count: usize) -> Vec<Column> {
        (1..=count)
            .map(|i| Column {
                name: format!("{symbol}{i}"),
                unit: None,
            })
            .collect()
    }
}

/// `summary.json`'s `model` block: the model's kind and its columns' names and units.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub(crate) struct Model {
    /// `None` for a run from before `summary.json` had a `model` block.
    #[serde(default)]
    pub kind: Option<String>,
    pub states: Vec<Column>,
    pub inputs: Vec<Column>,
    #[serde(default)]
    pub disturbances: Vec<Column>,
}

impl Model {
    fn names(&self) -> impl Iterator<Item = &str> + '_ {
        let columns = self
            .states
            .iter()
            .chain(&self.inputs)
            .chain(&self.disturbances);
        columns.map(|c| c.name.as_str())
    }

    /// The same dimensions with the positional names `x1.., u1.., w1..`.
    fn positional(&self) -> Model {
        Model {
            kind: None,
            states: Column::positional('x', self.states.len()),
            inputs: Column::positional('u', self.inputs.len()),
            disturbances: Column::positional('w', self.disturbances.len()),
        }
    }
}

/// The fields of `summary.json` the figures need; the rest is ignored.
#[derive(Debug, Deserialize)]
struct Summary {
    #[serde(default)]
    schema_version: Option<u64>,
    #[serde(default)]
    scenario: Option<String>,
    #[serde(default)]
    model: Option<Model>,
    #[serde(default)]
    metrics: Option<Metrics>,
}

#[derive(Debug, Deserialize)]
struct Metrics {
    /// `null` (no bound: JSON has no infinity) or absent reads as `None`.
    #[serde(default)]
    input_bound: Option<f64>,
}

/// One vessel's rows in tick order; `values[k][r]` is component `k` (states, then inputs) of
/// row `r`.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct VesselTrack {
    pub ticks: Vec<u64>,
    pub times: Vec<f64>,
    pub values: Vec<Vec<f64>>,
}

/// What the figures of one run are drawn from.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RunData {
    /// The results folder's name, which names the run in an overlay's legend.
    pub label: String,
    /// The scenario's name (`summary.json` `scenario`), for titles.
    pub scenario: String,
    pub model: Model,
    /// `summary.json` `metrics.input_bound`, if finite.
    pub input_bound: Option<f64>,
    /// By vessel id.
    pub vessels: BTreeMap<u16, VesselTrack>,
}

/// Reads the run in `dir`.
pub(crate) fn load(dir: &Path) -> Result<RunData, RunFigureError> {
    let (summary_path, csv_path) = (dir.join(SUMMARY), dir.join(TRAJECTORIES));
    if !summary_path.is_file() && !csv_path.is_file() {
        return Err(RunFigureError::NotARun {
            dir: dir.to_path_buf(),
        });
    }
    let summary = read_summary(&summary_path)?;
    let mut reader = open_csv(&csv_path)?;
    let header = reader
        .headers()
        .map_err(|source| csv_error(&csv_path, source))?
        .clone();
    let model = model_of(&csv_path, &header, summary.model)?;
    let vessels = read_rows(
        &csv_path,
        &mut reader,
        &header,
        model.states.len() + model.inputs.len(),
    )?;
    Ok(RunData {
        label: folder_label(dir),
        scenario: summary.scenario.unwrap_or_else(|| folder_label(dir)),
        model,
        input_bound: summary
            .metrics
            .and_then(|m| m.input_bound)
            .filter(|b| b.is_finite())
            .map(f64::abs),
        vessels,
    })
}

/// The folder's own name ("." and ".." resolved), or the path as given if it has none.
fn folder_label(dir: &Path) -> String {
    let resolved = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    resolved.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

fn read_summary(path: &Path) -> Result<Summary, RunFigureError> {
    let mut text = String::new();
    std::io::Read::read_to_string(&mut open_regular(path)?, &mut text)
        .map_err(|source| read_error(path, source))?;
    let summary: Summary =
        serde_json::from_str(&text).map_err(|source| RunFigureError::Summary {
            path: path.to_path_buf(),
            source,
        })?;
    match summary.schema_version {
        Some(version) if version > SCHEMA_VERSION => Err(RunFigureError::NewerSchema {
            path: path.to_path_buf(),
            version,
        }),
        _ => Ok(summary),
    }
}

fn read_error(path: &Path, source: std::io::Error) -> RunFigureError {
    if source.kind() == ErrorKind::NotFound {
        RunFigureError::MissingFile {
            path: path.to_path_buf(),
        }
    } else {
        RunFigureError::Read {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// `path` opened if it is a regular file: a device behind a results file's name (`/dev/full`
/// in the full-disk tests) would be read without end.
fn open_regular(path: &Path) -> Result<std::fs::File, RunFigureError> {
    let file = std::fs::File::open(path).map_err(|source| read_error(path, source))?;
    let metadata = file.metadata().map_err(|source| read_error(path, source))?;
    if !metadata.is_file() {
        return Err(RunFigureError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    Ok(file)
}

fn open_csv(path: &Path) -> Result<csv::Reader<std::fs::File>, RunFigureError> {
    let file = open_regular(path)?;
    Ok(csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(file))
}

fn csv_error(path: &Path, source: csv::Error) -> RunFigureError {
    RunFigureError::Csv {
        path: path.to_path_buf(),
        source,
    }
}

/// The model the header's columns are: the summary's `model` block's names (or, from a run
/// written before the header carried them, `x1..` with the block's dimensions); without a
/// block, the positional columns `x1..xn, u1..um, w1..wd` the header lists.
fn model_of(
    path: &Path,
    header: &csv::StringRecord,
    block: Option<Model>,
) -> Result<Model, RunFigureError> {
    for (index, expected) in LEADING.iter().enumerate() {
        expect_column(path, header, index, expected)?;
    }
    let Some(model) = block else {
        return positional_model(path, header);
    };
    let found: Vec<&str> = header.iter().skip(LEADING.len()).collect();
    if found == model.positional().names().collect::<Vec<_>>() {
        return Ok(model);
    }
    for (offset, expected) in model.names().enumerate() {
        expect_column(path, header, LEADING.len() + offset, expected)?;
    }
    let expected = LEADING.len() + model.names().count();
    match header.get(expected) {
        Some(extra) => Err(RunFigureError::Column {
            path: path.to_path_buf(),
            index: expected + 1,
            expected: "no further column (the model block lists no more)".into(),
            found: Some(extra.to_string()),
        }),
        None => Ok(model),
    }
}

fn expect_column(
    path: &Path,
    header: &csv::StringRecord,
    index: usize,
    expected: &str,
) -> Result<(), RunFigureError> {
    match header.get(index) {
        Some(found) if found == expected => Ok(()),
        found => Err(RunFigureError::Column {
            path: path.to_path_buf(),
            index: index + 1,
            expected: format!("`{expected}`"),
            found: found.map(str::to_string),
        }),
    }
}

/// `x1..xn`, then `u1..um`, then `w1..wd`, each numbered from 1 (an older run's header).
fn positional_model(path: &Path, header: &csv::StringRecord) -> Result<Model, RunFigureError> {
    let mut counts = [0usize; 3];
    let mut group = 0;
    for (index, name) in header.iter().enumerate().skip(LEADING.len()) {
        let fits = |g: usize| name == format!("{}{}", ['x', 'u', 'w'][g], counts[g] + 1);
        match (group..3).find(|&g| fits(g)) {
            Some(g) => {
                group = g;
                counts[g] += 1;
            }
            None => {
                return Err(RunFigureError::Column {
                    path: path.to_path_buf(),
                    index: index + 1,
                    expected: "x1..xn, u1..um, w1..wd in order (summary.json has no model block)"
                        .into(),
                    found: Some(name.to_string()),
                })
            }
        }
    }
    Ok(Model {
        kind: None,
        states: Column::positional('x', counts[0]),
        inputs: Column::positional('u', counts[1]),
        disturbances: Column::positional('w', counts[2]),
    })
}

/// Every row's tick, time, vessel and first `components` model columns, by vessel, in tick
/// order. Numbers are read as `f64` in any form Rust parses (`1e-23`, `NaN`, `inf`).
fn read_rows(
    path: &Path,
    reader: &mut csv::Reader<std::fs::File>,
    header: &csv::StringRecord,
    components: usize,
) -> Result<BTreeMap<u16, VesselTrack>, RunFigureError> {
    let mut vessels: BTreeMap<u16, VesselTrack> = BTreeMap::new();
    let mut record = csv::StringRecord::new();
    while reader
        .read_record(&mut record)
        .map_err(|source| csv_error(path, source))?
    {
        let field = Field {
            path,
            header,
            record: &record,
        };
        let vessel: u16 = field.parse(2)?;
        let track = vessels.entry(vessel).or_insert_with(|| VesselTrack {
            values: vec![Vec::new(); components],
            ..VesselTrack::default()
        });
        track.ticks.push(field.parse(0)?);
        track.times.push(field.parse(1)?);
        for (k, column) in track.values.iter_mut().enumerate() {
            column.push(field.parse(LEADING.len() + k)?);
        }
    }
    if vessels.is_empty() {
        return Err(RunFigureError::NoRows {
            path: path.to_path_buf(),
        });
    }
    vessels.values_mut().for_each(sort_by_tick);
    Ok(vessels)
}

/// One CSV record, for reading its fields with errors that say where.
struct Field<'a> {
    path: &'a Path,
    header: &'a csv::StringRecord,
    record: &'a csv::StringRecord,
}

impl Field<'_> {
    fn parse<T: std::str::FromStr>(&self, index: usize) -> Result<T, RunFigureError> {
        let text = self.record.get(index).unwrap_or("");
        text.trim().parse().map_err(|_| RunFigureError::Value {
            path: self.path.to_path_buf(),
            line: self.record.position().map_or(0, csv::Position::line),
            column: self.header.get(index).unwrap_or("?").to_string(),
            value: text.to_string(),
        })
    }
}

/// The file is written tick by tick; should a run's rows be out of order, they are sorted.
fn sort_by_tick(track: &mut VesselTrack) {
    if track.ticks.is_sorted() {
        return;
    }
    let mut order: Vec<usize> = (0..track.ticks.len()).collect();
    order.sort_by_key(|&r| track.ticks[r]);
    let reorder = |column: &[f64]| order.iter().map(|&r| column[r]).collect::<Vec<f64>>();
    track.times = reorder(&track.times);
    track.values = track.values.iter().map(|c| reorder(c)).collect();
    track.ticks = order.iter().map(|&r| track.ticks[r]).collect();
}
