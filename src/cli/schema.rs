//! `rigcal schema`: print the JSON Schema of the rig file (the same bytes as the committed
//! `schemas/rig.schema.json`).

use std::io::Write;
use std::process::ExitCode;

/// Runs `rigcal schema`.
pub fn run() -> ExitCode {
    let mut out = std::io::stdout().lock();
    match out.write_all(rigcal::config::rig_schema_json().as_bytes()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rigcal: cannot write the schema: {e}");
            ExitCode::from(2)
        }
    }
}
