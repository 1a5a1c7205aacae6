//! Running fleets, seen and touched from another shell: `fleet ps [RUN]` and
//! `fleet kill|stall|resume|restart|delay|drop RUN PROCESS`.
//!
//! Faults go to the run's supervisor over a Unix socket (`$TMPDIR/dmpc-fleets/<fleet pid>.sock`)
//! as one JSON line ([`LiveRequest`]); the supervisor applies them (it owns the processes: a
//! restarted agent is its child) and records them in the run's `summary.json`. If the
//! supervisor cannot be reached, `kill|stall|resume` still signal the process directly (the
//! fault is then not recorded).
//!
//! Every `fleet run` keeps a registry file `$TMPDIR/dmpc-fleets/<run>.json` (the run id, its own
//! pid, the results folder, and every child's name and pid), rewritten at each spawn and removed
//! when the run ends, so another `fleet` can find the processes without asking the supervisor.
//! A registry whose supervisor is gone (a `fleet` killed with SIGKILL) is shown as stale and
//! removed by the next `fleet run`.
//!
//! A pid is reused once its process is gone, so every process is recorded with its start time
//! ([`ProcessId`]): a process whose pid now names another one is reported as exited and never
//! signalled, and a stale run's socket (named by a pid a new fleet may have) is never asked.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde::{Deserialize, Serialize};

/// A process as the kernel knows it: its pid and its start time (`/proc/<pid>/stat` field
/// 22, clock ticks since boot). A pid alone may name another process later; the pair may not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessId {
    pub pid: u32,
    pub start: u64,
}

impl ProcessId {
    /// The process that has `pid` now, if any.
    pub fn of(pid: u32) -> Option<Self> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let start = stat_fields(&stat)?.nth(19)?.parse().ok()?;
        Some(Self { pid, start })
    }

    /// Whether the process is still the one recorded.
    pub fn is_alive(self) -> bool {
        Self::of(self.pid) == Some(self) && !matches!(process_state(self.pid), "zombie")
    }

    /// Its state ([`process_state`]), or "exited" when its pid names another process now.
    pub fn state(self) -> &'static str {
        if Self::of(self.pid) == Some(self) {
            process_state(self.pid)
        } else {
            "exited"
        }
    }
}

/// The fields of `/proc/<pid>/stat` after the command name (field 3 on), which is in
/// parentheses and may contain spaces.
fn stat_fields(stat: &str) -> Option<std::str::SplitWhitespace<'_>> {
    let end = stat.rfind(')')?;
    Some(stat.get(end + 1..)?.split_whitespace())
}

/// One process of a running fleet.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Entry {
    /// `coordinator`, `plant`, `agent-<id>`, or `agents-<first>-<last>` for a group.
    pub name: String,
    pub process: ProcessId,
    /// The agents it runs (none for the plant and the coordinator).
    #[serde(default)]
    pub agents: Vec<u16>,
}

/// What `fleet run` writes about itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Registry {
    pub run: String,
    pub fleet: ProcessId,
    pub out: PathBuf,
    pub processes: Vec<Entry>,
}

impl Registry {
    /// Whether the `fleet` that wrote it is gone (killed without its cleanup).
    pub fn is_stale(&self) -> bool {
        !self.fleet.is_alive()
    }
}

/// The folder of the registry files (`$TMPDIR/dmpc-fleets`).
pub fn registry_dir() -> PathBuf {
    std::env::temp_dir().join("dmpc-fleets")
}

fn registry_path(run: &str) -> PathBuf {
    registry_dir().join(format!("{run}.json"))
}

/// The supervisor's socket (named by its pid: a Unix socket path must stay under 108 bytes).
pub fn socket_path(fleet_pid: u32) -> PathBuf {
    registry_dir().join(format!("{fleet_pid}.sock"))
}

/// A fault asked of a running fleet's supervisor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum LiveRequest {
    Kill {
        process: String,
    },
    Stall {
        process: String,
    },
    Resume {
        process: String,
    },
    Restart {
        process: String,
    },
    Delay {
        process: String,
        extra_ticks: u32,
        for_ticks: u64,
    },
    Drop {
        process: String,
        fraction: f64,
        for_ticks: u64,
    },
}

impl LiveRequest {
    pub fn process(&self) -> &str {
        match self {
            LiveRequest::Kill { process }
            | LiveRequest::Stall { process }
            | LiveRequest::Resume { process }
            | LiveRequest::Restart { process }
            | LiveRequest::Delay { process, .. }
            | LiveRequest::Drop { process, .. } => process,
        }
    }
}

/// The supervisor's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveReply {
    pub ok: bool,
    pub message: String,
}

/// `process` as an agent id (`3`) or a process name (`agent-3`, `plant`) -> the process name.
pub fn process_name(process: &str) -> String {
    if process.chars().all(|c| c.is_ascii_digit()) {
        format!("agent-{process}")
    } else {
        process.to_string()
    }
}

/// `fleet kill|stall|resume|restart|delay|drop RUN ...`: asks the run's supervisor.
pub fn request(run: &str, request: &LiveRequest) -> anyhow::Result<ExitCode> {
    use std::io::{BufRead, BufReader, Write};
    let registry = read(run)?;
    find(&registry, request.process())?;
    let path = socket_path(registry.fleet.pid);
    let connected = if registry.is_stale() {
        // Its socket's name may be a new fleet's now: never ask it.
        Err(std::io::Error::other(format!(
            "its fleet (pid {}) is gone",
            registry.fleet.pid
        )))
    } else {
        std::os::unix::net::UnixStream::connect(&path)
    };
    let mut stream = match connected {
        Ok(stream) => stream,
        Err(error) => {
            let action = match request {
                LiveRequest::Kill { .. } => Action::Kill,
                LiveRequest::Stall { .. } => Action::Stall,
                LiveRequest::Resume { .. } => Action::Resume,
                _ => bail!(
                    "the supervisor of run {run} cannot be reached at {} ({error})",
                    path.display()
                ),
            };
            errln!("warning: the supervisor cannot be reached ({error}); signalling directly, the fault is not recorded");
            return signal(action, run, request.process());
        }
    };
    stream.set_read_timeout(Some(std::time::Duration::from_secs(30)))?;
    writeln!(stream, "{}", serde_json::to_string(request)?)?;
    let mut line = String::new();
    BufReader::new(&stream)
        .read_line(&mut line)
        .context("reading the supervisor's reply")?;
    let reply: LiveReply =
        serde_json::from_str(line.trim()).context("the supervisor's reply is unreadable")?;
    if reply.ok {
        outln!("{}", reply.message);
        Ok(ExitCode::SUCCESS)
    } else {
        bail!("{}", reply.message)
    }
}

/// Keeps the registry file of one run up to date; removes it when dropped.
#[derive(Debug)]
pub struct RegistryFile {
    path: PathBuf,
    registry: Registry,
}

impl RegistryFile {
    /// Writes this run's registry file, after removing the files of runs whose fleet is gone.
    pub fn create(run: &str, out: &Path) -> anyhow::Result<Self> {
        remove_stale();
        let own = std::process::id();
        let file = Self {
            path: registry_path(run),
            registry: Registry {
                run: run.to_string(),
                fleet: ProcessId::of(own).with_context(|| format!("reading /proc/{own}/stat"))?,
                out: out.to_path_buf(),
                processes: Vec::new(),
            },
        };
        file.write()?;
        Ok(file)
    }

    pub fn fleet_pid(&self) -> u32 {
        self.registry.fleet.pid
    }

    /// Adds a process, or gives a restarted one its new pid. A process that exited before it
    /// could be looked at is recorded with start time 0, which no live process has.
    pub fn add(&mut self, name: &str, pid: u32) -> anyhow::Result<()> {
        let process = ProcessId::of(pid).unwrap_or(ProcessId { pid, start: 0 });
        match self.registry.processes.iter_mut().find(|e| e.name == name) {
            Some(entry) => entry.process = process,
            None => self.registry.processes.push(Entry {
                name: name.to_string(),
                process,
                agents: Vec::new(),
            }),
        }
        self.write()
    }

    /// Records which agents the process `name` runs.
    pub fn set_agents(&mut self, name: &str, agents: &[u16]) -> anyhow::Result<()> {
        if let Some(entry) = self.registry.processes.iter_mut().find(|e| e.name == name) {
            entry.agents = agents.to_vec();
        }
        self.write()
    }

    /// Written to a temporary name and renamed, so a reader never sees half a file.
    fn write(&self) -> anyhow::Result<()> {
        let dir = registry_dir();
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let partial = self.path.with_extension("json.partial");
        let text = serde_json::to_string_pretty(&self.registry)?;
        std::fs::write(&partial, text).with_context(|| format!("writing {}", partial.display()))?;
        std::fs::rename(&partial, &self.path)
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

impl Drop for RegistryFile {
    fn drop(&mut self) {
        // Nothing to do if it is already gone; the run is over either way.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The registry files (and sockets) of runs whose fleet is gone; a live run's are left.
fn remove_stale() {
    for registry in all().into_iter().flatten().filter(Registry::is_stale) {
        let _ = std::fs::remove_file(registry_path(&registry.run));
        // The socket's pid may be a live fleet's now; only a socket nobody listens on goes.
        let socket = socket_path(registry.fleet.pid);
        if std::os::unix::net::UnixStream::connect(&socket).is_err() {
            let _ = std::fs::remove_file(socket);
        }
    }
}

/// A process's state from `/proc/<pid>/stat`: running, sleeping, stopped, zombie, or gone.
pub fn process_state(pid: u32) -> &'static str {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return "exited";
    };
    let state = stat_fields(&stat).and_then(|mut f| f.next()).unwrap_or("?");
    match state {
        "R" => "running",
        "S" | "D" | "I" => "sleeping",
        "T" | "t" => "stopped",
        "Z" => "zombie",
        _ => "unknown",
    }
}

/// A registry lists a run's processes: a few hundred bytes per process.
const REGISTRY_MAX_BYTES: u64 = 16 << 20;

fn read(run: &str) -> anyhow::Result<Registry> {
    let path = registry_path(run);
    let text = scenario::read_text(&path, REGISTRY_MAX_BYTES).with_context(|| {
        format!(
            "no running fleet {run:?} (no {}); `fleet ps` lists the running ones",
            path.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))
}

fn all() -> anyhow::Result<Vec<Registry>> {
    let Ok(entries) = std::fs::read_dir(registry_dir()) else {
        return Ok(Vec::new());
    };
    let mut runs = Vec::new();
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "json") {
            // Anything that is not a registry we wrote (a link to a device, garbage) is skipped.
            let Ok(text) = scenario::read_text(&path, REGISTRY_MAX_BYTES) else {
                continue;
            };
            if let Ok(registry) = serde_json::from_str::<Registry>(&text) {
                runs.push(registry);
            }
        }
    }
    runs.sort_by(|a, b| a.run.cmp(&b.run));
    Ok(runs)
}

fn supervisor_state(registry: &Registry) -> &'static str {
    if registry.is_stale() {
        "stale (its fleet is gone)"
    } else {
        "running"
    }
}

/// `fleet ps [RUN]`.
pub fn ps(run: Option<&str>) -> anyhow::Result<ExitCode> {
    let Some(run) = run else {
        let runs = all()?;
        if runs.is_empty() {
            outln!("no running fleet");
        }
        for registry in runs {
            outln!(
                "{}  fleet pid {}  {}  {}",
                registry.run,
                registry.fleet.pid,
                supervisor_state(&registry),
                registry.out.display()
            );
        }
        return Ok(ExitCode::SUCCESS);
    };
    let registry = read(run)?;
    outln!(
        "run {}  fleet pid {}  {}",
        registry.run,
        registry.fleet.pid,
        supervisor_state(&registry)
    );
    outln!("{:<14} {:>8}  state", "process", "pid");
    for entry in &registry.processes {
        outln!(
            "{:<14} {:>8}  {}",
            entry.name,
            entry.process.pid,
            entry.process.state()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// What `fleet kill|stall|resume` sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// SIGKILL: the process dies without cleaning up, as a crashed computer would.
    Kill,
    /// SIGSTOP: the process freezes, as a hung computer would.
    Stall,
    /// SIGCONT: a stalled process goes on.
    Resume,
}

impl Action {
    fn signal(self) -> Signal {
        match self {
            Self::Kill => Signal::SIGKILL,
            Self::Stall => Signal::SIGSTOP,
            Self::Resume => Signal::SIGCONT,
        }
    }
}

/// `process` is an agent id (`3`) or a process name (`agent-3`, `plant`, `coordinator`); in a
/// grouped fleet an agent is found in its group's process (`agents-1-5`).
fn find<'a>(registry: &'a Registry, process: &str) -> anyhow::Result<&'a Entry> {
    let name = process_name(process);
    let agent = name
        .strip_prefix("agent-")
        .and_then(|id| id.parse::<u16>().ok());
    let by_name = registry.processes.iter().find(|e| e.name == name);
    let by_agent = || {
        let agent = agent?;
        registry
            .processes
            .iter()
            .find(|e| e.agents.contains(&agent))
    };
    match by_name.or_else(by_agent) {
        Some(entry) => Ok(entry),
        None => {
            let known: Vec<&str> = registry.processes.iter().map(|e| e.name.as_str()).collect();
            bail!(
                "run {} has no process {name:?}; it has {}",
                registry.run,
                known.join(", ")
            )
        }
    }
}

/// `fleet kill|stall|resume RUN PROCESS`.
pub fn signal(action: Action, run: &str, process: &str) -> anyhow::Result<ExitCode> {
    let registry = read(run)?;
    let entry = find(&registry, process)?;
    let pid = entry.process.pid;
    if !entry.process.is_alive() {
        let reused = ProcessId::of(pid).is_some_and(|now| now != entry.process);
        bail!(
            "{} (pid {pid}) of run {} has already exited{}",
            entry.name,
            registry.run,
            if reused {
                "; its pid is another process's now, which is left alone"
            } else {
                ""
            }
        );
    }
    let raw = i32::try_from(pid).context("pid out of range")?;
    kill(Pid::from_raw(raw), action.signal())
        .with_context(|| format!("signalling {} (pid {pid})", entry.name))?;
    outln!(
        "{} {} (pid {}) of run {}",
        match action {
            Action::Kill => "killed",
            Action::Stall => "stalled",
            Action::Resume => "resumed",
        },
        entry.name,
        pid,
        registry.run
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_process_is_running_and_a_missing_one_has_exited() {
        assert!(matches!(
            process_state(std::process::id()),
            "running" | "sleeping"
        ));
        assert_eq!(process_state(u32::MAX), "exited");
    }

    #[test]
    fn a_process_is_known_by_its_pid_and_start_time() {
        let own = ProcessId::of(std::process::id()).expect("own stat");
        assert!(own.start > 0 && own.is_alive(), "{own:?}");
        let reused = ProcessId {
            start: own.start + 1,
            ..own
        };
        assert!(!reused.is_alive());
        assert_eq!(reused.state(), "exited");
    }

    #[test]
    fn processes_are_found_by_agent_id_or_name() {
        let process = |pid| ProcessId { pid, start: 1 };
        let registry = Registry {
            run: "r".into(),
            fleet: process(1),
            out: PathBuf::from("out"),
            processes: vec![
                Entry {
                    name: "plant".into(),
                    process: process(10),
                    agents: vec![],
                },
                Entry {
                    name: "agent-3".into(),
                    process: process(13),
                    agents: vec![3],
                },
                Entry {
                    name: "agents-5-7".into(),
                    process: process(15),
                    agents: vec![5, 6, 7],
                },
            ],
        };
        let pid = |name| find(&registry, name).map(|e| e.process.pid).ok();
        assert_eq!(pid("3"), Some(13));
        assert_eq!(pid("plant"), Some(10));
        // An agent of a group is found in its group's process, by id or by name.
        assert_eq!(pid("6"), Some(15));
        assert_eq!(pid("agent-7"), Some(15));
        assert_eq!(pid("agents-5-7"), Some(15));
        let error = find(&registry, "4").expect_err("no agent 4");
        assert!(error.to_string().contains("plant, agent-3"), "{error}");
    }
}
