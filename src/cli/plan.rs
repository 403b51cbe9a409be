//! `rigcal plan RIG.toml [--json]`: what `rigcal solve` would estimate, from which captures,
//! and in which order — without decoding any data.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use rigcal::config::{self, LoadError};
use rigcal::plan::Plan;

/// Arguments of `rigcal plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The rig file.
    pub rig: PathBuf,
    /// Print the plan as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Loads a rig file, printing its problems; `Err` carries the exit code (1 invalid, 2 unreadable).
pub fn load_rig(path: &std::path::Path) -> Result<config::LoadedRig, ExitCode> {
    match config::load(path) {
        Ok(l) => Ok(l),
        Err(LoadError::Invalid(d)) => {
            let _ = writeln!(std::io::stderr(), "{d}");
            Err(ExitCode::from(1))
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "rigcal: {e}");
            Err(ExitCode::from(2))
        }
    }
}

/// Runs `rigcal plan`: exit 0 when everything can be estimated, 1 when the rig is invalid or
/// something cannot be estimated (listed), 2 when the rig file cannot be read.
pub fn run(args: &PlanArgs) -> ExitCode {
    let loaded = match load_rig(&args.rig) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let plan = match Plan::load(&loaded) {
        Ok(p) => p,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "rigcal: {e}");
            return ExitCode::from(1);
        }
    };
    let text = if args.json {
        match serde_json::to_string_pretty(&plan) {
            Ok(s) => s + "\n",
            Err(e) => {
                let _ = writeln!(std::io::stderr(), "rigcal: cannot write JSON: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        plan.to_text()
    };
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
    if plan.problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
