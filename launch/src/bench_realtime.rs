//! `fleet bench realtime`: a kind's scaled fleet (`--fleet`, as `bench scale`) at each size of
//! `--sizes`, once in lockstep (the rate the machine holds without a clock) and then in real
//! time at every period of `--periods-ms`, longest first. Each run's `summary.json` gives the
//! late answers, the answers' arrival, the ticks' publication lateness and wake-up, start-up
//! and the CPU each kind of process used; a size holds a period when fewer than
//! [`HELD_LATE_PERCENT`] of its answers were late and the plant kept its instants (tick
//! lateness p99 below [`HELD_LATENESS_SHARE`] of the period: a plant that falls behind gives
//! its agents longer ticks, so few late answers alone prove nothing). Writes `realtime.md`, `realtime.json` and
//! `realtime.png` (the shortest period held, and lockstep's wall time per tick, by size).

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context};
use coordinator::figures::{self, Series};
use serde::Serialize;
use serde_json::Value;

use crate::bench_scale::{grouped, run_folder, tick_loop_us, write_scenario, ScaleOptions};
use crate::run::{run_bench_fleet, RunOptions};

/// Late answers below this share of all vessel-ticks: the period is held (issue 26's target).
pub const HELD_LATE_PERCENT: f64 = 0.1;
/// Tick lateness p99 below this share of the period: the plant kept its clock (issue 26's
/// target at 1000 agents: 10 ms at 100 ms).
pub const HELD_LATENESS_SHARE: f64 = 0.1;

/// One real-time run: `vessels` at `period_ms`.
#[derive(Debug, Clone, Serialize)]
struct Row {
    vessels: usize,
    agents_per_process: u64,
    period_ms: f64,
    ticks: u64,
    completed: bool,
    late_percent: Option<f64>,
    /// Answers on the tick's own measurement: arrival after the tick's instant (the deadline is
    /// the period).
    answer_p50_ms: Option<f64>,
    answer_p99_ms: Option<f64>,
    lateness_p50_ms: Option<f64>,
    lateness_p99_ms: Option<f64>,
    lateness_max_ms: Option<f64>,
    /// Until every sleeping agent had been woken.
    woken_p99_ms: Option<f64>,
    startup_s: Option<f64>,
    /// CPU per process kind over the whole run, start-up included.
    cpu_agents_s: Option<f64>,
    cpu_plant_s: Option<f64>,
    cpu_coordinator_s: Option<f64>,
}

impl Row {
    fn held(&self) -> bool {
        self.completed
            && self.late_percent.is_some_and(|p| p < HELD_LATE_PERCENT)
            && self
                .lateness_p99_ms
                .is_some_and(|p99| p99 < HELD_LATENESS_SHARE * self.period_ms)
    }
}

/// One size's lockstep reference.
#[derive(Debug, Clone, Serialize)]
struct Lockstep {
    vessels: usize,
    agents_per_process: u64,
    completed: bool,
    ms_per_tick: Option<f64>,
    startup_s: Option<f64>,
}

#[derive(Debug, Default, Serialize)]
struct Report {
    lockstep: Vec<Lockstep>,
    realtime: Vec<Row>,
}

pub async fn run(options: &ScaleOptions) -> anyhow::Result<ExitCode> {
    let fleet = crate::bench_scale::scaled_fleet(options)?;
    if options
        .periods_ms
        .iter()
        .any(|p| !p.is_finite() || *p < 1.0)
    {
        bail!("--periods-ms: every period must be at least 1 ms (the real-time clock's floor)");
    }
    let mut periods = options.periods_ms.clone();
    periods.sort_by(|a, b| b.total_cmp(a));
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("creating {}", options.out.display()))?;
    let mut report = Report::default();
    for &vessels in &options.sizes {
        let (path, scenario) = write_scenario(options, fleet, vessels)?;
        for &group in &options.groups {
            let scenario = grouped(scenario.clone(), group);
            let fleet_run = (path.as_path(), &scenario);
            report
                .lockstep
                .push(lockstep(options, fleet_run, (vessels, group)).await?);
            for &period_ms in &periods {
                let row = realtime(options, fleet_run, (vessels, group), period_ms).await?;
                report.realtime.push(row);
                // Write as we go: a run that fails still leaves the others' numbers.
                write_outputs(&options.out, fleet.name, &report)?;
            }
        }
    }
    write_outputs(&options.out, fleet.name, &report)?;
    outln!("{}", table(&report));
    outln!("results: {}", options.out.display());
    let all_completed =
        report.realtime.iter().all(|r| r.completed) && report.lockstep.iter().all(|r| r.completed);
    Ok(if all_completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

async fn lockstep(
    options: &ScaleOptions,
    (path, scenario): (&Path, &scenario::Scenario),
    (vessels, group): (usize, u64),
) -> anyhow::Result<Lockstep> {
    errln!("{vessels} vessels in lockstep, {group} a process ...");
    let out = options
        .out
        .join(format!("lockstep-{}", run_folder(vessels, group)));
    let run_options = RunOptions {
        scenario: path.to_path_buf(),
        out: Some(out.clone()),
        clock_mode: Some(scenario::ClockMode::Lockstep),
        group: Some(group),
        // The bench's own folders: an earlier bench's run is replaced.
        force: true,
        ..RunOptions::default()
    };
    let result = run_bench_fleet(&run_options, scenario).await?;
    Ok(Lockstep {
        vessels,
        agents_per_process: group,
        completed: result.completed,
        ms_per_tick: tick_loop_us(&out.join("logs").join("plant.log"))
            .map(|(ticks, us)| us as f64 / 1000.0 / ticks.max(1) as f64),
        startup_s: result.summary.as_ref().and_then(startup_s),
    })
}

async fn realtime(
    options: &ScaleOptions,
    (path, scenario): (&Path, &scenario::Scenario),
    (vessels, group): (usize, u64),
    period_ms: f64,
) -> anyhow::Result<Row> {
    errln!("{vessels} vessels in real time, {group} a process, {period_ms} ms ticks ...");
    let out = options.out.join(format!(
        "realtime-{}-{period_ms}ms",
        run_folder(vessels, group)
    ));
    let run_options = RunOptions {
        scenario: path.to_path_buf(),
        out: Some(out),
        clock_mode: Some(scenario::ClockMode::Realtime),
        time_scale: Some(scenario.sampling_period_s * 1000.0 / period_ms),
        group: Some(group),
        // The bench's own folders: an earlier bench's run is replaced.
        force: true,
        ..RunOptions::default()
    };
    let result = run_bench_fleet(&run_options, scenario).await?;
    let summary = result.summary.unwrap_or(Value::Null);
    let clock = &summary["clock"];
    let ms = |group: &str, key: &str| clock[group][key].as_f64();
    let cpu = |kind: &str| summary["cpu_s"][kind].as_f64();
    Ok(Row {
        vessels,
        agents_per_process: group,
        period_ms,
        ticks: summary["ticks"].as_u64().unwrap_or(0),
        completed: result.completed,
        late_percent: clock["late_answers"]["percent"].as_f64(),
        answer_p50_ms: ms("own_answer_arrival_ms", "median"),
        answer_p99_ms: ms("own_answer_arrival_ms", "p99"),
        lateness_p50_ms: ms("tick_lateness_ms", "median"),
        lateness_p99_ms: ms("tick_lateness_ms", "p99"),
        lateness_max_ms: ms("tick_lateness_ms", "max"),
        woken_p99_ms: ms("tick_woken_ms", "p99"),
        startup_s: startup_s(&summary),
        cpu_agents_s: cpu("agents"),
        cpu_plant_s: cpu("plant"),
        cpu_coordinator_s: cpu("coordinator"),
    })
}

fn startup_s(summary: &Value) -> Option<f64> {
    summary["startup_ms"].as_f64().map(|ms| ms / 1000.0)
}

fn number(value: Option<f64>, digits: usize) -> String {
    value.map_or("-".into(), |v| format!("{v:.digits$}"))
}

/// The shortest period each size held with `group` agents a process, if any.
fn shortest_held(report: &Report, (vessels, group): (usize, u64)) -> Option<f64> {
    report
        .realtime
        .iter()
        .filter(|r| r.vessels == vessels && r.agents_per_process == group && r.held())
        .map(|r| r.period_ms)
        .min_by(f64::total_cmp)
}

fn table(report: &Report) -> String {
    let mut out = String::from(
        "| vessels | agents a process | period [ms] | late answers [%] | answer p50 / p99 [ms] | tick lateness p50 / \
         p99 / max [ms] | woken p99 [ms] | start-up [s] | CPU agents / plant / coordinator [s] | \
         held |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|\n",
    );
    for row in &report.realtime {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} / {} | {} / {} / {} | {} | {} | {} / {} / {} | {} |",
            row.vessels,
            row.agents_per_process,
            row.period_ms,
            number(row.late_percent, 3),
            number(row.answer_p50_ms, 1),
            number(row.answer_p99_ms, 1),
            number(row.lateness_p50_ms, 2),
            number(row.lateness_p99_ms, 2),
            number(row.lateness_max_ms, 1),
            number(row.woken_p99_ms, 1),
            number(row.startup_s, 2),
            number(row.cpu_agents_s, 1),
            number(row.cpu_plant_s, 2),
            number(row.cpu_coordinator_s, 2),
            match (row.completed, row.held()) {
                (false, _) => "did not complete",
                (true, true) => "yes",
                (true, false) => "no",
            },
        );
    }
    out.push_str(
        "\n| vessels | agents a process | lockstep ms/tick | lockstep start-up [s] | shortest \
         period held [ms] |\n|---:|---:|---:|---:|---:|\n",
    );
    for lockstep in &report.lockstep {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            lockstep.vessels,
            lockstep.agents_per_process,
            number(lockstep.ms_per_tick, 2),
            number(lockstep.startup_s, 2),
            shortest_held(report, (lockstep.vessels, lockstep.agents_per_process))
                .map_or("none".into(), |p| p.to_string()),
        );
    }
    let _ = writeln!(
        out,
        "\nHeld: the run completed with fewer than {HELD_LATE_PERCENT} % of its vessel-ticks \
         late (an agent that did not send its answer on the tick's own measurement within the \
         tick) and its ticks' publication lateness p99 below {} % of the period.",
        HELD_LATENESS_SHARE * 100.0
    );
    out
}

fn write_outputs(out: &Path, fleet: &str, report: &Report) -> anyhow::Result<()> {
    std::fs::write(out.join("realtime.md"), table(report))?;
    std::fs::write(
        out.join("realtime.json"),
        serde_json::to_string_pretty(report)?,
    )?;
    let mut groups: Vec<u64> = report
        .lockstep
        .iter()
        .map(|l| l.agents_per_process)
        .collect();
    groups.sort_unstable();
    groups.dedup();
    let per_group = |group: u64| match group {
        1 => String::new(),
        k => format!(", {k} agents a process"),
    };
    let mut lines = Vec::new();
    for &group in &groups {
        let of_group = || {
            report
                .lockstep
                .iter()
                .filter(move |l| l.agents_per_process == group)
        };
        lines.push(Series {
            label: format!("shortest real-time period held [ms]{}", per_group(group)),
            points: of_group()
                .filter_map(|l| {
                    Some((l.vessels as f64, shortest_held(report, (l.vessels, group))?))
                })
                .collect(),
        });
        lines.push(Series {
            label: format!("lockstep wall time per tick [ms]{}", per_group(group)),
            points: of_group()
                .filter_map(|l| Some((l.vessels as f64, l.ms_per_tick?)))
                .collect(),
        });
    }
    if lines.iter().map(|l| l.points.len()).sum::<usize>() >= 2 {
        figures::plot_series_log_log(
            &out.join("realtime.png"),
            &format!("Real-time fleets ({fleet}): shortest period held"),
            "vessels",
            "milliseconds",
            &lines,
        )?;
    }
    Ok(())
}
