//! `fleet run`: start the coordinator, wait until it has served the scenario, start the plant
//! and the agents, show progress, and supervise every child until the run is over.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context};
use coordinator::progress::{self, Line};
use indicatif::{ProgressBar, ProgressStyle};
use msgs::RunId;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::sync::mpsc;

use crate::children::{self, FleetChild, SpawnSpec};
use crate::live::RegistryFile;
use crate::table;

const READY_TIMEOUT: Duration = Duration::from_secs(30);
const STOP_GRACE: Duration = Duration::from_secs(2);
/// After the coordinator is done, how long the others get to exit by themselves.
const EXIT_GRACE: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub scenario: PathBuf,
    pub out: Option<PathBuf>,
    pub seed: Option<u64>,
    pub verbose: bool,
    /// `--clock`, `--time-scale`: override the scenario's clock (docs/REALTIME.md).
    pub clock_mode: Option<scenario::ClockMode>,
    pub time_scale: Option<f64>,
}

impl RunOptions {
    /// What the command line changes in the scenario (the coordinator applies the same).
    pub fn overrides(&self) -> scenario::Overrides {
        scenario::Overrides {
            seed: self.seed,
            clock_mode: self.clock_mode,
            time_scale: self.time_scale,
        }
    }
}

/// What a finished run left.
#[derive(Debug)]
pub struct RunResult {
    pub out: PathBuf,
    pub completed: bool,
    pub summary: Option<serde_json::Value>,
}

/// A run id: the scenario's name made safe, the time, and fleet's pid (two fleets started in the
/// same second still differ).
fn run_id(name: &str) -> anyhow::Result<RunId> {
    let slug: String = name
        .to_ascii_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let seconds = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let suffix = format!("-{seconds}-{}", std::process::id());
    let keep = RunId::MAX_LEN - suffix.len();
    let slug = slug.get(..slug.len().min(keep)).unwrap_or("run");
    Ok(RunId::new(format!("{slug}{suffix}"))?)
}

pub async fn run_and_report(options: &RunOptions) -> anyhow::Result<ExitCode> {
    let scenario = match scenario::load_with(&options.scenario, &options.overrides()) {
        Ok(scenario) => scenario,
        Err(error) => {
            eprintln!("error: {error}");
            return Ok(ExitCode::from(2));
        }
    };
    let result = run_fleet(options, &scenario).await?;
    if let Some(summary) = &result.summary {
        println!("{}", table::summary_table(summary));
    }
    println!("results: {}", result.out.display());
    if result.completed {
        Ok(ExitCode::SUCCESS)
    } else {
        let reason = result
            .summary
            .as_ref()
            .and_then(|s| s["end_reason"].as_str())
            .unwrap_or("unknown")
            .to_string();
        eprintln!("error: the run did not complete: {reason}");
        Ok(ExitCode::FAILURE)
    }
}

/// Runs one scenario end to end; fails (after stopping every child) when a process dies.
pub async fn run_fleet(
    options: &RunOptions,
    scenario: &scenario::Scenario,
) -> anyhow::Result<RunResult> {
    let run = run_id(&scenario.name)?;
    let out = options.out.clone().unwrap_or_else(|| {
        let seconds = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from("runs").join(format!("{}-{seconds}", scenario.name))
    });
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let mut fleet = Fleet {
        children: Vec::new(),
        verbose: options.verbose,
        logs: logs.clone(),
        registry: RegistryFile::create(run.as_str(), &out)?,
    };
    eprintln!("run {run} (see it with `fleet ps {run}`)");
    let outcome = fleet.supervise(options, scenario, &run).await;
    fleet.stop().await;
    if let Err(error) = bus::cleanup_dead_nodes() {
        eprintln!("warning: cleaning up shared memory: {error}");
    }
    outcome?;
    let summary = std::fs::read_to_string(out.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let completed = summary
        .as_ref()
        .is_some_and(|s: &serde_json::Value| s["completed"] == true);
    Ok(RunResult {
        out,
        completed,
        summary,
    })
}

struct Fleet {
    children: Vec<FleetChild>,
    verbose: bool,
    logs: PathBuf,
    /// Lets `fleet ps|kill|stall|resume` find this run's processes; removed on drop.
    registry: RegistryFile,
}

impl Fleet {
    fn spawn(
        &mut self,
        name: String,
        binary: &str,
        args: Vec<String>,
        pipe_stdout: bool,
    ) -> anyhow::Result<()> {
        let spec = SpawnSpec {
            name,
            binary,
            args,
            logs_dir: &self.logs,
            verbose: self.verbose,
            pipe_stdout,
        };
        let child = children::spawn(spec)?;
        self.registry.add(&child.name, child.pid)?;
        self.children.push(child);
        Ok(())
    }

    async fn stop(&mut self) {
        children::stop_all(&mut self.children, STOP_GRACE).await;
    }

    async fn supervise(
        &mut self,
        options: &RunOptions,
        scenario: &scenario::Scenario,
        run: &RunId,
    ) -> anyhow::Result<()> {
        let out = self
            .logs
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let mut args = vec![
            "--scenario".into(),
            options.scenario.display().to_string(),
            "--run".into(),
            run.to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        if let Some(seed) = options.seed {
            args.extend(["--seed".into(), seed.to_string()]);
        }
        if let Some(mode) = options.clock_mode {
            args.extend(["--clock".into(), mode.name().into()]);
        }
        if let Some(scale) = options.time_scale {
            args.extend(["--time-scale".into(), scale.to_string()]);
        }
        self.spawn("coordinator".into(), "coordinator", args, true)?;
        let mut lines = self.coordinator_lines()?;
        self.wait_ready(&mut lines).await?;

        self.spawn(
            "plant".into(),
            "plant",
            vec!["--run".into(), run.to_string()],
            false,
        )?;
        for vessel in &scenario.vessels {
            let args = vec![
                "--run".into(),
                run.to_string(),
                "--id".into(),
                vessel.id.to_string(),
            ];
            self.spawn(format!("agent-{}", vessel.id), "agent", args, false)?;
        }
        let bar = progress_bar(scenario.duration_ticks, self.verbose);
        let result = self.watch(&mut lines, &bar).await;
        bar.finish_and_clear();
        result
    }

    fn coordinator_lines(&mut self) -> anyhow::Result<mpsc::UnboundedReceiver<Line>> {
        let stdout = self.children[0]
            .child
            .stdout
            .take()
            .context("coordinator stdout not piped")?;
        let (sender, receiver) = mpsc::unbounded_channel();
        tokio::spawn(async move {
            let mut reader = BufReader::new(stdout).lines();
            while let Ok(Some(line)) = reader.next_line().await {
                if let Some(parsed) = progress::parse(&line) {
                    if sender.send(parsed).is_err() {
                        break;
                    }
                }
            }
        });
        Ok(receiver)
    }

    async fn wait_ready(
        &mut self,
        lines: &mut mpsc::UnboundedReceiver<Line>,
    ) -> anyhow::Result<()> {
        let wait = async {
            while let Some(line) = lines.recv().await {
                if line == Line::Ready {
                    return true;
                }
            }
            false
        };
        match tokio::time::timeout(READY_TIMEOUT, wait).await {
            Ok(true) => Ok(()),
            _ => {
                let coordinator = &mut self.children[0];
                let status = coordinator
                    .child
                    .try_wait()
                    .ok()
                    .flatten()
                    .map_or("still running".into(), children::describe);
                bail!(
                    "the coordinator did not get ready ({status})\n{}",
                    children::log_tail(coordinator, 20)
                )
            }
        }
    }

    /// Until every child has exited: progress lines, Ctrl-C, and children that die.
    async fn watch(
        &mut self,
        lines: &mut mpsc::UnboundedReceiver<Line>,
        bar: &ProgressBar,
    ) -> anyhow::Result<()> {
        let mut coordinator_done: Option<tokio::time::Instant> = None;
        let ctrl_c = tokio::signal::ctrl_c();
        tokio::pin!(ctrl_c);
        loop {
            tokio::select! {
                _ = &mut ctrl_c => bail!("interrupted: every process of the fleet was stopped"),
                Some(line) = lines.recv() => {
                    if let Line::Progress { tick, .. } = line {
                        bar.set_position(tick);
                    }
                }
                _ = tokio::time::sleep(Duration::from_millis(50)) => {}
            }
            if let Some(failure) = self.first_failure(coordinator_done.is_some())? {
                bail!(failure);
            }
            if coordinator_done.is_none() && self.children[0].child.try_wait()?.is_some() {
                coordinator_done = Some(tokio::time::Instant::now());
            }
            if self.all_exited()? {
                return Ok(());
            }
            if coordinator_done.is_some_and(|t| t.elapsed() > EXIT_GRACE) {
                return Ok(());
            }
        }
    }

    /// A child that ended abnormally: a signal, or a non-zero status from a plant or agent (the
    /// coordinator's non-zero status only says the run did not complete; the summary says why).
    fn first_failure(&mut self, coordinator_done: bool) -> anyhow::Result<Option<String>> {
        for child in &mut self.children {
            let Some(status) = child.child.try_wait()? else {
                continue;
            };
            let abnormal =
                status.code().is_none() || (child.name != "coordinator" && !status.success());
            if abnormal && !(coordinator_done && status.code().is_none()) {
                return Ok(Some(format!(
                    "process {} (pid {}) {}\n{}",
                    child.name,
                    child.pid,
                    children::describe(status),
                    children::log_tail(child, 20)
                )));
            }
        }
        Ok(None)
    }

    fn all_exited(&mut self) -> anyhow::Result<bool> {
        for child in &mut self.children {
            if child.child.try_wait()?.is_none() {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

fn progress_bar(total: u64, verbose: bool) -> ProgressBar {
    if verbose {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} tick {pos}/{len} [{bar:40}] {elapsed_precise}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}
