//! Command-line interface: clap definitions, dispatch, error rendering and exit codes.
//!
//! Exit codes: 0 success, 1 invalid rig or data, 2 usage or I/O error.
//!
//! Standard output may be a pipe that closes early (`rigcal inspect x.raw | head -1`): the
//! `print!`/`println!` of every command go through the macros below, which drop what cannot
//! be written instead of panicking as the standard ones do, so the command still finishes its
//! work (e.g. writes its output files) and returns its own exit code.

/// `print!` that ignores a failed write to standard output (a closed pipe).
macro_rules! print {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

/// `println!` that ignores a failed write to standard output (a closed pipe).
macro_rules! println {
    () => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout());
    }};
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

mod detect;
mod diff;
mod export;
mod inspect;
mod plan;
mod report;
mod simulate;
mod solve;

use std::path::PathBuf;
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
    /// Calibrate the rig: every camera's intrinsics and every sensor's extrinsic, written as
    /// a calibrated rig file (`<stem>.calib.toml`) with σ, plus the exports `[output]` lists.
    ///
    /// Exit codes: 0 calibrated and written, 1 invalid rig or data, or something could not be
    /// calibrated (listed; nothing written unless --allow-incomplete), 2 the rig file cannot
    /// be read or an output cannot be written.
    Solve(solve::SolveArgs),
    /// Show what `solve` would estimate: variables, factors per capture and sensor, and the
    /// initialisation steps, without decoding any data.
    ///
    /// Exit codes: 0 everything can be estimated, 1 invalid rig file or something cannot be
    /// estimated (listed with the reason), 2 the rig file cannot be read.
    Plan(plan::PlanArgs),
    /// Print the JSON Schema of the rig file (as committed in schemas/rig.schema.json).
    Schema,
    /// Show what is in recordings: topics, types, counts, time span, resolution, point fields.
    Inspect(inspect::InspectArgs),
    /// Detect the lines of an event camera per window: JSON and an overlay PNG per window.
    ///
    /// Reads the sensor's source over the capture's span, cuts it into `line_detection`
    /// windows (`window_ms`), detects and tracks lines, and writes `window_NNNN.json` and
    /// `window_NNNN.png` into --out. Exit codes: 0 written, 1 invalid rig file or unusable
    /// data (unknown sensor or capture, empty span, corrupt events), 2 usage or I/O error.
    Detect(detect::DetectArgs),
    /// Export a calibration for Kalibr, OpenCV or ROS.
    ///
    /// Formats: `kalibr` (camchain.yaml), `opencv` (FileStorage YAML with stereo R, T),
    /// `ros` (one camera_info YAML per camera; --out is a directory), `tf` (ROS 2 launch XML of
    /// static transforms T_reference_sensor), `json`. Without --out the export goes to
    /// standard output. Exit codes: 0 written, 1 invalid calib file or a value the format
    /// cannot hold (e.g. k3 for Kalibr), 2 usage or I/O error.
    Export {
        /// The calibrated rig file (`<stem>.calib.toml`).
        calib: PathBuf,
        /// kalibr, opencv, ros, tf or json.
        #[arg(long, short)]
        format: String,
        /// Output file (or directory, for `ros`).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// Compare two calibrations: rotation, translation and intrinsics deltas, also in sigma.
    ///
    /// Exit codes: 0 compared (and within --fail-above-sigma), 1 a difference above
    /// --fail-above-sigma or an invalid calib file, 2 usage or I/O error. As a git diff
    /// driver: `git config diff.rigcal.command 'rigcal diff --git'` and
    /// `*.calib.toml diff=rigcal` in .gitattributes.
    Diff {
        /// A and B (or, with --git, the 7 arguments git passes).
        #[arg(required = true, num_args = 2..=7)]
        files: Vec<PathBuf>,
        /// Exit 1 when any difference exceeds N combined sigma.
        #[arg(long, value_name = "N")]
        fail_above_sigma: Option<f64>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Git external-diff mode (always exits 0).
        #[arg(long)]
        git: bool,
    },
    /// Write a simulated recording (EVT3 .raw per event camera, PCD per lidar revolution, or
    /// one MCAP with --mcap) with its truth (truth.toml and truth.calib.toml).
    ///
    /// RIG is a rig file whose sensors have `source = { simulate = … }` and a `[simulation]`
    /// table; without it the built-in demo rig is simulated (stereo 1280x720 event cameras
    /// and an Ouster OS1-64 sweeping in front of a box target). Exit codes: 0 written, 1
    /// invalid rig file or one that cannot be simulated, 2 usage or I/O error.
    Simulate(simulate::SimulateArgs),
    /// Render a calibration as one self-contained HTML file with SVG plots.
    ///
    /// Every parameter ± sigma, uncertainty bars, the extrinsics, warnings, provenance and the
    /// stored residual statistics (inline CSS and SVG, no JavaScript, nothing fetched).
    /// Residual histograms, image coverage and reprojection overlays need the solve's
    /// per-residual data (`rigcal solve --report`). Exit codes: 0 written, 1 invalid or
    /// unreadable calib file, 2 usage error or the report cannot be written (including --out
    /// naming the calib file itself).
    Report {
        /// The calibrated rig file (`<stem>.calib.toml`).
        calib: PathBuf,
        /// Output HTML file [default: `<stem>.report.html` beside CALIB].
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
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
        Command::Plan(args) => plan::run(&args),
        Command::Solve(args) => solve::run(&args),
        Command::Schema => schema::run(),
        Command::Detect(a) => detect::run(&a),
        Command::Inspect(a) => ExitCode::from(inspect::run(&a)),
        Command::Export { calib, format, out } => export::run(&calib, &format, out.as_ref()),
        Command::Diff {
            files,
            fail_above_sigma,
            json,
            git,
        } => diff::run(&files, fail_above_sigma, json, git),
        Command::Simulate(args) => simulate::run(&args),
        Command::Report { calib, out } => report::run(&calib, out.as_ref()),
    }
}
