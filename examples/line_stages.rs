//! Where the time of line extraction goes: each stage of one dense 50 ms EVK4 window
//! (≈ 500 k events, tests/common generator) timed on one thread, then the whole
//! `detect_lines`. The stages are the library's own functions called in the order
//! `detect_lines` calls them (see `rigcal::events` module docs).
//!
//! ```text
//! cargo run --release --example line_stages
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use rigcal::events::cloud::SpacetimeCloud;
use rigcal::events::hot_pixels::PixelCounts;
use rigcal::events::normals::local_planes;
use rigcal::events::segmentation::segment_planes;
use rigcal::events::time_scale::median_normal_speed;
use rigcal::events::window::Window;
use rigcal::events::{LineParams, detect_lines};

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
        let mut t = Instant::now();
        let mut lap = |name: &str| {
            let dt = t.elapsed().as_secs_f64();
            println!("{name:<28} {:>8.1} ms", dt * 1e3);
            t = Instant::now();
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
            let t = Instant::now();
            lines = detect_lines(&chunk, &w, 0, &params)
                .expect("detect")
                .lines
                .len();
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!(
            "detect_lines (best of 3)      {:>8.1} ms, {lines} lines, {:.2} M events/s",
            best * 1e3,
            n as f64 / best * 1e-6
        );
    });
}
