//! `agent --run RUN --id ID[,ID...] [--name NAME]`: the agent process of one vessel, or of a
//! group of vessels (docs/ARCHITECTURE.md "Agents grouped per process").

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
    /// Vessel ids (1..65535) this process controls, comma-separated: one agent each.
    #[arg(long, value_delimiter = ',', required = true)]
    id: Vec<VesselId>,
    /// The process's name on the bus (the coordinator knows its agents by it): `agent-ID` for
    /// one agent; `fleet run` names a group `agents-FIRST-LAST`.
    #[arg(long)]
    name: Option<String>,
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
    let name = match (&args.name, args.id.as_slice()) {
        (Some(name), _) => name.clone(),
        (None, [id]) => format!("agent-{id}"),
        (None, _) => anyhow::bail!("a process of several agents needs a --name"),
    };
    bus::exit_with_parent().context("tying this process to its fleet")?;
    let _process_span = bus::logging::init(&name, args.log_file.as_deref(), args.log_stderr)
        .context("opening the log file")?;
    bus::logging::logged(run(&args, &name))
}

fn run(args: &Args, name: &str) -> anyhow::Result<()> {
    let bus = bus::Bus::new(&args.run, name)?;
    let setups = agent::receive_setups(&bus, &args.id)?;
    let start = if args.rejoin {
        agent::Start::Rejoin
    } else {
        agent::Start::Fresh
    };
    let mode = setups.first().map(|setup| setup.clock.clock.mode);
    match mode {
        Some(ClockModeSetup::Realtime) => {
            agent::realtime::run(&bus, setups, start, &kinds::REGISTRY)?
        }
        _ => agent::lockstep::run(&bus, setups, start, &kinds::REGISTRY)?,
    };
    Ok(())
}
