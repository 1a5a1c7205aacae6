//! `fleet bench scale`: a kind's scaled fleet (`kind::ScaledFleet`, `--fleet`; the registry's
//! first by default) at growing sizes in lockstep, over the real runtime
//! (one process per agent, iceoryx2) and in-process (crate `inproc`: the same controllers,
//! delay lines and plant step in one thread, no IPC). Reports ticks per second, wall time per
//! tick and the runtime's overhead ratio, writes `scale.md`, `scale.json` and `scaling.png`.
//!
//! The runtime's rate is the plant's tick loop (its log line `tick loop finished ... loop_us`),
//! from the first tick to the last, without process start-up; the in-process rate is the
//! same ticks of [`inproc::InProcessFleet::run`].

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use coordinator::figures::{self, Series};
use serde::Serialize;

use crate::run::{run_bench_fleet, RunOptions};

#[derive(Debug, Clone)]
pub struct ScaleOptions {
    /// The scaled fleet's name (`None`: the registry's first).
    pub fleet: Option<String>,
    pub sizes: Vec<usize>,
    pub ticks: u64,
    pub seed: u64,
    pub out: PathBuf,
    /// Skip the in-process run (e.g. for a single large fleet).
    pub runtime_only: bool,
    /// Skip the runtime run.
    pub in_process_only: bool,
    /// Memory the in-process runner writes before each agent's turn, KiB (0: none; see
    /// [`inproc::InProcessFleet::cool_caches_between_agents`]).
    pub cool_caches_kib: usize,
    /// Bytes between two of those writes.
    pub cool_caches_stride: usize,
    /// `bench realtime`: the real-time periods to run each size at, milliseconds.
    pub periods_ms: Vec<f64>,
    /// Agents per agent process (`fleet run --group`) to run each size with.
    pub groups: Vec<u64>,
}

/// One fleet size's measurements.
#[derive(Debug, Clone, Serialize)]
struct Row {
    vessels: usize,
    /// Agents per agent process of the runtime's run.
    agents_per_process: u64,
    ticks: u64,
    runtime_completed: bool,
    runtime_ticks_per_s: Option<f64>,
    /// Whole `fleet run`, start-up and shutdown included.
    runtime_total_s: f64,
    in_process_ticks_per_s: Option<f64>,
    /// Mean wall time of an in-process controller step, microseconds.
    in_process_step_us: Option<f64>,
    /// Memory written before each in-process agent turn, KiB, and the bytes between writes.
    in_process_cooling_kib: usize,
    in_process_cooling_stride: usize,
    /// Controller steps that fell back (runtime, from the summary; in-process).
    runtime_fallbacks: Option<u64>,
    in_process_fallbacks: Option<u64>,
}

impl Row {
    /// Runtime wall time per tick over in-process wall time per tick.
    fn overhead(&self) -> Option<f64> {
        Some(self.in_process_ticks_per_s? / self.runtime_ticks_per_s?)
    }
}

/// The most memory `--cool-caches-kib` may ask for: 1 GiB, far past any cache and TLB reach.
const MAX_COOLING_KIB: usize = 1 << 20;

pub async fn run(options: &ScaleOptions) -> anyhow::Result<ExitCode> {
    if options.cool_caches_kib > MAX_COOLING_KIB {
        bail!(
            "--cool-caches-kib {} is more than {MAX_COOLING_KIB} (1 GiB)",
            options.cool_caches_kib
        );
    }
    let fleet = scaled_fleet(options)?;
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("creating {}", options.out.display()))?;
    let mut rows = Vec::new();
    for &vessels in &options.sizes {
        let in_process = measure_in_process(options, fleet, vessels)?;
        for &group in &options.groups {
            let mut row = in_process.clone();
            row.agents_per_process = group;
            if !options.in_process_only {
                measure_runtime(options, fleet, &mut row).await?;
            }
            rows.push(row);
            // Write as we go: a large fleet that fails still leaves the smaller ones' numbers.
            write_outputs(&options.out, fleet, &rows)?;
        }
    }
    outln!("{}", table(&rows));
    outln!("results: {}", options.out.display());
    Ok(
        if options.in_process_only || rows.iter().all(|r| r.runtime_completed) {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        },
    )
}

/// The scaled fleet `--fleet` names (the registry's first without it).
pub(crate) fn scaled_fleet(options: &ScaleOptions) -> anyhow::Result<&'static kind::ScaledFleet> {
    let Some(fleet) = kinds::REGISTRY.scaled_fleet(options.fleet.as_deref()) else {
        let known: Vec<&str> = kinds::REGISTRY.scaled_fleets().map(|f| f.name).collect();
        bail!(
            "unknown scaled fleet {:?}; known: {}",
            options.fleet.as_deref().unwrap_or_default(),
            known.join(", ")
        );
    };
    Ok(fleet)
}

/// Writes the scaled fleet's scenario of `vessels` (`scale-<vessels>.toml` in the output
/// folder) and loads it.
pub(crate) fn write_scenario(
    options: &ScaleOptions,
    fleet: &kind::ScaledFleet,
    vessels: usize,
) -> anyhow::Result<(PathBuf, scenario::Scenario)> {
    let path = options.out.join(format!("scale-{vessels}.toml"));
    std::fs::write(
        &path,
        (fleet.scenario)(vessels, options.ticks, options.seed),
    )
    .with_context(|| format!("writing {}", path.display()))?;
    let scenario = scenario::load(&path, &kinds::REGISTRY)?;
    Ok((path, scenario))
}

/// The in-process run of `vessels` (a row without the runtime's numbers yet).
fn measure_in_process(
    options: &ScaleOptions,
    fleet: &kind::ScaledFleet,
    vessels: usize,
) -> anyhow::Result<Row> {
    let (_, scenario) = write_scenario(options, fleet, vessels)?;
    let mut row = Row {
        vessels,
        agents_per_process: 1,
        ticks: options.ticks,
        runtime_completed: false,
        runtime_ticks_per_s: None,
        runtime_total_s: 0.0,
        in_process_ticks_per_s: None,
        in_process_step_us: None,
        in_process_cooling_kib: options.cool_caches_kib,
        in_process_cooling_stride: options.cool_caches_stride,
        runtime_fallbacks: None,
        in_process_fallbacks: None,
    };
    if !options.runtime_only {
        errln!("{vessels} vessels in-process ...");
        let mut fleet = inproc::InProcessFleet::from_scenario(&scenario, &kinds::REGISTRY)?;
        fleet
            .cool_caches_between_agents(options.cool_caches_kib * 1024, options.cool_caches_stride);
        let started = Instant::now();
        fleet.run()?;
        row.in_process_ticks_per_s = Some(options.ticks as f64 / started.elapsed().as_secs_f64());
        row.in_process_step_us = Some(fleet.stats().mean_step_us());
        row.in_process_fallbacks = Some(fleet.stats().fallbacks.values().sum());
    }
    Ok(row)
}

/// The runtime's run of the row's fleet, `row.agents_per_process` agents a process.
async fn measure_runtime(
    options: &ScaleOptions,
    fleet: &kind::ScaledFleet,
    row: &mut Row,
) -> anyhow::Result<()> {
    let (vessels, group) = (row.vessels, row.agents_per_process);
    let (path, scenario) = write_scenario(options, fleet, vessels)?;
    let scenario = grouped(scenario, group);
    errln!("{vessels} vessels over the runtime, {group} a process ...");
    let run_out = options.out.join(run_folder(vessels, group));
    let _ = std::fs::remove_dir_all(&run_out);
    let started = Instant::now();
    let run_options = RunOptions {
        scenario: path,
        out: Some(run_out.clone()),
        seed: None,
        verbose: false,
        group: Some(group),
        // The bench's own folders: an earlier bench's run is replaced.
        force: true,
        ..RunOptions::default()
    };
    let result = run_bench_fleet(&run_options, &scenario).await?;
    row.runtime_total_s = started.elapsed().as_secs_f64();
    row.runtime_completed = result.completed;
    row.runtime_ticks_per_s = tick_loop_us(&run_out.join("logs").join("plant.log"))
        .map(|(ticks, us)| ticks as f64 / (us as f64 * 1e-6));
    row.runtime_fallbacks = result.summary.as_ref().and_then(|s| {
        s["agents"]
            .as_array()
            .map(|agents| agents.iter().filter_map(|a| a["fallbacks"].as_u64()).sum())
    });
    Ok(())
}

/// `scenario` run with `group` agents a process (what `--group` makes of it).
pub(crate) fn grouped(mut scenario: scenario::Scenario, group: u64) -> scenario::Scenario {
    scenario.agents_per_process = usize::try_from(group).unwrap_or(usize::MAX);
    scenario
}

/// A run's results folder: `run-100`, or `run-100-g10` with 10 agents a process.
pub(crate) fn run_folder(vessels: usize, group: u64) -> String {
    if group == 1 {
        format!("run-{vessels}")
    } else {
        format!("run-{vessels}-g{group}")
    }
}

/// `(ticks, loop_us)` from the plant's `tick loop finished` line.
pub(crate) fn tick_loop_us(plant_log: &Path) -> Option<(u64, u64)> {
    let text = std::fs::read_to_string(plant_log).ok()?;
    let line = text
        .lines()
        .rev()
        .find(|l| l.contains("tick loop finished"))?;
    let field = |name: &str| -> Option<u64> {
        let start = line.find(&format!("{name}="))? + name.len() + 1;
        let digits: String = line[start..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect();
        digits.parse().ok()
    };
    Some((field("ticks")?, field("loop_us")?))
}

fn number(value: Option<f64>, digits: usize) -> String {
    value.map_or("-".into(), |v| format!("{v:.digits$}"))
}

fn count(value: Option<u64>) -> String {
    value.map_or("-".into(), |v| v.to_string())
}

/// The whole fleet run's wall time, or why there is none.
fn whole_run(row: &Row) -> String {
    match (row.runtime_completed, row.runtime_total_s > 0.0) {
        (true, _) => format!("{:.1}", row.runtime_total_s),
        (false, true) => format!("{:.1} (did not complete)", row.runtime_total_s),
        (false, false) => "not run".into(),
    }
}

fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| vessels | agents a process | ticks | runtime ticks/s | runtime ms/tick | in-process ticks/s | \
         in-process ms/tick | in-process us/step | overhead (runtime / in-process) | fallbacks (runtime / in-process) \
         | whole fleet run [s] |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for row in rows {
        let per_tick = |rate: Option<f64>| rate.map(|r| 1e3 / r);
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} |",
            row.vessels,
            row.agents_per_process,
            row.ticks,
            number(row.runtime_ticks_per_s, 1),
            number(per_tick(row.runtime_ticks_per_s), 2),
            number(row.in_process_ticks_per_s, 1),
            number(per_tick(row.in_process_ticks_per_s), 2),
            number(row.in_process_step_us, 2),
            number(row.overhead(), 2),
            count(row.runtime_fallbacks),
            count(row.in_process_fallbacks),
            whole_run(row),
        );
    }
    if let Some(row) = rows.iter().find(|r| r.in_process_cooling_kib > 0) {
        let _ = writeln!(
            out,
            "\nIn-process, {} KiB of memory were written before each agent's turn, a byte every \
             {} (caches cooled as in a fleet of processes): its ticks/s count that writing too, \
             its us/step do not.",
            row.in_process_cooling_kib, row.in_process_cooling_stride
        );
    }
    out
}

fn write_outputs(out: &Path, fleet: &kind::ScaledFleet, rows: &[Row]) -> anyhow::Result<()> {
    std::fs::write(out.join("scale.md"), table(rows))?;
    std::fs::write(out.join("scale.json"), serde_json::to_string_pretty(rows)?)?;
    let mut groups: Vec<u64> = rows.iter().map(|r| r.agents_per_process).collect();
    groups.sort_unstable();
    groups.dedup();
    let mut lines: Vec<Series> = groups
        .iter()
        .map(|&group| Series {
            label: match group {
                1 => "runtime (one process per agent, iceoryx2)".into(),
                k => format!("runtime ({k} agents a process, iceoryx2)"),
            },
            points: rows
                .iter()
                .filter(|r| r.agents_per_process == group)
                .filter_map(|r| Some((r.vessels as f64, r.runtime_ticks_per_s?)))
                .collect(),
        })
        .collect();
    let first_group = groups.first().copied().unwrap_or(1);
    lines.push(Series {
        label: "in-process (one thread, no IPC)".into(),
        points: rows
            .iter()
            .filter(|r| r.agents_per_process == first_group)
            .filter_map(|r| Some((r.vessels as f64, r.in_process_ticks_per_s?)))
            .collect(),
    });
    if lines.iter().any(|s| s.points.len() >= 2) {
        figures::plot_series_log_log(
            &out.join("scaling.png"),
            &format!("Lockstep fleets, {}: ticks per second", fleet.about),
            "vessels",
            "ticks per second",
            &lines,
        )?;
    }
    Ok(())
}

/// Dispatches `fleet bench NAME`.
pub async fn bench(name: &str, options: &ScaleOptions) -> anyhow::Result<ExitCode> {
    match name {
        "scale" => run(options).await,
        "realtime" => crate::bench_realtime::run(options).await,
        other => bail!("unknown benchmark {other:?}; known: scale, realtime"),
    }
}
