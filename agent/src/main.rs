//! `agent --run RUN --id ID`: one vessel's agent process.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use msgs::clock::ClockModeSetup;
use msgs::{RunId, VesselId};

#[derive(Debug, Parser)]
#[command(about = "Agent process of a DMPC fleet: one vessel's controller")]
struct Args {
    /// Run id given by `fleet run`.
    #[arg(long)]
    run: RunId,
    /// Vessel id (1..65535) this agent controls.
    #[arg(long)]
    id: VesselId,
    /// A restarted agent joining a running fleet (it does not assume its neighbours' first
    /// broadcasts; it waits for their next ones).
    #[arg(long)]
    rejoin: bool,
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
    let _process_span = bus::logging::init(
        &format!("agent-{}", args.id),
        args.log_file.as_deref(),
        args.log_stderr,
    )
    .context("opening the log file")?;
    bus::logging::logged(run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let bus = bus::Bus::new(&args.run, &format!("agent-{}", args.id))?;
    let setup = agent::runtime::receive_setup(&bus, args.id)?;
    let start = if args.rejoin {
        agent::runtime::Start::Rejoin
    } else {
        agent::runtime::Start::Fresh
    };
    match setup.clock.clock.mode {
        ClockModeSetup::Lockstep => agent::runtime::run(&bus, setup, start, &kinds::REGISTRY)?,
        ClockModeSetup::Realtime => agent::realtime::run(&bus, setup, start, &kinds::REGISTRY)?,
    };
    Ok(())
}
