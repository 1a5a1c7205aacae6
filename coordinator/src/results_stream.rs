//! `trajectories.csv` written as the run goes: every [`FLUSH_PERIOD`] the ticks recorded since
//! the last flush are appended and flushed, so a coordinator that dies leaves the file
//! complete up to its last flush. The end of the run appends the rest; the bytes are those of
//! the whole file written at once (rows by tick, then vessel).

use std::fs::File;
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
    header: Vec<String>,
    /// `None` once a write failed (the failure is kept) or the plant's ticks came out of
    /// order (the whole file is written at the end instead).
    writer: Option<csv::Writer<File>>,
    failure: Option<WriteFailure>,
    /// Records written so far, and the last one's tick.
    streamed: usize,
    last_tick: Option<u64>,
    last_flush: Instant,
}

impl TrajectoryStream {
    /// Creates `dir/trajectories.csv` with its header (the folder too, if need be).
    pub fn create(dir: &Path, scenario: &Scenario) -> Self {
        let path = dir.join(FILE);
        let opened = std::fs::create_dir_all(dir).and_then(|()| File::create(&path));
        let mut stream = Self {
            path,
            header: results::trajectory_header(scenario),
            writer: None,
            failure: None,
            streamed: 0,
            last_tick: None,
            last_flush: Instant::now(),
        };
        match opened {
            Ok(file) => {
                let mut writer = csv::Writer::from_writer(file);
                match writer.write_record(&stream.header) {
                    Ok(()) => stream.writer = Some(writer),
                    Err(error) => stream.failed(kind::csv_io_error(error)),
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
        if let Some(Err(error)) = self.writer.as_mut().map(csv::Writer::flush) {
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
        let written = File::create(&self.path).and_then(|file| {
            let mut writer = csv::Writer::from_writer(file);
            writer
                .write_record(&self.header)
                .map_err(kind::csv_io_error)?;
            for record in sorted {
                write_rows(&mut writer, record).map_err(kind::csv_io_error)?;
            }
            writer.flush()
        });
        written.map_err(|error| WriteFailure::io(FILE, error))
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
            if let Err(error) = write_rows(writer, record) {
                self.failed(kind::csv_io_error(error));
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

/// One tick's rows, by vessel, numbers in their shortest round-trip form.
fn write_rows<W: std::io::Write>(
    writer: &mut csv::Writer<W>,
    record: &TickRecord,
) -> csv::Result<()> {
    let mut rows: Vec<_> = record.rows.iter().collect();
    rows.sort_by_key(|row| row.vessel);
    let mut integer = itoa::Buffer::new();
    for row in rows {
        writer.write_field(integer.format(record.tick))?;
        results::write_number(writer, record.time_s)?;
        writer.write_field(integer.format(row.vessel.get()))?;
        for &value in row.state.iter().chain(&row.input).chain(&row.disturbance) {
            results::write_number(writer, value)?;
        }
        writer.write_record(None::<&[u8]>)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::plant_to_coordinator::{InputSource, VesselRow};
    use msgs::VesselId;

    fn record(tick: u64, vessels: &[u64]) -> TickRecord {
        TickRecord {
            tick,
            time_s: tick as f64 * 0.1,
            rows: vessels
                .iter()
                .map(|&id| VesselRow {
                    vessel: VesselId::new(id).expect("valid id"),
                    state: vec![id as f64, 4.11e-23],
                    input: vec![-0.5],
                    disturbance: vec![0.0, 1e300],
                    input_source: InputSource::Fresh,
                    substeps: None,
                })
                .collect(),
            late: Vec::new(),
        }
    }

    /// The header names the model's components; numbers are short and rows sorted by vessel.
    #[test]
    fn the_file_is_named_after_the_model_and_sorted_by_vessel() {
        let scenario = scenario::load_str(
            crate::test_fleet::THREE_VESSELS,
            Path::new("three.toml"),
            None,
            &crate::test_fleet::REGISTRY,
        )
        .expect("valid");
        let dir = std::env::temp_dir().join(format!("dmpc-stream-{}", std::process::id()));
        let stream = TrajectoryStream::create(&dir, &scenario);
        stream
            .finish(&[record(0, &[2, 1]), record(3, &[1])])
            .expect("written");
        let text = std::fs::read_to_string(dir.join(FILE)).expect("read");
        std::fs::remove_dir_all(&dir).expect("removed");
        assert_eq!(
            text,
            "tick,time_s,vessel,x1,x2,u1,w_x1,w_x2\n\
             0,0.0,1,1.0,4.11e-23,-0.5,0.0,1e300\n\
             0,0.0,2,2.0,4.11e-23,-0.5,0.0,1e300\n\
             3,0.30000000000000004,1,1.0,4.11e-23,-0.5,0.0,1e300\n"
        );
    }
}
