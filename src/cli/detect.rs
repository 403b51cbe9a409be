//! `rigcal detect RIG.toml [--sensor NAME] [--capture NAME] [--out DIR] [--max-windows N]`:
//! the lines the calibrator will use, per window as JSON and an overlay PNG (see
//! `rigcal::events::detect_run`), one printed line per window and a summary.
//!
//! Exit codes: 0 written, 1 invalid rig file or unusable data (unknown sensor or capture, an
//! empty span, corrupt events), 2 usage or I/O error.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use rigcal::config::{self, LoadError};
use rigcal::events::WindowOutcome;
use rigcal::events::detect_run::{DetectError, DetectRequest, run_detect};

/// Arguments of `rigcal detect`.
#[derive(Debug, clap::Args)]
pub struct DetectArgs {
    /// The rig file.
    pub rig: PathBuf,
    /// The event camera (default: the first `[[event_camera]]`).
    #[arg(long)]
    pub sensor: Option<String>,
    /// The capture (default: the first with `use = ["lines"]` that includes the sensor; without
    /// captures, the whole recording).
    #[arg(long)]
    pub capture: Option<String>,
    /// Output folder (default: `<rig stem>.detect/` beside the rig file).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Stop after N windows.
    #[arg(long, value_name = "N")]
    pub max_windows: Option<usize>,
}

fn out(s: &str) {
    let _ = std::io::stdout().lock().write_all(s.as_bytes());
}

fn err(s: &str) {
    let _ = std::io::stderr().lock().write_all(s.as_bytes());
}

/// Runs `rigcal detect`.
pub fn run(args: &DetectArgs) -> ExitCode {
    let loaded = match config::load(&args.rig) {
        Ok(l) => l,
        Err(LoadError::Invalid(d)) => {
            err(&format!("{d}\n"));
            return ExitCode::from(1);
        }
        Err(e) => {
            err(&format!("rigcal: {e}\n"));
            return ExitCode::from(2);
        }
    };
    let req = DetectRequest {
        sensor: args.sensor.clone(),
        capture: args.capture.clone(),
        out: args.out.clone(),
        max_windows: args.max_windows,
    };
    let result = run_detect(&loaded, &req, |w| {
        out(&format!(
            "window {:4}  t {:>12.6} s  {:>8} events  {:>3} lines  {}\n",
            w.window,
            w.t_start_ns as f64 * 1e-9,
            w.events,
            w.lines,
            w.outcome.name()
        ));
    });
    match result {
        Ok(s) => {
            out(&format!(
                "{}: {} windows of `{}`{}, {:.1} lines per window, {} events at {:.2} M events/s; written to {}\n",
                loaded.path.display(),
                s.windows.len(),
                s.sensor,
                s.capture
                    .as_ref()
                    .map(|c| format!(" (capture `{c}`)"))
                    .unwrap_or_default(),
                s.mean_lines(),
                s.events,
                s.events_per_second() * 1e-6,
                s.out_dir.display()
            ));
            let short = s
                .windows
                .iter()
                .filter(|w| matches!(w.outcome, WindowOutcome::ShortLived { .. }))
                .count();
            if short > 0 {
                out(&format!(
                    "note: in {short} window(s) every line was seen in that window only and tracking \
                     dropped it as spurious (a line must show in 2 consecutive windows); for a \
                     recording this short, use shorter windows (`line_detection.window_ms`)\n"
                ));
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            err(&format!("rigcal detect: {e}\n"));
            let io = matches!(&e, DetectError::Write(_))
                || matches!(
                    &e,
                    DetectError::Source(rigcal::sources::SourceError::Io { .. })
                );
            ExitCode::from(if io { 2 } else { 1 })
        }
    }
}
