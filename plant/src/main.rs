//! `plant --run RUN`: the fleet's plant process.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use msgs::clock::ClockModeSetup;
use msgs::RunId;

#[derive(Debug, Parser)]
#[command(about = "Plant process of a DMPC fleet: owns the vessels' true states and the clock")]
struct Args {
    /// Run id given by `fleet run`.
    #[arg(long)]
    run: RunId,
    /// Log file (default: stderr only).
    #[arg(long)]
    log_file: Option<PathBuf>,
    /// Mirror the log file to stderr.
    #[arg(long)]
    log_stderr: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    bus::exit_with_parent().context("tying this process to its fleet")?;
    let _process_span = bus::logging::init("plant", args.log_file.as_deref(), args.log_stderr)
        .context("opening the log file")?;
    bus::logging::logged(run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let bus = bus::Bus::new(&args.run, "plant")?;
    let setup = plant::lockstep::receive_setup(&bus)?;
    let outcome = match setup.clock.mode {
        ClockModeSetup::Lockstep => plant::lockstep::run(&bus, &setup, &kinds::REGISTRY)?,
        ClockModeSetup::Realtime => plant::realtime::run(&bus, &setup, &kinds::REGISTRY)?,
    };
    tracing::info!(?outcome, "plant finished");
    // A run that stopped early (a diverged vessel) is a result the coordinator reports, not a
    // failure of this process.
    if !outcome.completed {
        tracing::warn!(ticks = outcome.ticks, reason = %outcome.reason, "run stopped early");
    }
    Ok(())
}
