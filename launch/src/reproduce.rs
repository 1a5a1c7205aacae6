//! `fleet reproduce NAME`: thesis experiments run side by side with the printed results.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;

pub async fn reproduce(
    name: &str,
    out: Option<PathBuf>,
    scenarios: &Path,
) -> anyhow::Result<ExitCode> {
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("reproduce-{name}")));
    match name {
        "ch4" => crate::reproduce_ch4::run(&out, scenarios).await,
        "table-5.1" => crate::reproduce_ch5::run(&out, scenarios).await,
        other => bail!("unknown experiment {other:?}; known: ch4, table-5.1"),
    }
}
