//! Logging set-up shared by every process of the fleet: a `tracing` subscriber writing to the
//! process's own file in the results directory, optionally mirrored to stderr (`fleet run -v`).

use std::fs::File;
use std::path::Path;
use std::sync::Mutex;

use tracing_subscriber::fmt::writer::MakeWriterExt;
use tracing_subscriber::EnvFilter;

/// Installs the global subscriber. The level comes from `RUST_LOG` (default `info`). Every line
/// carries the process's name (`process=agent-3`), so mirrored logs of a fleet can be told apart;
/// keep the returned guard for the life of the process.
pub fn init(
    process: &str,
    log_file: Option<&Path>,
    mirror_to_stderr: bool,
) -> std::io::Result<tracing::span::EnteredSpan> {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_target(false);
    let result = match (log_file, mirror_to_stderr) {
        (Some(path), mirror) => {
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)?;
            }
            let file = Mutex::new(File::create(path)?);
            if mirror {
                builder.with_writer(file.and(std::io::stderr)).try_init()
            } else {
                builder.with_writer(file).try_init()
            }
        }
        (None, _) => builder.with_writer(std::io::stderr).try_init(),
    };
    // A second init in one process (tests) keeps the first subscriber; that is fine.
    let _ = result;
    Ok(tracing::info_span!("fleet", process).entered())
}

/// Logs a process's final error before it is returned from `main`, so that it is in the log
/// file too, where `fleet` looks when a process fails.
pub fn logged<T, E: std::fmt::Display>(result: Result<T, E>) -> Result<T, E> {
    if let Err(error) = &result {
        tracing::error!("{error:#}");
    }
    result
}
