//! The results folder as the coordinator writes it: every file is attempted, a write that
//! fails is recorded and the others still go out, so a full disk or a broken file loses as
//! little as it can and the summary names what was lost.

use std::path::{Path, PathBuf};

/// A results file that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteFailure {
    #[error("disk full writing {file}")]
    DiskFull { file: String },
    #[error("writing {file}: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("the {kind} controller's results: {source}")]
    Kind {
        kind: &'static str,
        #[source]
        source: kind::KindError,
    },
}

impl WriteFailure {
    /// `file` (a name inside the results folder) could not be written.
    pub fn io(file: &str, source: std::io::Error) -> Self {
        let file = file.to_string();
        if source.kind() == std::io::ErrorKind::StorageFull {
            WriteFailure::DiskFull { file }
        } else {
            WriteFailure::Io { file, source }
        }
    }
}

/// The folder and what failed in it so far.
#[derive(Debug)]
pub struct ResultsDir {
    path: PathBuf,
    failures: Vec<WriteFailure>,
}

impl ResultsDir {
    /// The folder (and its `figures/`), created if need be; a folder that cannot be made is
    /// the first failure, and every write after it fails too and is recorded.
    pub fn create(path: &Path) -> Self {
        let mut dir = Self {
            path: path.to_path_buf(),
            failures: Vec::new(),
        };
        if let Err(source) = std::fs::create_dir_all(path.join("figures")) {
            dir.failed(WriteFailure::io(&path.display().to_string(), source));
        }
        dir
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `contents` to `name`; a failure is recorded (and logged), never returned.
    pub fn write(&mut self, name: &str, contents: &str) {
        if let Err(source) = std::fs::write(self.path.join(name), contents) {
            self.failed(WriteFailure::io(name, source));
        }
    }

    /// Writes `name` as a CSV file: `header`, then each row serialized in order (its fields
    /// those of the header; numbers in their shortest round-trip form). A failure is recorded.
    pub fn write_csv<R: serde::Serialize>(
        &mut self,
        name: &str,
        header: &[&str],
        rows: impl IntoIterator<Item = R>,
    ) {
        if let Err(error) = kind::write_csv_io(&self.path.join(name), header, rows) {
            self.failed(WriteFailure::io(name, error));
        }
    }

    /// Like [`ResultsDir::write`], but a failure is returned instead of recorded: the summary,
    /// whose own failure cannot be written into it.
    pub fn write_last(&self, name: &str, contents: &str) -> Result<(), WriteFailure> {
        std::fs::write(self.path.join(name), contents)
            .map_err(|source| WriteFailure::io(name, source))
    }

    pub fn failed(&mut self, failure: WriteFailure) {
        tracing::error!(%failure, "a results file was not written");
        self.failures.push(failure);
    }

    pub fn failures(&self) -> &[WriteFailure] {
        &self.failures
    }
}
