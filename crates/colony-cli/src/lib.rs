//! The `colony` command line: run scenarios, regenerate the paper's figures.
//!
//! Exit codes: `0` success; `1` an output could not be written; `2` bad input (an unreadable,
//! malformed or invalid scenario, or bad arguments); `3` a numerical failure (relaxation not
//! converged, a non-finite state), after the outputs and `last_good.json` are written.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod figures;
pub mod output;
pub mod plot;
pub mod run;
pub mod simulate;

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
}

impl CliError {
    /// The process exit code of this failure.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Io(_) => 1,
            Self::Input(_) => 2,
            Self::Physical(_) => 3,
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
    match execute(&cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// Executes one command.
///
/// # Errors
/// The command's [`CliError`].
pub fn execute(command: &Command) -> Result<(), CliError> {
    match command {
        Command::Run { scenario, out } => {
            let dir = run::run_file(scenario, out.as_deref())?;
            println!("wrote {}", dir.display());
            Ok(())
        }
        Command::Figures { scenarios, out } => figures::write_all(scenarios, out),
    }
}
