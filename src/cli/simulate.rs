//! `rigcal simulate [RIG.toml] --out DIR`: writes a simulated recording and its truth.
//!
//! Without a rig file the built-in demo rig is simulated (`sim::Recording::demo`: stereo
//! EVK4-sized event cameras and an Ouster OS1-64 in the demo room). Simulating the sensors a
//! rig file declares needs the config room's `simulate` source and is not available yet.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use rigcal::sim::Recording;

/// Runs the simulation; see the command's `--help`.
pub fn run(rig: Option<&PathBuf>, out: &Path, duration_s: f64, seed: u64) -> ExitCode {
    if let Some(rig) = rig {
        eprintln!(
            "rigcal: simulating the rig file {} is not supported yet; run `rigcal simulate --out DIR` for the built-in demo rig",
            rig.display()
        );
        return ExitCode::from(2);
    }
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
        eprintln!("rigcal: --duration-s must be in (0, 3600] seconds, got {duration_s}");
        return ExitCode::from(2);
    }
    let rec = Recording::demo(duration_s, seed);
    match rec.write(out) {
        Ok(s) => {
            for (name, st) in &s.event_cameras {
                println!("{name}: {} events", st.emitted);
            }
            for (name, sweeps, points) in &s.lidars {
                println!("{name}: {sweeps} revolutions, {points} points");
            }
            for f in &s.files {
                if f.extension().is_some_and(|e| e != "pcd") {
                    println!("wrote {}", f.display());
                }
            }
            let pcds = s
                .files
                .iter()
                .filter(|f| f.extension().is_some_and(|e| e == "pcd"))
                .count();
            println!("wrote {pcds} PCD files");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("rigcal: {e}");
            ExitCode::from(2)
        }
    }
}
