//! `fleet`: starts, watches and reproduces DMPC fleet runs.

// clap's help text is these doc comments, `<scenario>` and the like its own notation for
// arguments; rustdoc would read them as HTML.
#![allow(rustdoc::invalid_html_tags)]

#[macro_use]
mod terminal;

mod bench_realtime;
mod bench_scale;
mod children;
mod exits;
mod live;
mod memory;
mod out_dir;
mod plot;
mod reproduce;
mod run;
mod shm;
mod summary;
mod supervise;
mod sweep;
mod sweep_plan;
mod sweep_results;
mod table;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "fleet",
    version,
    about = "Multi-process DMPC fleet runtime: run, validate and reproduce scenarios"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario: one coordinator, one plant and one agent process per vessel (or per
    /// group of vessels, `--group`).
    Run {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Results folder (default: runs/<scenario>-<UTC time>); refused if it holds files,
        /// unless --force.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Empty the results folder first if it holds an earlier run's results.
        #[arg(long)]
        force: bool,
        /// Overrides the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Overrides the scenario's clock: lockstep (deterministic) or realtime.
        #[arg(long)]
        clock: Option<scenario::ClockMode>,
        /// Real time: this many times faster than real (a tick lasts T / S of wall time);
        /// for a run on the real-time clock only (`--clock realtime`, or the scenario's).
        #[arg(long)]
        time_scale: Option<f64>,
        /// Mirror every process's log to the terminal.
        #[arg(short, long)]
        verbose: bool,
        /// How much nicer (lower in scheduling priority) the agents run than the plant and the
        /// coordinator, 0 to 19 (docs/REALTIME.md "Priorities").
        #[arg(long, default_value_t = run::AGENT_NICE, value_parser = clap::value_parser!(u8).range(0..=19))]
        agent_nice: u8,
        /// Puts this many agents in each agent process, one loop for all of them (overrides
        /// `[processes] agents_per_process`; 1 to 4096, default 1).
        #[arg(long)]
        group: Option<u64>,
        /// Changes one field of the scenario for this run, checked like the file: a dotted
        /// key through its tables and a TOML value (`--set controller.horizon=12 --set
        /// delays.max=3`); repeatable, a later one wins. The results' `scenario.toml` has it.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<scenario::Setting>,
    },
    /// Run a scenario over seeds and a grid of settings, each run a fleet of processes, then
    /// write sweep.csv (a row per run) and sweep.json (each number's mean, std, range and 95 %
    /// interval per grid point).
    Sweep {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Seeds: 1..20 (both ends included), 1,5,9 or 3 (default: the scenario's seed).
        #[arg(long)]
        seeds: Option<sweep_plan::Seeds>,
        /// Changes one field for every run, as `fleet run --set` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<scenario::Setting>,
        /// One axis of the grid: a key and its values, comma-separated (repeatable; the runs
        /// cover every combination, each with every seed).
        #[arg(long, value_name = "KEY=V1,V2,...")]
        grid: Vec<sweep_plan::GridAxis>,
        /// Fleets run at once.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
        jobs: u16,
        /// Output folder (default: runs/sweep-<scenario>-<UTC time>); refused if it holds
        /// files, unless --force.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Empty the output folder first if it holds an earlier sweep's results.
        #[arg(long)]
        force: bool,
    },
    /// Redraw a finished run's states and inputs figures from its results folder (into
    /// RUN/figures/), or overlay several runs (into --out).
    Plot {
        /// Results folders (a `fleet run`'s `--out`); two or more are overlaid.
        #[arg(required = true, value_name = "RUN")]
        runs: Vec<PathBuf>,
        /// File format: png or svg.
        #[arg(long, default_value_t = figures::Format::Png)]
        format: figures::Format,
        /// Draw only this figure: states or inputs.
        #[arg(long, value_name = "NAME")]
        only: Option<String>,
        /// Output folder (default for one run: RUN/figures; required for several).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Check a scenario file without running it.
    Validate {
        /// The scenario file (TOML).
        scenario: PathBuf,
    },
    /// Run a named thesis experiment and write REPORT.md beside the printed results.
    Reproduce {
        /// Experiment name, a controller kind's (an unknown name lists them).
        name: String,
        /// Output folder (default: runs/reproduce-<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a named benchmark: scale (a kind's fleets of growing size, over the runtime and
    /// in-process) or realtime (the same fleets on the real-time clock at several periods).
    Bench {
        /// Benchmark name: scale or realtime.
        name: String,
        /// The scaled fleet (a controller kind's; default: the registry's first).
        #[arg(long)]
        fleet: Option<String>,
        /// Fleet sizes, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "5,20,50,100,200")]
        sizes: Vec<usize>,
        /// Ticks per run.
        #[arg(long, default_value_t = 50)]
        ticks: u64,
        /// realtime: the wall-clock periods to run each size at, milliseconds, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "100,50,20,10")]
        periods_ms: Vec<f64>,
        /// Agents per agent process to run each size with (`fleet run --group`),
        /// comma-separated: 1 is a process per agent.
        #[arg(long, value_delimiter = ',', default_value = "1", value_parser = clap::value_parser!(u64).range(1..=4096))]
        groups: Vec<u64>,
        /// Seed of the graphs, initial states and delays.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Output folder (default: runs/bench-<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Only the runtime, not the in-process comparison.
        #[arg(long, conflicts_with = "in_process_only")]
        runtime_only: bool,
        /// Only the in-process runner, not the runtime.
        #[arg(long)]
        in_process_only: bool,
        /// Write this many KiB of memory before each agent's turn in the in-process runner,
        /// to see what a step costs with caches as cold as an agent process finds them (its
        /// rate then counts the writing too; its step times do not).
        #[arg(long, default_value_t = 0, requires = "in_process_only")]
        cool_caches_kib: usize,
        /// Bytes between two of those writes: 64 (a cache line) cools the caches, 4096 (a
        /// page) mostly the TLB.
        #[arg(long, default_value_t = 64, requires = "cool_caches_kib")]
        cool_caches_stride: usize,
    },
    /// List the running fleets, or one run's processes with their pids and states.
    Ps {
        /// A run id, as `fleet run` prints it (without one: every running fleet).
        run: Option<String>,
    },
    /// Remove the shared-memory files of runs whose fleet is gone (`fleet run` does it too).
    Clean,
    /// SIGKILL one process of a running fleet (an agent id, or `plant`, `coordinator`).
    Kill {
        /// The run id, as `fleet run` prints it.
        run: String,
        /// An agent id, or `plant`, `coordinator`.
        process: String,
    },
    /// SIGSTOP one process of a running fleet (it freezes until `fleet resume`).
    Stall {
        /// The run id, as `fleet run` prints it.
        run: String,
        /// An agent id, or `plant`, `coordinator`.
        process: String,
    },
    /// SIGCONT a stalled process.
    Resume {
        /// The run id, as `fleet run` prints it.
        run: String,
        /// An agent id, or `plant`, `coordinator`.
        process: String,
    },
    /// Start a new process for a killed agent; it rejoins the running fleet.
    Restart {
        /// The run id, as `fleet run` prints it.
        run: String,
        /// An agent id, or `plant`, `coordinator`.
        process: String,
    },
    /// Hold back every message out of an agent by extra ticks, for a number of ticks.
    Delay {
        /// The run id, as `fleet run` prints it.
        run: String,
        /// The agent id.
        process: String,
        /// Extra delay on every outgoing link, in ticks (1 to 1000, as a scenario's delays).
        #[arg(value_parser = clap::value_parser!(u32).range(1..=i64::from(scenario::limits::MAX_DELAY_TICKS)))]
        extra_ticks: u32,
        /// How long, in ticks (1 to 10 000 000, as a scenario's duration).
        #[arg(long = "for", default_value_t = 20, value_parser = fault_ticks())]
        for_ticks: u64,
    },
    /// Drop a fraction of an agent's outgoing messages, for a number of ticks.
    Drop {
        /// The run id, as `fleet run` prints it.
        run: String,
        /// The agent id.
        process: String,
        /// Share of messages lost, in [0, 1].
        #[arg(value_parser = fraction)]
        fraction: f64,
        /// How long, in ticks (1 to 10 000 000, as a scenario's duration).
        #[arg(long = "for", default_value_t = 20, value_parser = fault_ticks())]
        for_ticks: u64,
    },
}

/// A live link fault lasts 1 to `MAX_DURATION_TICKS` ticks: its end tick cannot overflow.
fn fault_ticks() -> clap::builder::RangedU64ValueParser<u64> {
    clap::value_parser!(u64).range(1..=scenario::limits::MAX_DURATION_TICKS)
}

/// A share of messages, a finite number in [0, 1].
fn fraction(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if value.is_finite() && (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(format!("{value} is not a share in [0, 1]"))
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            errln!("error: cannot start the async runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    let result = match cli.command {
        Command::Run {
            scenario,
            out,
            seed,
            clock,
            time_scale,
            verbose,
            agent_nice,
            group,
            sets,
            force,
        } => runtime.block_on(run::run_and_report(&run::RunOptions {
            scenario,
            out,
            seed,
            verbose,
            clock_mode: clock,
            time_scale,
            agent_nice: Some(agent_nice),
            group,
            sets,
            force,
        })),
        Command::Sweep {
            scenario,
            seeds,
            sets,
            grid,
            jobs,
            out,
            force,
        } => {
            let name = scenario
                .file_stem()
                .map_or_else(|| "scenario".into(), |s| s.to_string_lossy().into_owned());
            let options = sweep::SweepOptions {
                out: out.unwrap_or_else(|| {
                    out_dir::default_for(&format!("sweep-{name}"), std::time::SystemTime::now())
                }),
                scenario,
                seeds: seeds.map(|s| s.0),
                sets,
                grid,
                jobs: usize::from(jobs),
                force,
            };
            runtime.block_on(sweep::sweep(&options))
        }
        Command::Plot {
            runs,
            format,
            only,
            out,
        } => plot::plot(&plot::PlotOptions {
            runs,
            format,
            only,
            out,
        })
        .map_err(anyhow::Error::from),
        Command::Validate { scenario } => validate(&scenario),
        Command::Ps { run } => live::ps(run.as_deref()),
        Command::Clean => shm::clean(),
        Command::Kill { run, process } => live::request(&run, &live::LiveRequest::Kill { process }),
        Command::Stall { run, process } => {
            live::request(&run, &live::LiveRequest::Stall { process })
        }
        Command::Resume { run, process } => {
            live::request(&run, &live::LiveRequest::Resume { process })
        }
        Command::Restart { run, process } => {
            live::request(&run, &live::LiveRequest::Restart { process })
        }
        Command::Delay {
            run,
            process,
            extra_ticks,
            for_ticks,
        } => live::request(
            &run,
            &live::LiveRequest::Delay {
                process,
                extra_ticks,
                for_ticks,
            },
        ),
        Command::Drop {
            run,
            process,
            fraction,
            for_ticks,
        } => live::request(
            &run,
            &live::LiveRequest::Drop {
                process,
                fraction,
                for_ticks,
            },
        ),
        Command::Reproduce { name, out } => runtime.block_on(reproduce::reproduce(&name, out)),
        Command::Bench {
            name,
            fleet,
            sizes,
            ticks,
            periods_ms,
            groups,
            seed,
            out,
            runtime_only,
            in_process_only,
            cool_caches_kib,
            cool_caches_stride,
        } => {
            let options = bench_scale::ScaleOptions {
                fleet,
                out: out.unwrap_or_else(|| PathBuf::from("runs").join(format!("bench-{name}"))),
                sizes,
                ticks,
                seed,
                runtime_only,
                in_process_only,
                cool_caches_kib,
                cool_caches_stride,
                periods_ms,
                groups,
            };
            runtime.block_on(bench_scale::bench(&name, &options))
        }
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            errln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn validate(path: &std::path::Path) -> anyhow::Result<ExitCode> {
    match scenario::load(path, &kinds::REGISTRY) {
        Ok(scenario) => {
            outln!("ok: {}", scenario.summary_line());
            Ok(ExitCode::SUCCESS)
        }
        Err(error) => {
            errln!("error: {error}");
            Ok(ExitCode::from(2))
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::Cli;

    fn parses(args: &[&str]) -> bool {
        Cli::try_parse_from(["fleet"].iter().chain(args)).is_ok()
    }

    /// Live fault arguments are held to a scenario's ranges: an end tick that overflows, a
    /// delay beyond 1000 ticks or a share that is not in [0, 1] is refused before it is sent.
    #[test]
    fn absurd_live_fault_arguments_are_refused() {
        assert!(parses(&["delay", "run", "2", "3", "--for", "5"]));
        assert!(!parses(&[
            "delay",
            "run",
            "2",
            "3",
            "--for",
            "18446744073709551615"
        ]));
        assert!(!parses(&["delay", "run", "2", "4294967295"]));
        assert!(!parses(&["delay", "run", "2", "0"]));
        assert!(parses(&["drop", "run", "2", "0.5"]));
        for share in ["NaN", "inf", "-0.1", "1.5", "half"] {
            assert!(!parses(&["drop", "run", "2", share]), "{share}");
        }
        assert!(!parses(&["drop", "run", "2", "0.5", "--for", "0"]));
    }
}
