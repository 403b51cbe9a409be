//! Where the time of line extraction goes: each stage of one dense 50 ms EVK4 window
//! (≈ 500 k events, tests/common generator) timed on one thread (thread CPU time), then the whole
//! `detect_lines`. The stages are the library's own functions called in the order
//! `detect_lines` calls them (see `rigcal::events` module docs).
//!
//! ```text
//! cargo run --release --example line_stages
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use rigcal::events::cloud::SpacetimeCloud;
use rigcal::events::grid_knn::GridKnn;
use rigcal::events::hot_pixels::PixelCounts;
use rigcal::events::normals::local_planes;
use rigcal::events::segmentation::segment_planes;
use rigcal::events::time_scale::median_normal_speed;
use rigcal::events::window::Window;
use rigcal::events::{LineParams, detect_lines};

/// CPU time of the calling thread (ns), from `/proc/thread-self/schedstat`; 0 when unavailable.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

fn main() {
    let chunk = common::generate(
        &common::dense_evk4_scene(),
        1280,
        720,
        0.05,
        0,
        common::Noise::default_level(),
        3,
    );
    let params = LineParams::for_sensor(1280, 720);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    pool.install(|| {
        let n = chunk.len();
        let (xs, ys, ts) = (&chunk.x, &chunk.y, &chunk.t_ns);
        // Thread CPU time (not wall time): robust to other load on the machine.
        let mut t = thread_cpu_ns();
        let mut lap = |name: &str| {
            let now = thread_cpu_ns();
            println!("{name:<28} {:>8.1} ms CPU", (now - t) as f64 * 1e-6);
            t = now;
        };
        let counts = PixelCounts::new(1280, 720, xs, ys);
        let hot = counts.hot_threshold(params.hot_pixel_factor, params.hot_pixel_min_events);
        let keep: Vec<usize> = (0..n)
            .filter(|&i| counts.count(xs[i], ys[i]) <= hot)
            .collect();
        lap("hot pixels");
        let v =
            median_normal_speed(1280, 720, xs, ys, ts, &keep, 12_500_000).expect("a moving scene");
        let cz = v * params.auto_time_scale_factor;
        lap("time scale");
        let cloud = SpacetimeCloud::new(xs, ys, ts, keep.iter().copied(), 25_000_000, cz);
        lap("cloud");
        let grid = GridKnn::new(&cloud.points).expect("finite cloud");
        let offsets = grid.offsets(params.neighbour_radius_px);
        lap("grid");
        let r2 = (params.neighbour_radius_px * params.neighbour_radius_px) as f32;
        let mut found = Vec::new();
        let mut total = 0usize;
        for i in 0..cloud.points.len() {
            grid.nearest(
                &cloud.points,
                i,
                params.k_neighbours,
                r2,
                &offsets,
                &mut found,
            );
            total += found.len();
        }
        lap("k-NN queries alone");
        println!("{:.1} neighbours per event", total as f64 / n as f64);
        let lp = local_planes(
            &cloud.points,
            params.k_neighbours,
            params.neighbour_radius_px,
            params.denoise.as_ref(),
        )
        .expect("enough points");
        lap("k-NN + normals");
        let regions = segment_planes(&cloud.points, &lp, &params, params.min_support);
        lap("region growing + merging");
        println!("{} events, {} regions", n, regions.len());
        let w = Window {
            range: 0..n,
            t_start_ns: 0,
            t_end_ns: 50_000_000,
        };
        let mut best = f64::INFINITY;
        let mut lines = 0;
        for _ in 0..3 {
            let t = thread_cpu_ns();
            lines = detect_lines(&chunk, &w, 0, &params)
                .expect("detect")
                .lines
                .len();
            best = best.min((thread_cpu_ns() - t) as f64 * 1e-9);
        }
        println!(
            "detect_lines (best of 3)     {:>8.1} ms CPU, {lines} lines, {:.2} M events/s",
            best * 1e3,
            n as f64 / best * 1e-6
        );
    });
}
