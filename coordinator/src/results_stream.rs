//! `trajectories.csv` written as the run goes: every [`FLUSH_PERIOD`] the ticks recorded since
//! the last flush are appended and flushed, so a coordinator that dies leaves the file
//! complete up to its last flush. The end of the run appends the rest; the bytes are those of
//! the whole file written at once (rows by tick, then vessel).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use msgs::plant_to_coordinator::TickRecord;
use scenario::Scenario;

use crate::results_dir::WriteFailure;

/// How much of a run a dead coordinator may lose.
pub const FLUSH_PERIOD: Duration = Duration::from_secs(1);
const FILE: &str = "trajectories.csv";

#[derive(Debug)]
pub struct TrajectoryStream {
    path: PathBuf,
    header: String,
    /// `None` once a write failed (the failure is kept) or the plant's ticks came out of
    /// order (the whole file is written at the end instead).
    writer: Option<BufWriter<File>>,
    failure: Option<WriteFailure>,
    /// Records written so far, and the last one's tick.
    streamed: usize,
    last_tick: Option<u64>,
    last_flush: Instant,
    line: String,
}

impl TrajectoryStream {
    /// Creates `dir/trajectories.csv` with its header (the folder too, if need be).
    pub fn create(dir: &Path, scenario: &Scenario) -> Self {
        let header = header(
            scenario.state_dim,
            scenario.input_dim,
            scenario.model.disturbance_dim(),
        );
        let path = dir.join(FILE);
        let opened = std::fs::create_dir_all(dir).and_then(|()| File::create(&path));
        let mut stream = Self {
            path,
            header,
            writer: None,
            failure: None,
            streamed: 0,
            last_tick: None,
            last_flush: Instant::now(),
            line: String::new(),
        };
        match opened {
            Ok(file) => {
                let mut writer = BufWriter::new(file);
                match writer.write_all(stream.header.as_bytes()) {
                    Ok(()) => stream.writer = Some(writer),
                    Err(error) => stream.failed(error),
                }
            }
            Err(error) => stream.failed(error),
        }
        stream
    }

    /// Appends and flushes what was recorded since the last flush, once a period.
    pub fn flush_due(&mut self, records: &[TickRecord]) {
        if self.last_flush.elapsed() < FLUSH_PERIOD {
            return;
        }
        self.last_flush = Instant::now();
        self.append(records);
        if let Some(Err(error)) = self.writer.as_mut().map(BufWriter::flush) {
            self.failed(error);
        }
    }

    /// The rest of the run, and the file's end. A write failure is returned (once).
    pub fn finish(mut self, records: &[TickRecord]) -> Result<(), WriteFailure> {
        self.append(records);
        if let Some(mut writer) = self.writer.take() {
            writer
                .flush()
                .map_err(|error| WriteFailure::io(FILE, error))?;
            return Ok(());
        }
        if let Some(failure) = self.failure.take() {
            return Err(failure);
        }
        // Ticks out of order: the whole file, sorted, at once.
        let mut sorted: Vec<&TickRecord> = records.iter().collect();
        sorted.sort_by_key(|r| r.tick);
        let mut text = self.header.clone();
        for record in sorted {
            push_rows(&mut text, record);
        }
        std::fs::write(&self.path, text).map_err(|error| WriteFailure::io(FILE, error))
    }

    fn append(&mut self, records: &[TickRecord]) {
        let Some(writer) = self.writer.as_mut() else {
            return;
        };
        for record in records.get(self.streamed..).unwrap_or_default() {
            if self.last_tick.is_some_and(|last| record.tick <= last) {
                tracing::warn!(
                    tick = record.tick,
                    "plant ticks out of order: trajectories.csv is written at the end"
                );
                self.writer = None;
                return;
            }
            self.line.clear();
            push_rows(&mut self.line, record);
            if let Err(error) = writer.write_all(self.line.as_bytes()) {
                self.failed(error);
                return;
            }
            self.last_tick = Some(record.tick);
            self.streamed += 1;
        }
    }

    fn failed(&mut self, error: std::io::Error) {
        let failure = WriteFailure::io(FILE, error);
        tracing::error!(%failure, "trajectories.csv is no longer written");
        self.writer = None;
        self.failure = Some(failure);
    }
}

/// `d` is the disturbance dimension (the state dimension unless the model has its own).
fn header(n: usize, m: usize, d: usize) -> String {
    let mut out = String::from("tick,time_s,vessel");
    (1..=n).for_each(|i| write!(out, ",x{i}").unwrap_or(()));
    (1..=m).for_each(|i| write!(out, ",u{i}").unwrap_or(()));
    (1..=d).for_each(|i| write!(out, ",w{i}").unwrap_or(()));
    out.push('\n');
    out
}

/// One tick's rows, by vessel, with Rust's shortest round-trip float format.
fn push_rows(out: &mut String, record: &TickRecord) {
    let mut rows: Vec<_> = record.rows.iter().collect();
    rows.sort_by_key(|row| row.vessel);
    for row in rows {
        let _ = write!(
            out,
            "{},{},{}",
            record.tick,
            record.time_s,
            row.vessel.get()
        );
        for value in row.state.iter().chain(&row.input).chain(&row.disturbance) {
            let _ = write!(out, ",{value}");
        }
        out.push('\n');
    }
}
