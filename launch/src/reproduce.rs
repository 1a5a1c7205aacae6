//! `fleet reproduce NAME`: thesis experiments run side by side with the printed results.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use serde_json::Value;

use crate::run::{run_fleet, RunOptions};

pub async fn reproduce(name: &str, out: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("reproduce-{name}")));
    match kinds::REGISTRY.experiment(name) {
        Some(experiment) => run_kind_experiment(experiment, &out).await,
        None => {
            let known: Vec<&str> = kinds::REGISTRY.experiments().map(|e| e.name).collect();
            bail!("unknown experiment {name:?}; known: {}", known.join(", "))
        }
    }
}

/// A registry kind's experiment: its scenarios in order, then its report.
async fn run_kind_experiment(
    experiment: &kind::Experiment,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut results = Vec::new();
    for path in experiment.scenarios {
        let path = Path::new(path);
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .context("a scenario file name")?
            .to_string();
        let (summary, dir) = run_scenario_file(out, path, &stem).await?;
        results.push((stem, summary, dir));
    }
    let runs: Vec<kind::ExperimentRun<'_>> = results
        .iter()
        .map(|(scenario, summary, dir)| kind::ExperimentRun {
            scenario,
            summary,
            dir,
        })
        .collect();
    let report = (experiment.report)(&runs, out)
        .with_context(|| format!("the {} report", experiment.name))?;
    let accepted = results
        .iter()
        .all(|(_, summary, _)| (experiment.accepts)(summary));
    write_report(out, &report)?;
    Ok(if accepted {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Runs the scenario file `path` into `out/<name>`; returns its summary and results folder.
async fn run_scenario_file(
    out: &Path,
    path: &Path,
    name: &str,
) -> anyhow::Result<(Value, PathBuf)> {
    let path = path.to_path_buf();
    let scenario = scenario::load(&path, &kinds::REGISTRY)?;
    errln!("running {name} ...");
    let options = RunOptions {
        scenario: path,
        out: Some(out.join(name)),
        seed: None,
        verbose: false,
        // Its own folders: an earlier run of it is replaced.
        force: true,
        ..RunOptions::default()
    };
    let result = run_fleet(&options, &scenario).await?;
    let summary = result.summary.context("the run wrote no summary.json")?;
    Ok((summary, result.out))
}

/// Writes `REPORT.md` and prints it.
fn write_report(out: &Path, report: &str) -> anyhow::Result<()> {
    std::fs::write(out.join("REPORT.md"), report).context("writing REPORT.md")?;
    outln!("{report}");
    outln!("report: {}", out.join("REPORT.md").display());
    Ok(())
}
