//! Command-line interface: clap definitions, dispatch, error rendering and exit codes.
//!
//! Exit codes: 0 success, 1 invalid rig or data, 2 usage or I/O error.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod check;
mod schema;

/// rigcal: calibrate event-camera, lidar and frame-camera rigs from a TOML rig file.
#[derive(Debug, Parser)]
#[command(
    name = "rigcal",
    version,
    about,
    long_about = None,
    after_help = "Exit codes:\n  0  success (the rig file and its data are valid)\n  1  invalid rig file or data\n  2  usage error, or the rig file cannot be read"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate a rig file and check that its data exists, then print a summary.
    #[command(
        after_help = "Exit codes:\n  0  the rig file and its data are valid\n  1  invalid rig file, or missing/unreadable data\n  2  usage error, or the rig file cannot be read (missing, a directory)"
    )]
    Check(check::CheckArgs),
    /// Print the JSON Schema of the rig file (as committed in schemas/rig.schema.json).
    Schema,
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
        Command::Check(args) => check::run(&args),
        Command::Schema => schema::run(),
    }
}
