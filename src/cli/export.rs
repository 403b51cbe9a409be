//! `rigcal export CALIB --format kalibr|opencv|ros|tf|json [--out PATH]`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use rigcal::report::CalibFile;
use rigcal::report::atomic_write::write_atomically;
use rigcal::report::export::{Format, export};

/// Runs the export; see the command's `--help`.
pub fn run(calib_path: &Path, format: &str, out: Option<&PathBuf>) -> ExitCode {
    let Some(&(_, fmt)) = Format::ALL.iter().find(|(name, _)| *name == format) else {
        let names: Vec<&str> = Format::ALL.iter().map(|(n, _)| *n).collect();
        eprintln!(
            "rigcal: unknown export format `{format}`; expected one of {}",
            names.join(", ")
        );
        return ExitCode::from(2);
    };
    let calib = match CalibFile::read(calib_path) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rigcal: {e}");
            return ExitCode::from(1);
        }
    };
    let files = match export(&calib, fmt) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("rigcal: {}: {e}", calib_path.display());
            return ExitCode::from(1);
        }
    };
    match out {
        None => {
            for (i, f) in files.iter().enumerate() {
                if files.len() > 1 {
                    if i > 0 {
                        println!("---");
                    }
                    println!("# {}", f.name);
                }
                print!("{}", f.contents);
            }
            ExitCode::SUCCESS
        }
        Some(out) => {
            // One file: `out` is that file, unless it is an existing directory. Several files
            // (one per camera): `out` is a directory, created when missing.
            let targets: Vec<(PathBuf, &str)> = if files.len() == 1 && !out.is_dir() {
                vec![(out.clone(), files[0].contents.as_str())]
            } else {
                if let Err(e) = std::fs::create_dir_all(out) {
                    eprintln!("rigcal: cannot create {}: {e}", out.display());
                    return ExitCode::from(2);
                }
                files
                    .iter()
                    .map(|f| (out.join(&f.name), f.contents.as_str()))
                    .collect()
            };
            for (path, contents) in &targets {
                if let Err(e) = write_atomically(path, contents.as_bytes(), &[calib_path]) {
                    eprintln!("rigcal: {e}");
                    return ExitCode::from(2);
                }
                eprintln!("wrote {}", path.display());
            }
            ExitCode::SUCCESS
        }
    }
}
