//! Shared-memory hygiene: each run gets a prefix of its own ([`bus::files::RunPrefix`]: the
//! base prefix and this `fleet`'s pid and start time), so that everything a run leaves can be
//! found by name and removed without being read, corrupted or not. The run's own files go
//! when it ends, however it ended; a dead run's go with the next `fleet run` or `fleet clean`.
//! A live run's are never touched.

use std::process::ExitCode;

use bus::files::{self, RunPrefix};

use crate::live::ProcessId;

/// The prefix the processes of a run owned by this `fleet` use.
pub fn own_run_prefix() -> anyhow::Result<String> {
    let own = std::process::id();
    let process = ProcessId::of(own)
        .ok_or_else(|| anyhow::anyhow!("reading /proc/{own}/stat for this run's prefix"))?;
    Ok(RunPrefix {
        pid: process.pid,
        start: process.start,
    }
    .under(&bus::prefix()))
}

/// Removes the files of every run under the base prefix whose `fleet` is gone. Returns how
/// many runs and files went.
pub fn remove_dead_runs() -> (usize, usize) {
    let base = bus::prefix();
    let mut runs = 0;
    let mut removed = 0;
    for run in RunPrefix::all_under(&base) {
        let owner = ProcessId {
            pid: run.pid,
            start: run.start,
        };
        if !owner.is_alive() {
            runs += 1;
            removed += files::remove_files_of_prefix(&run.under(&base));
        }
    }
    (runs, removed)
}

/// `fleet clean`: the files of dead runs, and what crashed processes started by hand left.
pub fn clean() -> anyhow::Result<ExitCode> {
    let (runs, removed) = remove_dead_runs();
    outln!("removed {removed} files of {runs} runs whose fleet is gone");
    match bus::cleanup_dead_nodes() {
        Ok(nodes) => outln!("removed {nodes} dead nodes of processes started without fleet"),
        Err(error) => errln!("warning: looking for dead nodes: {error}"),
    }
    Ok(ExitCode::SUCCESS)
}
