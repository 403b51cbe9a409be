//! `rigcal report CALIB [--out report.html]`: the HTML report of a calibrated rig file.
//!
//! From a calib file alone the report has every parameter ± σ, the uncertainty bars, the
//! extrinsics and the stored residual statistics; the residual histograms, image coverage and
//! overlays need the per-residual data of a solve and say so.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use rigcal::report::CalibFile;
use rigcal::report::atomic_write::write_atomically;
use rigcal::report::html::{ReportData, render_html};

/// The default output beside `calib`: `car.calib.toml` → `car.report.html`.
fn default_out(calib: &Path) -> PathBuf {
    let name = calib
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = name
        .strip_suffix(".calib.toml")
        .or_else(|| name.strip_suffix(".toml"))
        .unwrap_or(&name);
    calib.with_file_name(format!("{stem}.report.html"))
}

/// Renders the report; see the command's `--help`.
pub fn run(calib_path: &Path, out: Option<&PathBuf>) -> ExitCode {
    let calib = match CalibFile::read(calib_path) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rigcal: {e}");
            return ExitCode::from(1);
        }
    };
    let out = out.cloned().unwrap_or_else(|| default_out(calib_path));
    let html = render_html(&ReportData::from_calib(calib));
    if let Err(e) = write_atomically(&out, html.as_bytes(), &[calib_path]) {
        eprintln!("rigcal: {e}");
        return ExitCode::from(2);
    }
    eprintln!("wrote {}", out.display());
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::default_out;
    use std::path::{Path, PathBuf};

    #[test]
    fn the_default_output_sits_beside_the_calib_file() {
        assert_eq!(
            default_out(Path::new("fleet/car-07.calib.toml")),
            PathBuf::from("fleet/car-07.report.html")
        );
        assert_eq!(
            default_out(Path::new("x.toml")),
            PathBuf::from("x.report.html")
        );
    }
}
