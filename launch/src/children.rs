//! The fleet's child processes: spawning them with their log files, stopping them, and telling
//! what happened to each.

use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::Duration;

use anyhow::Context;
use coordinator::progress::ProcessExit;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tokio::process::{Child, Command};

/// Where the sibling binaries (`coordinator`, `plant`, `agent`) are: next to `fleet` itself,
/// unless `DMPC_BIN_DIR` says otherwise.
pub fn bin_dir() -> anyhow::Result<PathBuf> {
    if let Some(dir) = std::env::var_os("DMPC_BIN_DIR") {
        return Ok(PathBuf::from(dir));
    }
    let exe = std::env::current_exe().context("locating the fleet binary")?;
    exe.parent()
        .map(Path::to_path_buf)
        .context("the fleet binary has no parent directory")
}

/// One running child.
#[derive(Debug)]
pub struct FleetChild {
    pub name: String,
    pub child: Child,
    pub pid: u32,
    pub log: PathBuf,
    /// Its end has been dealt with (reported, or caused by `fleet` itself).
    pub ended: bool,
}

pub struct SpawnSpec<'a> {
    pub name: String,
    /// Name of its log files (the process name, with a suffix for a restarted process).
    pub log_stem: String,
    pub binary: &'a str,
    pub args: Vec<String>,
    pub logs_dir: &'a Path,
    pub verbose: bool,
    pub pipe_stdout: bool,
    pub pipe_stdin: bool,
    /// The run's shared-memory prefix (`crate::shm`).
    pub shm_prefix: &'a str,
}

/// Starts a child with its own log file (and its stderr in `logs/<name>.stderr`, so a panic
/// message is kept). `kill_on_drop` makes sure no child outlives a `fleet` that errors out.
pub fn spawn(spec: SpawnSpec<'_>) -> anyhow::Result<FleetChild> {
    let log = spec.logs_dir.join(format!("{}.log", spec.log_stem));
    let program = bin_dir()?.join(spec.binary);
    let mut command = Command::new(&program);
    command
        .args(&spec.args)
        .stdin(if spec.pipe_stdin {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .arg("--log-file")
        .arg(&log)
        // The child asks for SIGTERM when this process dies: none outlives a killed `fleet`.
        .env(bus::EXIT_WITH_PARENT_ENV, std::process::id().to_string())
        .env(bus::PREFIX_ENV, spec.shm_prefix)
        .kill_on_drop(true);
    if spec.verbose {
        command.arg("--log-stderr").stderr(Stdio::inherit());
    } else {
        let stderr_path = spec.logs_dir.join(format!("{}.stderr", spec.log_stem));
        let stderr = std::fs::File::create(&stderr_path)
            .with_context(|| format!("creating {}", stderr_path.display()))?;
        command.stderr(Stdio::from(stderr));
    }
    command.stdout(if spec.pipe_stdout {
        Stdio::piped()
    } else {
        Stdio::null()
    });
    let child = command
        .spawn()
        .with_context(|| format!("starting {}", program.display()))?;
    let pid = child.id().context("child exited before its pid was read")?;
    Ok(FleetChild {
        name: spec.name,
        child,
        pid,
        log,
        ended: false,
    })
}

/// Makes `child` `by` nicer than this process (at most 19). A child that is already gone, or
/// a priority the system refuses, leaves it as it is, logged: priorities shape timing only.
pub fn lower_priority(child: &FleetChild, by: u8) {
    if by == 0 {
        return;
    }
    let own = rustix::process::getpriority_process(None).unwrap_or(0);
    let nice = (own + i32::from(by)).min(19);
    let pid = i32::try_from(child.pid)
        .ok()
        .and_then(rustix::process::Pid::from_raw);
    if let Err(error) = rustix::process::setpriority_process(pid, nice) {
        tracing::warn!(process = %child.name, %error, nice, "could not lower the priority");
    }
}

/// Asks every child still running to stop (SIGTERM: iceoryx2 turns it into a clean exit that
/// removes the process's shared memory), then kills each that is left after its `grace`. A
/// child already reaped is not signalled: its pid may be another process's by now.
pub async fn stop_all(children: &mut [FleetChild], grace: impl Fn(&FleetChild) -> Duration) {
    for child in children.iter().filter(|c| !c.ended) {
        if let Ok(pid) = i32::try_from(child.pid) {
            let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
        }
    }
    let start = tokio::time::Instant::now();
    for child in children.iter_mut() {
        let deadline = start + grace(child);
        let remaining = deadline.saturating_duration_since(tokio::time::Instant::now());
        if tokio::time::timeout(remaining, child.child.wait())
            .await
            .is_err()
        {
            let _ = child.child.start_kill();
            let _ = child.child.wait().await;
        }
    }
}

/// How a child ended, as the coordinator is told it.
pub fn exit_of(status: ExitStatus) -> ProcessExit {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => ProcessExit::Code(code),
        (None, Some(signal)) => ProcessExit::Signal(match Signal::try_from(signal) {
            Ok(signal) => signal.to_string(),
            Err(_) => signal.to_string(),
        }),
        // `wait` only returns for a process that exited or was killed.
        (None, None) => ProcessExit::Signal("unknown".to_string()),
    }
}

/// "exited with status 3", "killed by signal SIGKILL", ...
pub fn describe(status: ExitStatus) -> String {
    exit_of(status).to_string()
}

/// The last `lines` lines of a child's log and stderr files, for the user to see why it failed.
pub fn log_tail(child: &FleetChild, lines: usize) -> String {
    let stderr = child.log.with_extension("stderr");
    let mut out = String::new();
    for path in [&child.log, &stderr] {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        let all: Vec<&str> = text.lines().collect();
        if all.is_empty() {
            continue;
        }
        out.push_str(&format!(
            "--- {} (last {} lines)\n",
            path.display(),
            lines.min(all.len())
        ));
        for line in &all[all.len().saturating_sub(lines)..] {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}
