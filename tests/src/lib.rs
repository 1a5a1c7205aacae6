//! Support for the end-to-end tests: build the binaries once, run `fleet` with an isolated
//! iceoryx2 prefix, kill and reap what a test started even when it fails, and show the run's
//! logs when an assertion does not hold.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The workspace root (this crate lives in `tests/`).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Builds every binary in release mode, once per test process, and returns their folder.
/// Tests run the real, optimised processes whatever profile the tests themselves use.
pub fn bin_dir() -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .args(["build", "--release", "--bins", "--quiet"])
                .current_dir(workspace())
                .status()
                .expect("cargo can be started");
            assert!(status.success(), "building the fleet binaries failed");
            workspace().join("target").join("release")
        })
        .clone()
}

/// A unique shared-memory prefix for this test, so its files can be found and counted.
pub fn unique_prefix(test: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let tag: String = test
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .take(12)
        .collect();
    format!(
        "t{}{}{}_",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed),
        tag
    )
}

/// A scratch folder under the target directory, removed when dropped unless the test failed.
#[derive(Debug)]
pub struct Scratch {
    pub path: PathBuf,
}

impl Scratch {
    pub fn new(test: &str) -> Self {
        let path = workspace()
            .join("target")
            .join("e2e")
            .join(unique_prefix(test));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).expect("scratch folder can be created");
        Self { path }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// A `fleet` command with the test's prefix.
pub fn fleet(prefix: &str) -> Command {
    let mut command = Command::new(bin_dir().join("fleet"));
    command.env(PREFIX_ENV, prefix).current_dir(workspace());
    command
}

/// The variable `bus` reads its shared-memory prefix from (`bus::PREFIX_ENV`).
pub const PREFIX_ENV: &str = "DMPC_IOX2_PREFIX";

pub fn scenario(name: &str) -> PathBuf {
    workspace().join("scenarios").join(format!("{name}.toml"))
}

/// Runs `fleet run` to its end and returns its output.
pub fn run_scenario(prefix: &str, scenario_path: &Path, out: &Path) -> Output {
    fleet(prefix)
        .arg("run")
        .arg(scenario_path)
        .arg("--out")
        .arg(out)
        .output()
        .expect("fleet can be started")
}

/// Kills and reaps a child on drop, so no test leaves a fleet running.
#[derive(Debug)]
pub struct ChildGuard(pub Child);

impl ChildGuard {
    pub fn spawn(mut command: Command) -> Self {
        Self(
            command
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("process can be started"),
        )
    }

    /// Waits at most `limit`; `None` if still running.
    pub fn wait_for(&mut self, limit: Duration) -> Option<std::process::ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < limit {
            if let Ok(Some(status)) = self.0.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Everything iceoryx2 left on disk under `prefix`, except the domain's persistent 16-byte
/// node counter (`*.global_mgmt`), which iceoryx2 keeps by design for the prefix, not a run.
pub fn leftover_shared_memory(prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for root in [Path::new("/dev/shm"), Path::new("/tmp/iceoryx2")] {
        collect_matching(root, prefix, &mut found);
    }
    found.retain(|p| !p.to_string_lossy().ends_with(".global_mgmt"));
    found
}

fn collect_matching(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect_matching(&path, prefix, found);
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path);
        }
    }
}

/// Processes whose command line mentions `needle` (a run's results folder).
pub fn processes_mentioning(needle: &str) -> Vec<String> {
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|entry| std::fs::read(entry.path().join("cmdline")).ok())
        .map(|cmdline| String::from_utf8_lossy(&cmdline).replace('\0', " "))
        .filter(|cmdline| cmdline.contains(needle) && !cmdline.contains("cargo"))
        .collect()
}

/// The pid of the process whose command line mentions `needle` (a run's results folder) and
/// `role` (its log file: `plant.log`, `agent-3.log`).
pub fn pid_of(needle: &str, role: &str) -> Option<i32> {
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if cmdline.contains(needle) && cmdline.contains(role) {
            return entry.file_name().to_string_lossy().parse().ok();
        }
    }
    None
}

/// What a test does to a shared-memory file under a running fleet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corruption {
    /// Its first 4 KiB (or all of it) overwritten with 0xA5 bytes, its size kept.
    Garbage,
    /// Cut to zero bytes.
    Truncate,
}

/// Corrupts every file of `prefix` whose name `selects`; returns how many.
pub fn corrupt_shared_memory(
    prefix: &str,
    selects: impl Fn(&str) -> bool,
    how: Corruption,
) -> usize {
    use std::io::Write;
    let mut corrupted = 0;
    for path in leftover_shared_memory(prefix) {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if !selects(&name) {
            continue;
        }
        let Ok(mut file) = std::fs::OpenOptions::new().write(true).open(&path) else {
            continue;
        };
        let done = match how {
            Corruption::Garbage => {
                let size = file.metadata().map_or(0, |m| m.len()).min(4096) as usize;
                file.write_all(&vec![0xa5; size]).is_ok()
            }
            Corruption::Truncate => file.set_len(0).is_ok(),
        };
        corrupted += usize::from(done);
    }
    corrupted
}

/// Removes what a prefix keeps by design once a test is done with it: iceoryx2's persistent
/// node counter, and the configuration file `bus` installs as iceoryx2's global one.
/// The configurations go too of the runs under the prefix whose `fleet` was killed (a later
/// `fleet run` in the prefix would remove them; a test's prefix has none).
pub fn remove_domain_counter(prefix: &str) {
    let remove_matching = |dir: &Path, matches: &dyn Fn(&str) -> bool| {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if name.starts_with(prefix) && matches(&name) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    };
    remove_matching(&std::env::temp_dir(), &|name| {
        name.ends_with("iceoryx2.toml")
    });
    remove_matching(Path::new("/dev/shm"), &|name| {
        name.ends_with(".global_mgmt")
    });
}

pub fn read_summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json"))
        .unwrap_or_else(|e| panic!("no summary.json: {e}\n{}", logs(out)));
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// Every log of a run, for the failure message of an assertion.
pub fn logs(out: &Path) -> String {
    let mut text = String::new();
    let Ok(entries) = std::fs::read_dir(out.join("logs")) else {
        return "(no logs)".into();
    };
    let mut paths: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    paths.sort();
    for path in paths {
        let content = std::fs::read_to_string(&path).unwrap_or_default();
        let lines: Vec<&str> = content.lines().collect();
        text.push_str(&format!("==== {} ====\n", path.display()));
        for line in &lines[lines.len().saturating_sub(30)..] {
            text.push_str(line);
            text.push('\n');
        }
    }
    text
}

/// Asserts with the run's logs and fleet's output in the message.
#[macro_export]
macro_rules! check {
    ($cond:expr, $out:expr, $output:expr, $($msg:tt)+) => {
        if !$cond {
            panic!(
                "{}\n--- fleet stdout\n{}\n--- fleet stderr\n{}\n{}",
                format!($($msg)+),
                String::from_utf8_lossy(&$output.stdout),
                String::from_utf8_lossy(&$output.stderr),
                $crate::logs($out)
            );
        }
    };
}

/// Runs the shipped scenario `name` into `scratch/name` and requires a completed run; returns
/// its summary and results folder.
pub fn run_completed(name: &str, prefix: &str, scratch: &Scratch) -> (serde_json::Value, PathBuf) {
    run_completed_into(name, prefix, scratch.path.join(name))
}

/// [`run_completed`] into the results folder `out`.
pub fn run_completed_into(name: &str, prefix: &str, out: PathBuf) -> (serde_json::Value, PathBuf) {
    (run_file_completed(&scenario(name), prefix, &out, &[]), out)
}

/// `fleet run NAME --out OUT EXTRA...` (e.g. `--clock realtime`), which must complete; returns
/// its summary.
pub fn run_completed_with(
    name: &str,
    prefix: &str,
    out: &Path,
    extra: &[&str],
) -> serde_json::Value {
    run_file_completed(&scenario(name), prefix, out, extra)
}

/// Runs the scenario file `path` into `out` and requires a completed run.
pub fn run_path_completed(path: &Path, prefix: &str, out: PathBuf) -> (serde_json::Value, PathBuf) {
    (run_file_completed(path, prefix, &out, &[]), out)
}

/// `fleet run PATH --out OUT EXTRA...`, which must complete; returns its summary.
pub fn run_file_completed(
    path: &Path,
    prefix: &str,
    out: &Path,
    extra: &[&str],
) -> serde_json::Value {
    let name = path.display();
    let output = fleet(prefix)
        .arg("run")
        .arg(path)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("fleet can be started");
    check!(
        output.status.success(),
        out,
        output,
        "fleet run {name} failed"
    );
    let summary = read_summary(out);
    check!(
        summary["completed"] == true,
        out,
        output,
        "{name} did not complete"
    );
    summary
}

/// A scenario file in `scratch` that takes the shipped scenario `base` and adds `extra` (TOML:
/// overridden fields, `[[fault]]` entries, ...).
pub fn variant(scratch: &Scratch, base: &str, name: &str, extra: &str) -> PathBuf {
    let path = scratch.path.join(format!("{name}.toml"));
    let text = format!(
        "base = {:?}\nname = {name:?}\n{extra}\n",
        scenario(base).display().to_string()
    );
    std::fs::write(&path, text).expect("scenario variant written");
    path
}

/// A results CSV as rows of `column -> value`.
pub fn csv(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    lines
        .map(|line| {
            header
                .iter()
                .cloned()
                .zip(line.split(',').map(str::to_string))
                .collect()
        })
        .collect()
}

/// No shared-memory file of this test's prefix is left; then removes its domain counter.
pub fn assert_no_leftovers(prefix: &str) {
    let leftovers = leftover_shared_memory(prefix);
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}"
    );
    remove_domain_counter(prefix);
}

/// Starts `fleet run` (from `command`, a [`fleet`] command the caller may add environment to)
/// on Example 1 made practically endless, and waits until the plant is ticking. Returns the
/// guarded `fleet` process and the results folder.
pub fn start_long_fleet(command: Command, scratch: &Scratch) -> (ChildGuard, PathBuf) {
    start_long_fleet_with(command, scratch, "")
}

/// [`start_long_fleet`] with `extra` added to the scenario (TOML: sections, overrides).
pub fn start_long_fleet_with(
    mut command: Command,
    scratch: &Scratch,
    extra: &str,
) -> (ChildGuard, PathBuf) {
    let long_run = scratch.path.join("long.toml");
    let base = workspace().join("scenarios").join("ch4-ex1-proposed.toml");
    std::fs::write(
        &long_run,
        format!(
            "base = {:?}\nname = \"ch4-long\"\nduration_ticks = 10000000\n{extra}\n",
            base.display().to_string()
        ),
    )
    .expect("scenario written");
    let out = scratch.path.join("out");
    command.arg("run").arg(&long_run).arg("--out").arg(&out);
    let guard = ChildGuard::spawn(command);
    let started = std::time::Instant::now();
    while !std::fs::read_to_string(out.join("logs/plant.log")).is_ok_and(|l| l.contains("starting"))
    {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(60),
            "fleet never started\n{}",
            logs(&out)
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    (guard, out)
}
