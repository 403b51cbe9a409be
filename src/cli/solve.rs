//! `rigcal solve RIG.toml [--out CALIB] [--report HTML] [--json] [-q] [-v]`: calibrate the rig
//! and write the calibrated rig file (and the exports and HTML report `[output]` or the flags
//! ask for) atomically beside it — only when everything was calibrated, or with
//! `--allow-incomplete`.
//!
//! Progress: indicatif bars per stage when stderr is a terminal; otherwise one line per stage
//! (so CI logs and pipes stay readable). `-q` prints only errors, `-v` adds detail messages.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rigcal::config::ExportFormat;
use rigcal::pipeline::{Calibration, PipelineOptions, Progress, calibrate};
use rigcal::report::atomic_write::write_atomically;
use rigcal::report::export::{Format, export};
use rigcal::report::html::render_html;

use super::plan::load_rig;

/// Arguments of `rigcal solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// The rig file.
    pub rig: PathBuf,
    /// Where to write the calibrated rig file (default: `[output] calib`, else
    /// `<rig stem>.calib.toml` beside the rig file).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON on stdout instead of the text summary.
    #[arg(long)]
    pub json: bool,
    /// Only errors.
    #[arg(long, short, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More detail.
    #[arg(long, short)]
    pub verbose: bool,
    /// Views per `lines` capture at most, ≥ 1 (default: the rig's `[solve] max_views`, else 60).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub max_views: Option<usize>,
    /// Write the calib file even when some sensor could not be calibrated.
    #[arg(long)]
    pub allow_incomplete: bool,
    /// Also write the HTML report (residual histograms, image coverage, uncertainty bars,
    /// reprojection overlays) to this file (default: `[output] report`, else none).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Stage progress on stderr.
struct StageProgress {
    quiet: bool,
    verbose: bool,
    tty: bool,
    state: Mutex<Option<(ProgressBar, Instant)>>,
}

impl StageProgress {
    fn line(&self, s: &str) {
        if self.quiet {
            return;
        }
        let guard = self.state.lock().unwrap_or_else(|p| p.into_inner());
        match guard.as_ref() {
            Some((bar, _)) if self.tty => bar.println(s),
            _ => {
                let _ = writeln!(std::io::stderr(), "{s}");
            }
        }
    }
}

impl Progress for StageProgress {
    fn stage(&self, name: &str, total: Option<u64>) {
        let mut guard = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((bar, _)) = guard.take() {
            bar.finish_and_clear();
        }
        let bar = match total {
            Some(n) => ProgressBar::new(n).with_style(
                ProgressStyle::with_template(
                    "{msg:>18} [{bar:30}] {pos}/{len} {per_sec} ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            ),
            None => ProgressBar::new_spinner(),
        };
        bar.set_draw_target(if self.tty && !self.quiet {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        });
        bar.set_message(name.to_string());
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        *guard = Some((bar, Instant::now()));
    }

    fn advance(&self, n: u64) {
        if let Some((bar, _)) = self
            .state
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
        {
            bar.inc(n);
        }
    }

    fn finish(&self, summary: &str) {
        let taken = self.state.lock().unwrap_or_else(|p| p.into_inner()).take();
        let secs = taken
            .as_ref()
            .map_or(0.0, |(_, t)| t.elapsed().as_secs_f64());
        if let Some((bar, _)) = taken {
            bar.finish_and_clear();
        }
        self.line(&format!("{summary} ({secs:.1} s)"));
    }

    fn message(&self, text: &str) {
        if self.verbose {
            self.line(text);
        }
    }
}

fn export_format(f: ExportFormat) -> Format {
    match f {
        ExportFormat::Kalibr => Format::Kalibr,
        ExportFormat::Opencv => Format::OpenCv,
        ExportFormat::RosCameraInfo => Format::Ros,
        ExportFormat::Ros2StaticTf => Format::Tf,
    }
}

fn write_outputs(
    result: &Calibration,
    rig_path: &Path,
    out: &Path,
    exports: &[ExportFormat],
    report: Option<&Path>,
) -> Result<Vec<PathBuf>, String> {
    let text = result.calib.to_toml_string().map_err(|e| e.to_string())?;
    write_atomically(out, text.as_bytes(), &[rig_path]).map_err(|e| e.to_string())?;
    let mut written = vec![out.to_path_buf()];
    if let Some(path) = report {
        let html = render_html(&result.report_data());
        write_atomically(path, html.as_bytes(), &[rig_path, out])
            .map_err(|e| format!("report: {e}"))?;
        written.push(path.to_path_buf());
    }
    let dir = out.parent().unwrap_or(Path::new("."));
    let stem = out
        .file_name()
        .map(|f| {
            f.to_string_lossy()
                .trim_end_matches(".toml")
                .trim_end_matches(".calib")
                .to_string()
        })
        .unwrap_or_else(|| "rig".into());
    for f in exports {
        let files = export(&result.calib, export_format(*f))
            .map_err(|e| format!("export {}: {e}", f.key()))?;
        for file in files {
            let path = dir.join(format!("{stem}.{}", file.name));
            write_atomically(&path, file.contents.as_bytes(), &[rig_path, out])
                .map_err(|e| e.to_string())?;
            written.push(path);
        }
    }
    Ok(written)
}

/// Runs `rigcal solve`: exit 0 calibrated and written, 1 something could not be calibrated
/// (nothing written unless `--allow-incomplete`) or invalid input, 2 unreadable rig file or
/// an output that cannot be written.
pub fn run(args: &SolveArgs) -> ExitCode {
    let started = Instant::now();
    let loaded = match load_rig(&args.rig) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let progress = StageProgress {
        quiet: args.quiet,
        verbose: args.verbose,
        tty: std::io::stderr().is_terminal(),
        state: Mutex::new(None),
    };
    let options = PipelineOptions {
        max_views: args.max_views,
        ..PipelineOptions::default()
    };
    let result = match calibrate(&loaded, &options, &progress) {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "rigcal: {}: {e}", args.rig.display());
            return ExitCode::from(1);
        }
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| match &loaded.rig.output.calib {
            Some(c) => loaded.resolve(c.as_str()),
            None => {
                let stem = args
                    .rig
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_else(|| "rig".into());
                loaded.base_dir.join(format!("{stem}.calib.toml"))
            }
        });
    if args.json {
        match rigcal::report::export::json(&result.calib) {
            Ok(s) => {
                let _ = writeln!(std::io::stdout(), "{s}");
            }
            Err(e) => {
                let _ = writeln!(std::io::stderr(), "rigcal: {e}");
            }
        }
    } else if !args.quiet {
        let _ = write!(std::io::stdout(), "{}", result.report);
    }
    if !result.incomplete.is_empty() && !args.allow_incomplete {
        let _ = writeln!(
            std::io::stderr(),
            "rigcal: {} item(s) could not be estimated; nothing written (pass --allow-incomplete \
             to write the rest):",
            result.incomplete.len()
        );
        for i in &result.incomplete {
            let _ = writeln!(std::io::stderr(), "  - {i}");
        }
        return ExitCode::from(1);
    }
    let exports: Vec<ExportFormat> = loaded.rig.output.exports.iter().map(|e| **e).collect();
    let report = args.report.clone().or_else(|| {
        loaded
            .rig
            .output
            .report
            .as_ref()
            .map(|r| loaded.resolve(r.as_str()))
    });
    match write_outputs(&result, &loaded.path, &out, &exports, report.as_deref()) {
        Ok(files) => {
            if !args.quiet {
                for f in files {
                    let _ = writeln!(std::io::stderr(), "wrote {}", f.display());
                }
                let _ = writeln!(
                    std::io::stderr(),
                    "solved in {:.1} s",
                    started.elapsed().as_secs_f64()
                );
            }
            if result.incomplete.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "rigcal: {e}");
            ExitCode::from(2)
        }
    }
}
