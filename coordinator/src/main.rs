//! `coordinator --scenario FILE --run RUN --out DIR`: seeds a fleet run and collects it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use msgs::RunId;

#[derive(Debug, Parser)]
#[command(about = "Coordinator of a DMPC fleet run: serves the scenario, collects the results")]
struct Args {
    #[arg(long)]
    scenario: PathBuf,
    #[arg(long)]
    run: RunId,
    /// Results directory.
    #[arg(long)]
    out: PathBuf,
    /// Overrides the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// `fleet` is on stdin (it applies process faults and reports what its children do).
    #[arg(long)]
    launcher: bool,
    /// Overrides the scenario's clock mode (lockstep or realtime).
    #[arg(long)]
    clock: Option<scenario::ClockMode>,
    /// Overrides the scenario's real-time scale.
    #[arg(long)]
    time_scale: Option<f64>,
    /// Overrides the scenario's agents per process (`[processes] agents_per_process`).
    #[arg(long)]
    group: Option<u64>,
    /// Fields of the scenario changed for this run (`fleet run --set`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<scenario::Setting>,
    #[arg(long)]
    log_file: Option<PathBuf>,
    #[arg(long)]
    log_stderr: bool,
}

fn main() -> anyhow::Result<ExitCode> {
    let started = std::time::Instant::now();
    let args = Args::parse();
    bus::exit_with_parent().context("tying this process to its fleet")?;
    let _process_span =
        bus::logging::init("coordinator", args.log_file.as_deref(), args.log_stderr)
            .context("opening the log file")?;
    bus::logging::logged(run(&args, started))
}

fn run(args: &Args, started: std::time::Instant) -> anyhow::Result<ExitCode> {
    let overrides = scenario::Overrides {
        seed: args.seed,
        clock_mode: args.clock,
        time_scale: args.time_scale,
        agents_per_process: args.group,
        sets: args.sets.clone(),
    };
    let scenario = scenario::load_with(&args.scenario, &overrides, &kinds::REGISTRY)?;
    tracing::info!(summary = scenario.summary_line(), "scenario loaded");
    match bus::cleanup_dead_nodes() {
        Ok(0) => {}
        Ok(cleaned) => tracing::info!(cleaned, "removed dead nodes of earlier runs"),
        Err(error) => tracing::warn!(%error, "could not clean up dead nodes"),
    }
    let bus = bus::Bus::new(&args.run, "coordinator")?;
    // The run's first node made the domain counter, open to every user.
    bus::files::restrict_domain_counter(&bus::prefix());
    let mut trajectories =
        coordinator::results_stream::TrajectoryStream::create(&args.out, &scenario);
    let (collected, release) =
        coordinator::collect::run(&bus, &scenario, (args.launcher, started), &mut trajectories)?;
    let results = (&collected, trajectories);
    let summary = match coordinator::results::write_all(&args.out, &scenario, results) {
        Ok(summary) => summary,
        Err(failure) => {
            coordinator::collect::announce(&format!(
                "{} {failure}",
                coordinator::progress::RESULTS_LOST
            ));
            return Err(failure.into());
        }
    };
    // The summary is written: a fleet that does not leave in time (or a stop request while
    // it leaves) changes nothing in it.
    if let Err(error) = release.wait_for_fleet_exit(&bus, Duration::from_secs(5)) {
        tracing::warn!(%error, "not waiting for the fleet to leave");
    }
    let completed = summary["completed"].as_bool().unwrap_or(false);
    tracing::info!(completed, out = %args.out.display(), "results written");
    Ok(if completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
