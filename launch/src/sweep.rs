//! `fleet sweep`: one scenario over seeds and a grid of settings, each run a `fleet run` of its
//! own (processes as usual, `--jobs` of them at once), then `sweep.csv` and `sweep.json`.
//!
//! Every run's scenario is loaded before the first starts, so a bad value stops the sweep with
//! the file's own error and the run it belongs to. A run that fails, or is infeasible, is a row
//! that says so. Ctrl-C or SIGTERM stops the running fleets (each stops its processes and
//! writes what it has) and starts no more; the rows written so far are kept.

use std::path::{Path, PathBuf};
use std::process::{ExitCode, Stdio};
use std::time::Instant;

use anyhow::Context;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use scenario::Setting;
use tokio::process::{Child, Command};
use tokio::signal::unix::{signal, SignalKind};
use tokio::task::JoinSet;

use crate::sweep_plan::{describe, GridAxis, Plan, PlannedRun};
use crate::sweep_results::{self, RunRow};

/// What `fleet sweep` was asked for.
#[derive(Debug)]
pub struct SweepOptions {
    pub scenario: PathBuf,
    /// `None`: the scenario's own seed.
    pub seeds: Option<Vec<u64>>,
    pub sets: Vec<Setting>,
    pub grid: Vec<GridAxis>,
    pub jobs: usize,
    pub out: PathBuf,
    pub force: bool,
}

pub async fn sweep(options: &SweepOptions) -> anyhow::Result<ExitCode> {
    let base = scenario::load_with(
        &options.scenario,
        &scenario::Overrides {
            sets: options.sets.clone(),
            ..scenario::Overrides::default()
        },
        &kinds::REGISTRY,
    );
    let base = match base {
        Ok(base) => base,
        Err(error) => {
            errln!("error: {error}");
            return Ok(ExitCode::from(2));
        }
    };
    let seeds = options.seeds.clone().unwrap_or_else(|| vec![base.seed]);
    let plan = match Plan::new(&seeds, &options.sets, &options.grid, &options.out)
        .and_then(|plan| plan.check(&options.scenario).map(|()| plan))
    {
        Ok(plan) => plan,
        Err(error) => {
            errln!("error: {error}");
            return Ok(ExitCode::from(2));
        }
    };
    crate::out_dir::prepare(&options.out, options.force)?;
    let logs = options.out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    errln!(
        "sweep of {}: {} runs ({} grid points x {} seeds), {} at a time",
        base.name,
        plan.runs.len(),
        plan.points.len(),
        seeds.len(),
        options.jobs
    );
    let (rows, interrupted) = run_all(options, &plan, &logs).await?;
    let csv_path = options.out.join("sweep.csv");
    sweep_results::write_csv(&csv_path, &plan, &rows)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let summary = sweep_results::summary(&base.name, &seeds, &plan, &rows);
    let json_path = options.out.join("sweep.json");
    let text = serde_json::to_string_pretty(&summary)? + "\n";
    std::fs::write(&json_path, text).with_context(|| format!("writing {}", json_path.display()))?;
    print_points(&summary);
    outln!("results: {} (sweep.csv, sweep.json)", options.out.display());
    if interrupted {
        errln!(
            "interrupted: {} of {} runs done",
            rows.len(),
            plan.runs.len()
        );
        return Ok(ExitCode::FAILURE);
    }
    let failed = rows.iter().filter(|r| !r.completed).count();
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        errln!(
            "{failed} of {} runs did not complete (sweep.csv says why)",
            rows.len()
        );
        ExitCode::FAILURE
    })
}

/// Runs the plan `options.jobs` at a time; the rows in run order, and whether a signal stopped
/// it.
async fn run_all(
    options: &SweepOptions,
    plan: &Plan,
    logs: &Path,
) -> anyhow::Result<(Vec<RunRow>, bool)> {
    let mut interrupt = signal(SignalKind::interrupt()).context("handling Ctrl-C")?;
    let mut terminate = signal(SignalKind::terminate()).context("handling SIGTERM")?;
    let mut pending = plan.runs.iter();
    let mut running: JoinSet<(usize, String)> = JoinSet::new();
    let mut pids: Vec<(usize, u32)> = Vec::new();
    let mut rows = Vec::new();
    let mut interrupted = false;
    let started = Instant::now();
    loop {
        while !interrupted && running.len() < options.jobs.max(1) {
            let Some(run) = pending.next() else { break };
            let mut child = start(&options.scenario, run, logs)?;
            if let Some(pid) = child.id() {
                pids.push((run.index, pid));
            }
            let index = run.index;
            running.spawn(async move { (index, exit_text(child.wait().await)) });
        }
        let next = tokio::select! {
            next = running.join_next() => next,
            _ = interrupt.recv() => { interrupted = stop(&pids); continue; }
            _ = terminate.recv() => { interrupted = stop(&pids); continue; }
        };
        let Some(joined) = next else { break };
        let (index, exit) = joined.context("a sweep task")?;
        pids.retain(|(i, _)| *i != index);
        let run = &plan.runs[index - 1];
        let summary = crate::summary::read(&run.out);
        let why = format!("no summary.json: fleet {exit} (see logs/run-{index:04}.txt)");
        let row = RunRow::new(run, summary.as_ref(), &why);
        errln!(
            "run {index}/{} (seed {}, {}): {} [{:.1} s]",
            plan.runs.len(),
            run.seed,
            describe(&plan.points[run.point]),
            row.end_reason,
            started.elapsed().as_secs_f64()
        );
        rows.push(row);
    }
    rows.sort_by_key(|r| r.index);
    Ok((rows, interrupted))
}

/// `fleet run` for one planned run, its output into `logs/run-NNNN.txt`.
fn start(scenario: &Path, run: &PlannedRun, logs: &Path) -> anyhow::Result<Child> {
    let log_path = logs.join(format!("run-{:04}.txt", run.index));
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("creating {}", log_path.display()))?;
    let exe = std::env::current_exe().context("finding the fleet binary")?;
    let mut command = Command::new(exe);
    command
        .arg("run")
        .arg(scenario)
        .args(["--seed", &run.seed.to_string(), "--force", "--out"])
        .arg(&run.out);
    for setting in &run.sets {
        command.arg("--set").arg(setting.to_string());
    }
    command
        .stdin(Stdio::null())
        .stdout(log.try_clone().context("the run's log")?)
        .stderr(log)
        .kill_on_drop(true);
    command.spawn().context("starting fleet run")
}

fn exit_text(status: std::io::Result<std::process::ExitStatus>) -> String {
    match status {
        Ok(status) => status.to_string(),
        Err(error) => format!("could not be waited for: {error}"),
    }
}

/// Asks every running fleet to stop (each stops its processes and writes its summary).
fn stop(pids: &[(usize, u32)]) -> bool {
    errln!(
        "stopping the {} running fleets; no more runs start",
        pids.len()
    );
    for &(_, pid) in pids {
        if let Ok(raw) = i32::try_from(pid) {
            let _ = kill(Pid::from_raw(raw), Signal::SIGTERM);
        }
    }
    true
}

/// One line per grid point: how many runs completed, and the first few of the kind's metrics
/// as mean and 95 % interval.
fn print_points(summary: &serde_json::Value) {
    let Some(points) = summary["points"].as_array() else {
        return;
    };
    for point in points {
        let mut line = format!(
            "{}: {}/{} completed",
            point["label"].as_str().unwrap_or("-"),
            point["completed"],
            point["runs"]
        );
        let metrics = point["numbers"].as_object().into_iter().flatten();
        // The kind's own metrics: what the sweep is usually about.
        const KIND: &str = "controller.metrics.";
        for (name, stats) in metrics.filter(|(n, _)| n.starts_with(KIND)).take(3) {
            if let Some(mean) = stats["mean"].as_f64() {
                line.push_str(&format!(
                    "; {} {}",
                    &name[KIND.len()..],
                    crate::table::short(&serde_json::json!(mean))
                ));
                if let (Some(lo), Some(hi)) = (stats["ci95"][0].as_f64(), stats["ci95"][1].as_f64())
                {
                    line.push_str(&format!(
                        " [{}, {}]",
                        crate::table::short(&serde_json::json!(lo)),
                        crate::table::short(&serde_json::json!(hi))
                    ));
                }
            }
        }
        outln!("{line}");
    }
}
