//! Times the simulation of the demo-sized recording ([`Recording::demo`]): 10 s, a stereo
//! pair of EVK4-sized event cameras (1280 × 720, pinhole-radtan, 12 cm baseline) and an Ouster
//! OS1-64 (1024 columns, 10 Hz) on a rig sweeping in front of a box target in the furnished
//! demo room (1 s static, 8 s sweep, 1 s static), with default sensor noise and laser-spot
//! events.
//!
//! Run: `cargo run --release --example simulate_demo [-- SECONDS [OUT_DIR]]`.
//! Without `OUT_DIR` events and points are counted, not stored; with it the recording is
//! written (EVT3 `.raw` per camera, PCD per revolution, `truth.toml`).
//! It prints wall-clock time and the process's CPU time (user + system, from
//! `/proc/self/stat`): on a shared machine the CPU time is the stable figure, and
//! wall ≈ CPU / cores on an idle one.

use std::path::PathBuf;
use std::time::Instant;

use rigcal::sim::Recording;
use rigcal::sources::EventChunk;

/// User + system CPU seconds of this process (Linux), if available.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ is 100 on Linux
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let duration: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let out: Option<PathBuf> = args.next().map(PathBuf::from);
    let rec = Recording::demo(duration, 42);
    println!(
        "demo: {duration} s, {} event cameras {:?}, lidar {} at {} Hz, {} rayon threads",
        rec.event_cameras.len(),
        rec.event_cameras[0].camera.resolution,
        rec.lidars[0].config.preset.name,
        rec.lidars[0].config.preset.rate_hz,
        rayon::current_num_threads()
    );
    let cpu0 = cpu_seconds();
    let t0 = Instant::now();
    match out {
        Some(dir) => {
            let s = rec.write(&dir)?;
            for (name, st) in &s.event_cameras {
                println!("{name}: {} events ({st:?})", st.emitted);
            }
            for (name, sweeps, points) in &s.lidars {
                println!("{name}: {sweeps} revolutions, {points} points");
            }
            println!("wrote {} files under {}", s.files.len(), dir.display());
        }
        None => {
            let mut points = 0u64;
            let stats = rec.simulate(
                |_, sweep| {
                    points += sweep.points.len() as u64;
                    Ok::<(), ()>(())
                },
                |_| Box::new(|_: &EventChunk| Ok(())),
            );
            let stats = stats.map_err(|_| "counting cannot fail")?;
            for (c, st) in rec.event_cameras.iter().zip(&stats) {
                println!(
                    "{}: {} events (edges {}, laser {}, background {}, hot {}, refractory-suppressed {}), {} crossings, {} macro steps",
                    c.name,
                    st.emitted,
                    st.edge_events,
                    st.laser_events,
                    st.background_events,
                    st.hot_pixel_events,
                    st.refractory_suppressed,
                    st.crossings,
                    st.macro_steps
                );
            }
            println!("lidar: {points} points");
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    match (cpu0, cpu_seconds()) {
        (Some(a), Some(b)) => println!("simulated in {wall:.2} s wall, {:.2} s CPU", b - a),
        _ => println!("simulated in {wall:.2} s wall"),
    }
    Ok(())
}
