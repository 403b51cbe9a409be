//! Command-line interface: clap definitions, dispatch, error rendering and exit codes.
//!
//! Exit codes: 0 success, 1 invalid rig or data, 2 usage or I/O error.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod inspect;

/// rigcal: calibrate event-camera, lidar and frame-camera rigs from a TOML rig file.
#[derive(Debug, Parser)]
#[command(name = "rigcal", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Show what is in recordings: topics, types, counts, time span, resolution, point fields.
    Inspect(inspect::InspectArgs),
}

/// Parses the command line and runs the command.
pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Inspect(a) => ExitCode::from(inspect::run(&a)),
    }
}
