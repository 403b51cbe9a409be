//! `rigcal check RIG.toml [--json]`: load and validate the rig file, check that every data
//! source it names is there, then print a summary (or every problem).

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

fn print_json(doc: &CheckJson<'_>) {
    match serde_json::to_string_pretty(doc) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("rigcal: cannot write JSON: {e}"),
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
                eprintln!("{d}");
            }
            return ExitCode::from(1);
        }
        Err(e) => {
            eprintln!("rigcal: {e}");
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
        print!("{summary}");
        if ok {
            println!("ok: rig file and data are valid");
        } else {
            let n = problems.len();
            for item in &Diagnostics::new(&loaded.path, problems).items {
                eprintln!("{item}");
            }
            eprintln!(
                "error: {n} data source{} of `{}` {} missing or unreadable",
                if n == 1 { "" } else { "s" },
                loaded.path.display(),
                if n == 1 { "is" } else { "are" }
            );
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
