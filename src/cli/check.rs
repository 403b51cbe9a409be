//! `rigcal check RIG.toml [--json]`: load and validate the rig file, check that every data
//! source it names is there, then print a summary (or every problem).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use rigcal::config::{self, Diagnostics, LoadError, RigSummary};
use serde::Serialize;

/// Arguments of `rigcal check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The rig file.
    pub rig: PathBuf,
    /// Print the summary, or the problems, as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The `--json` document.
#[derive(Serialize)]
struct CheckJson<'a> {
    /// Whether the rig file and its data are valid.
    valid: bool,
    /// The rig file as given.
    file: String,
    /// The summary, when the rig file is valid.
    summary: Option<&'a RigSummary>,
    /// Data found, per sensor.
    data: Vec<config::ResolvedData>,
    /// Every problem.
    errors: Vec<config::DiagnosticJson>,
}

/// Writes to stdout, ignoring a closed pipe (`rigcal check … | head` must not panic).
fn out(s: &str) {
    let _ = std::io::stdout().lock().write_all(s.as_bytes());
}

/// Writes to stderr, ignoring a closed pipe.
fn err(s: &str) {
    let _ = std::io::stderr().lock().write_all(s.as_bytes());
}

fn print_json(doc: &CheckJson<'_>) {
    match serde_json::to_string_pretty(doc) {
        Ok(s) => out(&format!("{s}\n")),
        Err(e) => err(&format!("rigcal: cannot write JSON: {e}\n")),
    }
}

/// Runs `rigcal check`: exit 0 valid, 1 invalid rig or data, 2 cannot read the rig file.
pub fn run(args: &CheckArgs) -> ExitCode {
    let file = args.rig.display().to_string();
    let loaded = match config::load(&args.rig) {
        Ok(l) => l,
        Err(LoadError::Invalid(d)) => {
            if args.json {
                print_json(&CheckJson {
                    valid: false,
                    file,
                    summary: None,
                    data: Vec::new(),
                    errors: d.items.iter().map(|d| d.to_json()).collect(),
                });
            } else {
                err(&format!("{d}\n"));
            }
            return ExitCode::from(1);
        }
        Err(e) => {
            err(&format!("rigcal: {e}\n"));
            return ExitCode::from(2);
        }
    };
    let summary = RigSummary::new(&loaded);
    let (data, problems) = config::check_data_files(&loaded);
    let ok = problems.is_empty();
    if args.json {
        print_json(&CheckJson {
            valid: ok,
            file,
            summary: Some(&summary),
            data,
            errors: problems.iter().map(|d| d.to_json()).collect(),
        });
    } else {
        out(&summary.to_string());
        if ok {
            out("ok: rig file and data are valid\n");
        } else {
            let n = problems.len();
            for item in &Diagnostics::new(&loaded.path, problems).items {
                err(&format!("{item}\n"));
            }
            err(&format!(
                "error: {n} data source{} of `{}` {} missing or unreadable\n",
                if n == 1 { "" } else { "s" },
                loaded.path.display(),
                if n == 1 { "is" } else { "are" }
            ));
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
