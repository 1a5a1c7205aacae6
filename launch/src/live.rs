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
//! A registry whose supervisor is gone (a `fleet` killed with SIGKILL) is shown as stale.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde::{Deserialize, Serialize};

/// One process of a running fleet.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Entry {
    /// `coordinator`, `plant` or `agent-<id>`.
    pub name: String,
    pub pid: u32,
}

/// What `fleet run` writes about itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Registry {
    pub run: String,
    pub fleet_pid: u32,
    pub out: PathBuf,
    pub processes: Vec<Entry>,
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
    let path = socket_path(registry.fleet_pid);
    let connected = std::os::unix::net::UnixStream::connect(&path);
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
            eprintln!("warning: the supervisor cannot be reached ({error}); signalling directly, the fault is not recorded");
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
        println!("{}", reply.message);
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
    pub fn create(run: &str, out: &Path) -> anyhow::Result<Self> {
        let file = Self {
            path: registry_path(run),
            registry: Registry {
                run: run.to_string(),
                fleet_pid: std::process::id(),
                out: out.to_path_buf(),
                processes: Vec::new(),
            },
        };
        file.write()?;
        Ok(file)
    }

    pub fn fleet_pid(&self) -> u32 {
        self.registry.fleet_pid
    }

    /// Adds a process, or gives a restarted one its new pid.
    pub fn add(&mut self, name: &str, pid: u32) -> anyhow::Result<()> {
        match self.registry.processes.iter_mut().find(|e| e.name == name) {
            Some(entry) => entry.pid = pid,
            None => self.registry.processes.push(Entry {
                name: name.to_string(),
                pid,
            }),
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

/// A process's state from `/proc/<pid>/stat`: running, sleeping, stopped, zombie, or gone.
pub fn process_state(pid: u32) -> &'static str {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return "exited";
    };
    // The state follows the command name, which is in parentheses and may contain spaces.
    let state = stat
        .rfind(')')
        .and_then(|end| stat.get(end + 2..end + 3))
        .unwrap_or("?");
    match state {
        "R" => "running",
        "S" | "D" | "I" => "sleeping",
        "T" | "t" => "stopped",
        "Z" => "zombie",
        _ => "unknown",
    }
}

fn read(run: &str) -> anyhow::Result<Registry> {
    let path = registry_path(run);
    let text = std::fs::read_to_string(&path).with_context(|| {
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
            let text = std::fs::read_to_string(&path)?;
            if let Ok(registry) = serde_json::from_str::<Registry>(&text) {
                runs.push(registry);
            }
        }
    }
    runs.sort_by(|a, b| a.run.cmp(&b.run));
    Ok(runs)
}

fn supervisor_state(registry: &Registry) -> &'static str {
    match process_state(registry.fleet_pid) {
        "exited" | "zombie" => "stale (its fleet is gone)",
        _ => "running",
    }
}

/// `fleet ps [RUN]`.
pub fn ps(run: Option<&str>) -> anyhow::Result<ExitCode> {
    let Some(run) = run else {
        let runs = all()?;
        if runs.is_empty() {
            println!("no running fleet");
        }
        for registry in runs {
            println!(
                "{}  fleet pid {}  {}  {}",
                registry.run,
                registry.fleet_pid,
                supervisor_state(&registry),
                registry.out.display()
            );
        }
        return Ok(ExitCode::SUCCESS);
    };
    let registry = read(run)?;
    println!(
        "run {}  fleet pid {}  {}",
        registry.run,
        registry.fleet_pid,
        supervisor_state(&registry)
    );
    println!("{:<14} {:>8}  state", "process", "pid");
    for entry in &registry.processes {
        println!(
            "{:<14} {:>8}  {}",
            entry.name,
            entry.pid,
            process_state(entry.pid)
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

/// `process` is an agent id (`3`) or a process name (`agent-3`, `plant`, `coordinator`).
fn find<'a>(registry: &'a Registry, process: &str) -> anyhow::Result<&'a Entry> {
    let name = process_name(process);
    match registry.processes.iter().find(|e| e.name == name) {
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
    if process_state(entry.pid) == "exited" {
        bail!("{} (pid {}) has already exited", entry.name, entry.pid);
    }
    let pid = i32::try_from(entry.pid).context("pid out of range")?;
    kill(Pid::from_raw(pid), action.signal())
        .with_context(|| format!("signalling {} (pid {})", entry.name, entry.pid))?;
    println!(
        "{} {} (pid {}) of run {}",
        match action {
            Action::Kill => "killed",
            Action::Stall => "stalled",
            Action::Resume => "resumed",
        },
        entry.name,
        entry.pid,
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
    fn processes_are_found_by_agent_id_or_name() {
        let registry = Registry {
            run: "r".into(),
            fleet_pid: 1,
            out: PathBuf::from("out"),
            processes: vec![
                Entry {
                    name: "plant".into(),
                    pid: 10,
                },
                Entry {
                    name: "agent-3".into(),
                    pid: 13,
                },
            ],
        };
        assert_eq!(find(&registry, "3").map(|e| e.pid).ok(), Some(13));
        assert_eq!(find(&registry, "plant").map(|e| e.pid).ok(), Some(10));
        let error = find(&registry, "4").expect_err("no agent 4");
        assert!(error.to_string().contains("plant, agent-3"), "{error}");
    }
}
