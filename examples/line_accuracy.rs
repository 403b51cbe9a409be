//! The full accuracy and throughput table of line extraction (issue 6).
//!
//! ```text
//! RIGCAL_DATA=../shared/data cargo run --release --example line_accuracy
//! ```
//!
//! With `LINE_ACCURACY_OVERLAYS=DIR` it also writes the overlay PNG of every ECD window.
//!
//! 1. Synthetic EVK4 windows (translating polygons, tests/common generator) at the default
//!    noise and at 3× it, over 10 seeds: recall and precision for edges ≥ 50 px, RMS
//!    perpendicular distance at mid-window, worst angle error, duplicate detections.
//! 2. Simulator recordings (`tests/common/sim_lines.rs`): default and 3× noise.
//! 3. Real ECD rotation slices: end line vs start line moved by K·R·K⁻¹, per slice.
//! 4. Throughput of one dense 50 ms EVK4 window (≈ 580 k events) on one thread.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{Noise, dense_evk4_scene, evk4_scene, generate, score};
use rigcal::events::window::Window;
use rigcal::events::{LineParams, detect_lines};

/// One row: `scene` over 10 seeds at `level` × the default noise.
fn synthetic(label: &str, scene: &[common::MovingPolygon], level: f64, params: &LineParams) {
    let (mut edges, mut matched, mut det, mut correct, mut s2, mut worst_ang, mut n_rms) =
        (0, 0, 0, 0, 0.0, 0f64, 0);
    for seed in 0..10u64 {
        let chunk = generate(
            scene,
            1280,
            720,
            0.05,
            0,
            Noise::default_level().scaled(level),
            100 + seed,
        );
        let w = Window {
            range: 0..chunk.len(),
            t_start_ns: 0,
            t_end_ns: 50_000_000,
        };
        let out = detect_lines(&chunk, &w, 0, params).expect("detect");
        let lines = common::lines_at(&out.lines, 25_000_000);
        let truth: Vec<_> = scene.iter().flat_map(|p| p.edges_at(0.025)).collect();
        let s = score(&lines, &truth, 50.0);
        edges += s.true_edges;
        matched += s.matched_edges;
        det += s.detections;
        correct += s.correct_detections;
        if s.matched_edges > 0 {
            s2 += s.rms_px.powi(2) * s.matched_edges as f64;
            n_rms += s.matched_edges;
        }
        worst_ang = worst_ang.max(s.max_angle_deg);
    }
    println!(
        "{label:>26} | {:>5.0}x | {:>6.1} % | {:>9.1} % | {:>9.4} | {:>9.4} | {:>10}",
        level,
        100.0 * matched as f64 / edges as f64,
        100.0 * correct as f64 / det.max(1) as f64,
        (s2 / n_rms.max(1) as f64).sqrt(),
        worst_ang,
        det - matched.min(det),
    );
}

/// The windows' overlay PNGs (accumulated events, detected lines numbered, as `rigcal detect`
/// draws them but before tracking) as `DIR/<slice>[_<window ms>]_<window>.png`.
fn write_overlays(
    dir: &std::path::Path,
    name: &str,
    win: Option<i64>,
    windows: &[rigcal::events::WindowLines],
) {
    let Some(slice) = common::ecd::load(name) else {
        return;
    };
    let c = &slice.chunk;
    std::fs::create_dir_all(dir).expect("overlay directory");
    let tag = win.map_or(String::new(), |ns| format!("_{}ms", ns / 1_000_000));
    for w in windows {
        let r: Vec<usize> = (0..c.len())
            .filter(|&i| c.t_ns[i] >= w.t_start_ns && c.t_ns[i] <= w.t_end_ns)
            .collect();
        let xs: Vec<u16> = r.iter().map(|&i| c.x[i]).collect();
        let ys: Vec<u16> = r.iter().map(|&i| c.y[i]).collect();
        let acc = rigcal::events::raster::Raster::accumulate(240, 180, &xs, &ys);
        let path = dir.join(format!("{name}{tag}_{:02}.png", w.window));
        rigcal::events::overlay::render_overlay(&acc, w)
            .write_png(&path)
            .expect("overlay PNG");
    }
}

/// CPU time of the calling thread (ns) from `/proc/thread-self/schedstat` (Linux), so the figure
/// is meaningful on a loaded machine; `None` elsewhere.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn main() {
    println!(
        "Synthetic EVK4, 50 ms windows, 10 seeds: 7 edges of 300–400 px (≈ 100 k events), and the \
         dense scene of 48 edges of 100–150 px (≈ 580 k events) with and without thinning"
    );
    println!(
        "{:>26} | noise | recall   | precision   | RMS px    | max angle° | extra lines",
        "scene"
    );
    let params = LineParams::for_sensor(1280, 720);
    let unthinned = LineParams {
        segmentation_max_events: 0,
        ..params.clone()
    };
    for level in [1.0, 3.0] {
        synthetic("7 edges", &evk4_scene(), level, &params);
    }
    for level in [1.0, 3.0] {
        synthetic(
            "dense, thinned (default)",
            &dense_evk4_scene(),
            level,
            &params,
        );
        synthetic("dense, not thinned", &dense_evk4_scene(), level, &unthinned);
    }
    println!();
    println!(
        "Simulator (rigcal::sim): EVK4 + radtan lens, box target, 50 ms windows every 0.1 s \
         over 0.3-1.7 s; undistorted lines vs pinhole-projected box edges at mid-window"
    );
    println!(
        " noise | recall (edges >= 50 px) | precision | RMS px | max angle° | max angle° (detections >= 50 px)"
    );
    let sim = common::sim_lines::setup();
    for level in [1.0, 3.0] {
        let mut total = common::sim_lines::SimScore::default();
        for i in 0..15u64 {
            let t0 = 0.3 + 0.1 * i as f64;
            total.add(&common::sim_lines::score_window(
                &sim,
                level,
                i,
                t0,
                t0 + 0.05,
                50.0,
            ));
        }
        println!(
            " {level:>4}x | {:>3}/{:<3} = {:.3}       | {:>3}/{:<3} = {:.3} | {:.3}  | {:.3}      | {:.3}",
            total.matched_edges,
            total.edges,
            total.recall(),
            total.correct,
            total.detections,
            total.precision(),
            total.rms_px(),
            total.worst_angle_deg,
            total.worst_angle_long_deg
        );
    }
    println!();
    println!("ECD rotation slices (real DAVIS240C): end line vs rotated start line");
    for (name, win) in [
        ("shapes_rotation", Some(25_000_000)),
        ("boxes_rotation", None),
        ("dynamic_rotation", None),
        ("dynamic_rotation", Some(10_000_000)),
        ("poster_rotation", None),
    ] {
        match common::ecd::evaluate(name, win, false) {
            Some((a, windows)) => {
                println!(
                    "{name:>17}: {:3} lines, RMS {:.3} px, worst line {:.3} px, unmoved-start RMS {:.3} px",
                    a.lines, a.rms_px, a.worst_px, a.rms_if_static_px
                );
                if let Some(dir) = std::env::var_os("LINE_ACCURACY_OVERLAYS") {
                    write_overlays(std::path::Path::new(&dir), name, win, &windows);
                }
            }
            None => println!("{name:>17}: skipped (set RIGCAL_DATA)"),
        }
    }
    println!();
    let chunk = generate(
        &dense_evk4_scene(),
        1280,
        720,
        0.05,
        0,
        Noise::default_level(),
        3,
    );
    let params = LineParams::for_sensor(1280, 720);
    let w = Window {
        range: 0..chunk.len(),
        t_start_ns: 0,
        t_end_ns: 50_000_000,
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut best = f64::INFINITY;
    let mut best_cpu = f64::INFINITY;
    let mut n_lines = 0;
    for _ in 0..3 {
        let t = Instant::now();
        let (n, cpu) = one.install(|| {
            let c0 = thread_cpu_ns();
            let n = detect_lines(&chunk, &w, 0, &params)
                .expect("detect")
                .lines
                .len();
            let cpu = c0.zip(thread_cpu_ns()).map(|(a, b)| (b - a) as f64 * 1e-9);
            (n, cpu)
        });
        n_lines = n;
        best = best.min(t.elapsed().as_secs_f64());
        best_cpu = best_cpu.min(cpu.unwrap_or(f64::NAN));
    }
    println!(
        "Dense EVK4 window: {} events -> {n_lines} lines on one thread: wall {:.3} s, thread CPU \
         {:.3} s ({:.2} M events/s of CPU time), best of 3",
        chunk.len(),
        best,
        best_cpu,
        chunk.len() as f64 / best_cpu / 1e6
    );
    let t = Instant::now();
    let _ = detect_lines(&chunk, &w, 0, &params).expect("detect");
    println!(
        "  same window on the whole rayon pool ({} threads): wall {:.3} s",
        rayon::current_num_threads(),
        t.elapsed().as_secs_f64()
    );
}
