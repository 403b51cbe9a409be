//! `rigcal simulate [RIG.toml] --out DIR [--mcap]`: writes a simulated recording and its truth.
//!
//! With a rig file, every sensor with `source = { simulate = … }` is simulated as the rig's
//! `[simulation]` table says (`sim::recording_from_rig`); `--duration-s` and `--seed`
//! override the table's values. Without a rig file the built-in demo rig is simulated
//! (`sim::Recording::demo`: stereo EVK4-sized event cameras and an Ouster OS1-64 in the demo
//! room). Output: EVT3 `.raw` per event camera, a PNG folder per frame camera and a PCD folder
//! per lidar, or with `--mcap` one `recording.mcap` (EventPacket, Image, PointCloud2 topics);
//! plus `truth.toml` and `truth.calib.toml`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use rigcal::config::{self, LoadError, Spanned};
use rigcal::sim::{Recording, RecordingSummary, recording_from_rig};

/// Arguments of `rigcal simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Rig file whose `simulate` sources to simulate (omit for the built-in demo rig).
    pub rig: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Write one MCAP bag (EventPacket evt3 per event camera, Image mono8 per frame camera,
    /// PointCloud2 per lidar) instead of .raw, PNG and PCD files.
    #[arg(long)]
    pub mcap: bool,
    /// Recording length in seconds (default: the rig's `simulation.duration_s`; 10 for the
    /// demo rig).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Random seed (default: the rig's `simulation.seed`; 42 for the demo rig).
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Runs the simulation; see the command's `--help`.
pub fn run(args: &SimulateArgs) -> ExitCode {
    if let Some(d) = args.duration_s
        && !(d.is_finite() && d > 0.0 && d <= 3600.0)
    {
        eprintln!("rigcal: --duration-s must be in (0, 3600] seconds, got {d}");
        return ExitCode::from(2);
    }
    let rec = match &args.rig {
        None => Recording::demo(args.duration_s.unwrap_or(10.0), args.seed.unwrap_or(42)),
        Some(path) => match from_rig_file(path, args.duration_s, args.seed) {
            Ok(r) => r,
            Err(code) => return code,
        },
    };
    let written = if args.mcap {
        rec.write_mcap(&args.out)
    } else {
        rec.write(&args.out)
    };
    match written {
        Ok(s) => {
            print_summary(&s);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("rigcal: {e}");
            ExitCode::from(2)
        }
    }
}

fn from_rig_file(
    path: &Path,
    duration_s: Option<f64>,
    seed: Option<u64>,
) -> Result<Recording, ExitCode> {
    let mut loaded = match config::load(path) {
        Ok(l) => l,
        Err(LoadError::Invalid(d)) => {
            eprintln!("{d}");
            return Err(ExitCode::from(1));
        }
        Err(e) => {
            eprintln!("rigcal: {e}");
            return Err(ExitCode::from(2));
        }
    };
    if let Some(sim) = loaded.rig.simulation.as_mut() {
        if let Some(d) = duration_s {
            sim.duration_s = Spanned::new(sim.duration_s.span(), d);
        }
        if let Some(s) = seed {
            sim.seed = s;
        }
    }
    match recording_from_rig(&loaded.rig) {
        Ok(mut r) => {
            r.rig_file = path.display().to_string();
            Ok(r)
        }
        Err(e) => {
            eprintln!("rigcal: {}: {e}", path.display());
            Err(ExitCode::from(1))
        }
    }
}

fn print_summary(s: &RecordingSummary) {
    for (name, st) in &s.event_cameras {
        println!(
            "{name}: {} events (edges {}, laser spots {}, background {}, hot pixels {}; {} suppressed by the refractory period)",
            st.emitted,
            st.edge_events,
            st.laser_events,
            st.background_events,
            st.hot_pixel_events,
            st.refractory_suppressed
        );
    }
    for (name, sweeps, points) in &s.lidars {
        println!("{name}: {sweeps} revolutions, {points} points");
    }
    for (name, images) in &s.frame_cameras {
        println!("{name}: {images} images");
    }
    let is = |f: &Path, ext: &str| f.extension().is_some_and(|e| e == ext);
    for f in &s.files {
        if !is(f, "pcd") && !is(f, "png") {
            println!("wrote {}", f.display());
        }
    }
    for ext in ["pcd", "png"] {
        let n = s.files.iter().filter(|f| is(f, ext)).count();
        if n > 0 {
            println!("wrote {n} {} files", ext.to_uppercase());
        }
    }
}
