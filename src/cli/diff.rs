//! `rigcal diff A.calib.toml B.calib.toml [--fail-above-sigma N] [--json]`, and the git
//! external-diff form `rigcal diff --git PATH OLD OLD_HEX OLD_MODE NEW NEW_HEX NEW_MODE`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use rigcal::report::CalibFile;
use rigcal::report::diff::diff;

/// Runs the comparison; see the command's `--help`.
pub fn run(files: &[PathBuf], fail_above_sigma: Option<f64>, json: bool, git: bool) -> ExitCode {
    let (a, b) = match (git, files) {
        (false, [a, b]) => (a.as_path(), b.as_path()),
        (true, [path, old, _, _, new, _, _]) => {
            println!("rigcal diff {}", path.display());
            let null = |p: &Path| p == Path::new("/dev/null");
            if null(old) || null(new) {
                println!(
                    "{}",
                    if null(old) {
                        "new file"
                    } else {
                        "deleted file"
                    }
                );
                return ExitCode::SUCCESS;
            }
            (old.as_path(), new.as_path())
        }
        (false, _) => {
            eprintln!(
                "rigcal: diff takes two calib files (A and B), got {}",
                files.len()
            );
            return ExitCode::from(2);
        }
        (true, _) => {
            eprintln!(
                "rigcal: diff --git takes the 7 arguments git passes to an external diff, got {}",
                files.len()
            );
            return ExitCode::from(2);
        }
    };
    let read = |p: &Path| CalibFile::read(p).map_err(|e| eprintln!("rigcal: {e}"));
    let (Ok(ca), Ok(cb)) = (read(a), read(b)) else {
        return ExitCode::from(1);
    };
    let report = match diff(&ca, &cb) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("rigcal: {e}");
            return ExitCode::from(1);
        }
    };
    if json {
        match serde_json::to_string_pretty(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("rigcal: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        print!("{}", report.to_text());
    }
    if git {
        // git treats a non-zero exit of an external diff as a failure of the diff itself.
        return ExitCode::SUCCESS;
    }
    match (fail_above_sigma, report.max_sigmas()) {
        (Some(limit), Some(max)) if max > limit => {
            eprintln!("rigcal: difference of {max:.2} sigma exceeds --fail-above-sigma {limit}");
            ExitCode::from(1)
        }
        _ => ExitCode::SUCCESS,
    }
}
