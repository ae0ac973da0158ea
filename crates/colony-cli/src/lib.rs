//! The `colony` command line: run scenarios, regenerate the paper's figures.
//!
//! Exit codes: `0` success; `1` an output could not be written; `2` bad input (an unreadable,
//! malformed or invalid scenario, or bad arguments); `3` a numerical failure (relaxation not
//! converged, a non-finite state), after the outputs and `last_good.json` are written; `4`
//! interrupted by SIGINT or SIGTERM, after a checkpoint and the summary are written.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod bench;
pub mod figures;
pub mod inspect;
pub mod lock;
pub mod output;
pub mod plot;
pub mod render;
pub mod run;
pub mod simulate;
pub mod study;
pub mod vtk;

/// A failure of a command, with its exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(String),
    /// A numerical failure: exit code 3.
    #[error("{0}")]
    Physical(String),
    /// An output could not be written: exit code 1.
    #[error("{0}")]
    Io(String),
    /// Stopped by SIGINT or SIGTERM after writing a checkpoint: exit code 4.
    #[error("{0}")]
    Interrupted(String),
}

impl CliError {
    /// The process exit code of this failure.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Io(_) => 1,
            Self::Input(_) => 2,
            Self::Physical(_) => 3,
            Self::Interrupted(_) => 4,
        }
    }
}

/// Growing, budding grains with the implicit overlap relaxation of Purqon & Viridi.
#[derive(Debug, Parser)]
#[command(name = "colony", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// More log output (-v: info, -vv: debug, -vvv: trace); `RUST_LOG` overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// Only errors.
    #[arg(short, long, global = true)]
    pub quiet: bool,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario: writes summary.json, final.json, series.csv, colony.png and series.png.
    Run {
        /// The scenario file.
        scenario: PathBuf,
        /// Output directory (default: the scenario's `output.dir`, else `out/<name>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace the outputs of an earlier run in the output directory.
        #[arg(long)]
        force: bool,
    },
    /// Continue a run from a checkpoint (bit-identical to the uninterrupted run).
    Resume {
        /// The checkpoint file (`DIR/checkpoints/checkpoint_NNNNNNNN.json`).
        checkpoint: PathBuf,
        /// Output directory (default: the run directory the checkpoint belongs to).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Check scenario files without running them.
    Validate {
        /// The scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
    },
    /// Print the JSON Schema of scenario files (docs/scenario.schema.json).
    Schema,
    /// Print the schedule a scenario gets: stages, systems, run conditions, detection,
    /// components and resources.
    Plan {
        /// The scenario file.
        scenario: PathBuf,
    },
    /// Draw a run's grains (coloured by a field) and its series plots from its output files.
    Render {
        /// The run's output directory.
        dir: PathBuf,
        /// Colour the grains by: generation, radius, mass, speed, parent, id.
        #[arg(long, default_value = "generation")]
        color_by: String,
        /// The picture to write (default DIR/render.png).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A work-precision study: run every combination of the varied fields and report error
    /// against wall time and dt (`study.csv`, `study.md`, `work_precision.png`).
    Study {
        /// The scenario file (not needed with --merge).
        scenario: Option<PathBuf>,
        /// `PATH=V1,V2,…`: a field by its JSON path and its values (repeatable; a grid).
        #[arg(long)]
        vary: Vec<study::Vary>,
        /// Run only the I-th of N parts of the grid.
        #[arg(long)]
        shard: Option<study::Shard>,
        /// Join the study.csv of these part directories instead of running.
        #[arg(long, num_args = 1..)]
        merge: Vec<PathBuf>,
        /// Skip the run at a quarter of `dt` that a scene without a closed form is compared
        /// with (its error is then NaN). For colonies, whose configuration does not converge
        /// pathwise: their study reads the packing fraction's convergence instead.
        #[arg(long)]
        no_fine_run: bool,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Scaling benchmarks: memory per grain, detection and sweeps against N on 1 and 2 threads
    /// (beside what the machine gives any loop on 2), the solvers on a dense random packing, a
    /// colony's growth (docs/performance.md).
    Bench {
        /// Grain counts of the scaling part (comma-separated; 0: skip).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "100,1000,10000,100000,1000000"
        )]
        sizes: Vec<usize>,
        /// Discs of the dense-packing comparison (0: skip).
        #[arg(long, default_value_t = 3_000)]
        packing: usize,
        /// The solvers the dense-packing comparison runs (comma-separated, in this order; all
        /// eight of the table in docs/performance.md without it).
        #[arg(long, value_delimiter = ',')]
        packing_solvers: Vec<String>,
        /// Grains of the memory probe (0: skip).
        #[arg(long, default_value_t = 1_000_000)]
        memory: usize,
        /// The scene grown step by step (`none`: skip).
        #[arg(long, default_value = "scenarios/yeast_colony_2d.json")]
        colony: PathBuf,
        /// The solvers the growth part compares.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "interior_point,apgd,mprgp,pgs"
        )]
        solvers: Vec<String>,
        /// Wall-time budget of each growth run, seconds.
        #[arg(long, default_value_t = 120.0)]
        budget: f64,
        /// Output directory.
        #[arg(long, default_value = "docs/bench")]
        out: PathBuf,
        /// Internal: measure the peak memory of N grains and print it (used by the memory part).
        #[arg(long, hide = true)]
        memory_probe: Option<usize>,
        /// Internal: the memory probe's lattice overlaps and `interior_point` relaxes it.
        #[arg(long, hide = true)]
        memory_probe_squeezed: bool,
    },
    /// Regenerate the seed paper's Figs. 1, 3, 4 and the convergence study from our runs.
    Figures {
        /// Directory holding the paper scenarios.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// Where to write the PNGs and CSVs.
        #[arg(long, default_value = "docs/figures")]
        out: PathBuf,
    },
}

/// Runs the command line on `std::env::args` and returns the process exit code.
#[must_use]
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    init_logging(cli.verbose, cli.quiet);
    // Run on a worker of the pool: a parallel loop started from outside the pool hands its work
    // to a worker and sleeps until it is done, which cost ~10 µs per loop — most of a colony
    // run's time, with a pass over a few thousand pairs taking less (measured: 3x on one thread).
    // The pool honours RAYON_NUM_THREADS.
    let result = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(|| execute(&cli.command)),
        Err(_) => execute(&cli.command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// The level of the `-v` and `-q` flags: `-q` errors only (whatever `-v` says), neither flag
/// warnings, `-v` info, `-vv` debug, `-vvv` or more trace.
fn log_level(verbose: u8, quiet: bool) -> tracing_subscriber::filter::LevelFilter {
    use tracing_subscriber::filter::LevelFilter;
    match (quiet, verbose) {
        (true, _) => LevelFilter::ERROR,
        (false, 0) => LevelFilter::WARN,
        (false, 1) => LevelFilter::INFO,
        (false, 2) => LevelFilter::DEBUG,
        _ => LevelFilter::TRACE,
    }
}

/// Logs go to stderr through `tracing`: warnings by default, `-v` info, `-vv` debug, `-vvv`
/// trace, `-q` errors only. A non-empty `RUST_LOG` overrides them, as a list of `target=level`
/// directives and a bare default level (`colony_cli=debug,info`), which `tracing-subscriber`'s
/// [`Targets`](tracing_subscriber::filter::Targets) parses without the regex engine of its
/// `EnvFilter`; a value it cannot parse is reported and the flags' level kept. Colours only on
/// a terminal.
fn init_logging(verbose: u8, quiet: bool) {
    use tracing_subscriber::filter::Targets;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let level = log_level(verbose, quiet);
    let mut filter = Targets::new().with_default(level);
    match std::env::var("RUST_LOG") {
        Ok(directives) if !directives.trim().is_empty() => match directives.parse::<Targets>() {
            Ok(parsed) => filter = parsed,
            Err(e) => eprintln!(
                "warning: RUST_LOG={directives:?} is not a log filter ({e}); kept {level}"
            ),
        },
        _ => {}
    }
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .without_time()
        .finish()
        .with(filter)
        .try_init();
}

/// Executes one command.
///
/// # Errors
/// The command's [`CliError`].
pub fn execute(command: &Command) -> Result<(), CliError> {
    match command {
        Command::Run {
            scenario,
            out,
            force,
        } => {
            let dir = run::run_file(scenario, out.as_deref(), *force)?;
            println!("wrote {}", dir.display());
            Ok(())
        }
        Command::Resume { checkpoint, out } => {
            let dir = run::resume_file(checkpoint, out.as_deref())?;
            println!("wrote {}", dir.display());
            Ok(())
        }
        Command::Validate { scenarios } => {
            print!("{}", inspect::validate(scenarios)?);
            Ok(())
        }
        Command::Render { dir, color_by, out } => {
            for path in render::render(dir, color_by, out.as_deref())? {
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        Command::Study {
            scenario,
            vary,
            shard,
            merge,
            no_fine_run,
            out,
        } => {
            if !merge.is_empty() {
                study::merge(merge, out)?;
            } else {
                let scenario = scenario.as_ref().ok_or_else(|| {
                    CliError::Input("colony study: give a SCENARIO or --merge DIR…".into())
                })?;
                study::study(scenario, vary, *shard, !*no_fine_run, out)?;
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Schema => {
            print!("{}", colony_scenario::json_schema());
            Ok(())
        }
        Command::Plan { scenario } => {
            print!("{}", inspect::plan(scenario)?);
            Ok(())
        }
        Command::Figures { scenarios, out } => figures::write_all(scenarios, out),
        Command::Bench {
            sizes,
            packing,
            packing_solvers,
            memory,
            colony,
            solvers,
            budget,
            out,
            memory_probe,
            memory_probe_squeezed,
        } => {
            if let Some(n) = memory_probe {
                return bench::memory_probe(*n, *memory_probe_squeezed);
            }
            let solvers = solvers
                .iter()
                .map(|s| {
                    serde_json::from_value(serde_json::Value::String(s.clone()))
                        .map_err(|_| CliError::Input(format!("--solvers: unknown solver {s:?}")))
                })
                .collect::<Result<Vec<colony_scenario::Solver>, _>>()?;
            let args = bench::BenchArgs {
                sizes: sizes.iter().copied().filter(|&n| n > 0).collect(),
                packing: *packing,
                packing_solvers: bench::packing_solvers(packing_solvers)?,
                memory: *memory,
                colony: (colony.as_os_str() != "none").then(|| colony.clone()),
                solvers,
                budget_s: *budget,
                out: out.clone(),
            };
            bench::run(&args)?;
            println!("wrote {}", out.display());
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::filter::LevelFilter;

    #[test]
    fn the_flags_set_the_log_level() {
        // The run logs one info line and nothing at the other levels, so the binary's tests
        // (`tests/cli.rs`) cannot tell most of these apart.
        assert_eq!(log_level(0, false), LevelFilter::WARN);
        assert_eq!(log_level(1, false), LevelFilter::INFO);
        assert_eq!(log_level(2, false), LevelFilter::DEBUG);
        assert_eq!(log_level(3, false), LevelFilter::TRACE);
        assert_eq!(log_level(200, false), LevelFilter::TRACE);
        for verbose in [0, 1, 2, 3] {
            assert_eq!(
                log_level(verbose, true),
                LevelFilter::ERROR,
                "-q and {verbose} -v"
            );
        }
    }
}
