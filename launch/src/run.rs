//! `fleet run`: start the coordinator, wait until it has served the scenario, start the plant
//! and the agents, show progress, and supervise every child until the run is over.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context};
use coordinator::progress::{self, FromLauncher, Line};
use indicatif::{ProgressBar, ProgressStyle};
use msgs::RunId;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::signal::unix::{signal, SignalKind};
use tokio::sync::mpsc;

use crate::children::{self, FleetChild, SpawnSpec};
use crate::live::RegistryFile;
use crate::table;

const READY_TIMEOUT: Duration = Duration::from_secs(30);
const STOP_GRACE: Duration = Duration::from_secs(2);
/// How long a stopped coordinator may take to write its results before it is killed.
const RESULTS_GRACE: Duration = Duration::from_secs(30);
/// After the coordinator is done, how long the others get to exit by themselves.
const EXIT_GRACE: Duration = Duration::from_secs(5);
/// After the plant or the coordinator died, how long the others get to leave by themselves.
const EXIT_AFTER_FAILURE: Duration = Duration::from_secs(2);
/// How often the watch asks each child whether it ended. It woke for every progress line, one
/// a tick: at 500 ticks a second, a hundred agents' `wait4`s were 1.8 % of the fleet's
/// samples (HISTORY.md 3.11). A death is noticed at most this much later.
const CHILDREN_CHECK_PERIOD: Duration = Duration::from_millis(20);
/// The watch's wake-up when nothing else comes.
const WATCH_POLL: Duration = Duration::from_millis(50);

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub scenario: PathBuf,
    pub out: Option<PathBuf>,
    pub seed: Option<u64>,
    pub verbose: bool,
    /// `--clock`, `--time-scale`: override the scenario's clock (docs/REALTIME.md).
    pub clock_mode: Option<scenario::ClockMode>,
    pub time_scale: Option<f64>,
    /// `--agent-nice`: how much lower the agents' scheduling priority is than the plant's and
    /// the coordinator's (`None`: [`AGENT_NICE`]).
    pub agent_nice: Option<u8>,
    /// `--group`: agents per agent process (`None`: the scenario's).
    pub group: Option<u64>,
    /// `--set key=value`: fields of the scenario changed for this run.
    pub sets: Vec<scenario::Setting>,
    /// `--force`: empty `out` first if it holds an earlier run's results (else it is refused).
    pub force: bool,
}

/// The agents' default niceness above `fleet`'s own. The plant is the fleet's physical world
/// and its clock: with a thousand agents runnable after a tick, at equal priority it waited
/// tens of milliseconds for a core between its own steps and published the first real-time
/// ticks 100-170 ms late (docs/REALTIME.md "Priorities"). Any user may lower the priority of
/// their own processes, so this needs no privilege.
pub const AGENT_NICE: u8 = 10;

impl RunOptions {
    /// What the command line changes in the scenario (the coordinator applies the same).
    pub fn overrides(&self) -> scenario::Overrides {
        scenario::Overrides {
            seed: self.seed,
            clock_mode: self.clock_mode,
            time_scale: self.time_scale,
            agents_per_process: self.group,
            sets: self.sets.clone(),
        }
    }
}

/// What a finished run left.
#[derive(Debug)]
pub struct RunResult {
    pub out: PathBuf,
    pub completed: bool,
    pub summary: Option<serde_json::Value>,
    /// Why the coordinator could not write `summary.json`, if it said.
    pub results_lost: Option<String>,
    /// `fleet` was asked to stop (Ctrl-C, SIGTERM) during the run.
    pub interrupted: bool,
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
    let scenario =
        match scenario::load_with(&options.scenario, &options.overrides(), &kinds::REGISTRY) {
            Ok(scenario) => scenario,
            Err(error) => {
                errln!("error: {error}");
                return Ok(ExitCode::from(2));
            }
        };
    if options.time_scale.is_some() && scenario.clock.mode == scenario::ClockMode::Lockstep {
        errln!(
            "error: --time-scale sets the real-time clock's speed, and this run is lockstep \
             (add --clock realtime)"
        );
        return Ok(ExitCode::from(2));
    }
    let result = run_fleet(options, &scenario).await?;
    if let Some(summary) = &result.summary {
        outln!("{}", table::summary_table(summary));
    }
    outln!("results: {}", result.out.display());
    if result.completed {
        Ok(ExitCode::SUCCESS)
    } else {
        let reason = match (&result.summary, &result.results_lost) {
            (Some(summary), _) => summary["end_reason"]
                .as_str()
                .unwrap_or("unknown")
                .to_string(),
            (None, Some(lost)) => format!("no summary.json was written: {lost}"),
            (None, None) => "no summary.json was written (see logs/coordinator.log)".to_string(),
        };
        errln!("error: the run did not complete: {reason}");
        Ok(ExitCode::FAILURE)
    }
}

/// `fleet` was asked to stop (Ctrl-C, SIGTERM): its children are stopped, the coordinator
/// first, which writes what it collected.
#[derive(Debug, thiserror::Error)]
#[error("interrupted by {0}: every process of the fleet was stopped")]
struct Interrupted(&'static str);

/// Runs one scenario end to end; fails (after stopping every child) when a process dies.
pub async fn run_fleet(
    options: &RunOptions,
    scenario: &scenario::Scenario,
) -> anyhow::Result<RunResult> {
    let run = run_id(&scenario.name)?;
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| crate::out_dir::default_for(&scenario.name, SystemTime::now()));
    crate::out_dir::prepare(&out, options.force)?;
    let (dead_runs, files) = crate::shm::remove_dead_runs();
    if dead_runs > 0 {
        errln!("removed {files} shared-memory files of {dead_runs} runs whose fleet is gone");
    }
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let mut fleet = Fleet {
        children: Vec::new(),
        verbose: options.verbose,
        agent_nice: options.agent_nice.unwrap_or(AGENT_NICE),
        logs: logs.clone(),
        registry: RegistryFile::create(run.as_str(), &out)?,
        run: run.clone(),
        coordinator_stdin: None,
        faults: scenario.faults.clone(),
        resumes: Vec::new(),
        stall_clock: match scenario.clock.mode {
            scenario::ClockMode::Realtime => StallClock::Wall {
                time_scale: scenario.clock.time_scale,
            },
            scenario::ClockMode::Lockstep => StallClock::Ticks {
                sampling_period_s: scenario.sampling_period_s,
            },
        },
        tick: 0,
        restarts: 0,
        memory: crate::memory::MemoryLog::new(),
        results_lost: None,
        end_reason: None,
        shm_prefix: crate::shm::own_run_prefix()?,
        processes: scenario.agent_processes(),
    };
    errln!("run {run} (see it with `fleet ps {run}`)");
    let outcome = fleet.supervise(options, scenario, &run).await;
    fleet.stop().await;
    // Every process of the run is gone: its files go, by name, whatever state they are in.
    bus::files::remove_files_of_prefix(&fleet.shm_prefix);
    // Interrupted, the coordinator still wrote what it had collected: report it like any end.
    let interrupted = outcome
        .as_ref()
        .err()
        .and_then(|error| error.downcast_ref::<Interrupted>());
    if let Some(interrupted) = interrupted {
        errln!("{interrupted}");
    }
    let mut summary = crate::summary::read(&out);
    if summary.is_none() {
        let reason = fleet
            .end_reason
            .clone()
            .or_else(|| fleet.results_lost.clone())
            .or_else(|| interrupted.map(|_| "interrupted".to_string()))
            .unwrap_or_else(|| "aborted: the coordinator wrote no summary".to_string());
        crate::summary::write_fallback(&out, scenario, fleet.tick, &reason);
        summary = crate::summary::read(&out);
    }
    let interrupted = interrupted.is_some();
    if let Err(error) = outcome {
        if !interrupted {
            return Err(error);
        }
    }
    let completed = summary
        .as_ref()
        .is_some_and(|s: &serde_json::Value| s["completed"] == true);
    Ok(RunResult {
        out,
        completed,
        summary,
        results_lost: fleet.results_lost,
        interrupted,
    })
}

/// [`run_fleet`] for one of a bench's runs: an interrupted run (Ctrl-C, SIGTERM) stops the
/// whole bench, not only the run it came in.
pub async fn run_bench_fleet(
    options: &RunOptions,
    scenario: &scenario::Scenario,
) -> anyhow::Result<RunResult> {
    let result = run_fleet(options, scenario).await?;
    if result.interrupted {
        anyhow::bail!(
            "interrupted: the bench stops (this run's results are in {})",
            result.out.display()
        );
    }
    Ok(result)
}

/// When a stalled process is resumed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ResumeAt {
    Wall(tokio::time::Instant),
    /// Once the fleet has reached this tick (lockstep: the fleet runs on without the agent).
    Tick(u64),
}

/// Simulated time, as `fleet` sees it pass: real time is scaled wall time, lockstep time is
/// the ticks the coordinator reports (a lockstep fleet runs as fast as it can, so a stall in
/// wall time would be any number of ticks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum StallClock {
    Wall { time_scale: f64 },
    Ticks { sampling_period_s: f64 },
}

pub(crate) struct Fleet {
    /// Every child ever started; a restarted agent's new process comes after its old one.
    pub(crate) children: Vec<FleetChild>,
    pub(crate) verbose: bool,
    /// Niceness added to every agent process (see [`AGENT_NICE`]).
    pub(crate) agent_nice: u8,
    pub(crate) logs: PathBuf,
    /// Lets `fleet ps|kill|stall|resume` find this run's processes; removed on drop.
    pub(crate) registry: RegistryFile,
    pub(crate) run: RunId,
    /// Tells the coordinator what `fleet` did to the processes and what became of them.
    pub(crate) coordinator_stdin: Option<tokio::process::ChildStdin>,
    /// The scenario's faults, by index.
    pub(crate) faults: Vec<scenario::Fault>,
    /// Stalled processes to resume: when, and which.
    pub(crate) resumes: Vec<(ResumeAt, String)>,
    /// How a scripted stall's `for_s` (simulated seconds) is measured.
    pub(crate) stall_clock: StallClock,
    /// The last tick the coordinator reported.
    pub(crate) tick: u64,
    /// Restarts so far, for the log files' names.
    pub(crate) restarts: u32,
    pub(crate) memory: crate::memory::MemoryLog,
    /// The coordinator's `RESULTS_LOST` reason.
    pub(crate) results_lost: Option<String>,
    /// Why the run ended, when the plant or the coordinator died: `aborted: plant killed by
    /// signal SIGKILL`.
    pub(crate) end_reason: Option<String>,
    /// The run's own shared-memory prefix: every file of the run carries it.
    pub(crate) shm_prefix: String,
    /// The fleet's agent processes (`[processes] agents_per_process`).
    pub(crate) processes: Vec<scenario::AgentProcess>,
}

impl Fleet {
    pub(crate) fn spawn(
        &mut self,
        name: String,
        binary: &str,
        args: Vec<String>,
        pipes: (bool, bool),
    ) -> anyhow::Result<()> {
        let log_stem = if self.children.iter().any(|c| c.name == name) {
            self.restarts += 1;
            format!("{name}.restart{}", self.restarts)
        } else {
            name.clone()
        };
        let spec = SpawnSpec {
            name,
            log_stem,
            binary,
            args,
            logs_dir: &self.logs,
            verbose: self.verbose,
            pipe_stdout: pipes.0,
            pipe_stdin: pipes.1,
            shm_prefix: &self.shm_prefix,
        };
        let child = children::spawn(spec)?;
        self.registry.add(&child.name, child.pid)?;
        self.children.push(child);
        Ok(())
    }

    /// Stops every child. The coordinator (the first) may take longer: a stop request makes it
    /// write what it collected.
    async fn stop(&mut self) {
        children::stop_all(&mut self.children, |child| {
            if child.name == "coordinator" {
                RESULTS_GRACE
            } else {
                STOP_GRACE
            }
        })
        .await;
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
            "--launcher".into(),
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
        if let Some(group) = options.group {
            args.extend(["--group".into(), group.to_string()]);
        }
        for setting in &options.sets {
            args.extend(["--set".into(), setting.to_string()]);
        }
        self.spawn("coordinator".into(), "coordinator", args, (true, true))?;
        self.coordinator_stdin = self.children[0].child.stdin.take();
        let mut lines = self.coordinator_lines()?;
        self.wait_ready(&mut lines).await?;

        self.spawn(
            "plant".into(),
            "plant",
            vec!["--run".into(), run.to_string()],
            (false, false),
        )?;
        for process in self.processes.clone() {
            self.spawn_agents(&process, false)?;
        }
        let listener = crate::supervise::listen(self.registry.fleet_pid())?;
        let bar = progress_bar(scenario.duration_ticks, self.verbose);
        let result = self.watch(&mut lines, &bar, &listener).await;
        bar.finish_and_clear();
        let _ = std::fs::remove_file(crate::live::socket_path(self.registry.fleet_pid()));
        if let Err(error) = self.memory.write(&out.join("memory.csv")) {
            errln!("warning: writing memory.csv: {error}");
        }
        result
    }

    /// An agent process; `rejoin`: a restarted one joining the running fleet.
    pub(crate) fn spawn_agents(
        &mut self,
        process: &scenario::AgentProcess,
        rejoin: bool,
    ) -> anyhow::Result<()> {
        let ids: Vec<String> = process.agents.iter().map(u16::to_string).collect();
        let mut args = vec![
            "--run".into(),
            self.run.to_string(),
            "--id".into(),
            ids.join(","),
            "--name".into(),
            process.name.clone(),
        ];
        if rejoin {
            args.push("--rejoin".into());
        }
        self.spawn(process.name.clone(), "agent", args, (false, false))?;
        self.registry.set_agents(&process.name, &process.agents)?;
        if let Some(agent) = self.children.last() {
            crate::children::lower_priority(agent, self.agent_nice);
        }
        Ok(())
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

    /// Until every child has exited: progress lines, scripted faults, live requests, Ctrl-C,
    /// and children that end. An agent that dies is reported and the fleet goes on; the plant
    /// or the coordinator dying ends the run.
    async fn watch(
        &mut self,
        lines: &mut mpsc::UnboundedReceiver<Line>,
        bar: &ProgressBar,
        listener: &tokio::net::UnixListener,
    ) -> anyhow::Result<()> {
        let mut coordinator_done: Option<tokio::time::Instant> = None;
        let mut children_checked: Option<tokio::time::Instant> = None;
        let ctrl_c = tokio::signal::ctrl_c();
        tokio::pin!(ctrl_c);
        let mut terminate = signal(SignalKind::terminate()).context("handling SIGTERM")?;
        loop {
            tokio::select! {
                _ = &mut ctrl_c => return Err(Interrupted("SIGINT").into()),
                _ = terminate.recv() => return Err(Interrupted("SIGTERM").into()),
                Some(line) = lines.recv() => match line {
                    Line::Progress { tick, .. } => {
                        self.tick = tick;
                        bar.set_position(tick);
                    }
                    Line::Fault { index } => self.apply_scripted(index).await,
                    Line::ResultsLost { reason } => self.results_lost = Some(reason),
                    _ => {}
                },
                Ok((stream, _)) = listener.accept() => self.serve_request(stream).await,
                _ = tokio::time::sleep(WATCH_POLL) => {}
            }
            self.resume_due();
            self.memory.sample(&self.children);
            if children_checked.is_some_and(|t| t.elapsed() < CHILDREN_CHECK_PERIOD) {
                continue;
            }
            children_checked = Some(tokio::time::Instant::now());
            if let Some(failure) = self.check_children(coordinator_done.is_some()).await? {
                // The others notice too (iceoryx2's dead-node detection) and leave; give the
                // coordinator the moment it needs to write what it collected.
                self.wait_all_exited(EXIT_AFTER_FAILURE).await;
                bail!(failure);
            }
            if coordinator_done.is_none() && self.children[0].ended {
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

    /// Waits until every child has ended, at most `limit`.
    async fn wait_all_exited(&mut self, limit: Duration) {
        let deadline = tokio::time::Instant::now() + limit;
        while tokio::time::Instant::now() < deadline {
            if self.all_exited().unwrap_or(true) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    fn all_exited(&mut self) -> anyhow::Result<bool> {
        for child in &mut self.children {
            if !child.ended && child.child.try_wait()?.is_none() {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The agent process called `name`, if it is one.
    pub(crate) fn agent_process(&self, name: &str) -> Option<&scenario::AgentProcess> {
        self.processes.iter().find(|p| p.name == name)
    }

    /// The name of the process a request names: a process's name, or an agent's id or
    /// `agent-ID`, which in a grouped fleet is the agent's group's.
    pub(crate) fn process_named(&self, request: &str) -> String {
        let name = crate::live::process_name(request);
        let agent = name
            .strip_prefix("agent-")
            .and_then(|id| id.parse::<u16>().ok());
        let group = agent.and_then(|a| self.processes.iter().find(|p| p.agents.contains(&a)));
        match group {
            Some(process) => process.name.clone(),
            None => name,
        }
    }

    pub(crate) async fn tell_coordinator(&mut self, message: &FromLauncher) {
        use tokio::io::AsyncWriteExt;
        let Some(stdin) = self.coordinator_stdin.as_mut() else {
            return;
        };
        let line = message.to_line() + "\n";
        // A coordinator that is gone cannot be told; its end is handled as a child's end.
        if stdin.write_all(line.as_bytes()).await.is_err() || stdin.flush().await.is_err() {
            self.coordinator_stdin = None;
        }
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
