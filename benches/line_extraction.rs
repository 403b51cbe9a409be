//! Throughput of line extraction: one 50 ms EVK4 window of ≈ 500 000 events (synthetic, see
//! tests/common), on one thread and on the whole rayon pool, and 8 such windows in parallel.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rigcal::events::window::Window;
use rigcal::events::{LineParams, Windowing, detect_lines, detect_lines_in_windows};

fn bench(c: &mut Criterion) {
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
    let w = Window {
        range: 0..chunk.len(),
        t_start_ns: 0,
        t_end_ns: 50_000_000,
    };
    let lines = detect_lines(&chunk, &w, 0, &params).unwrap().lines.len();
    eprintln!("window: {} events, {lines} lines", chunk.len());
    let mut g = c.benchmark_group("line_extraction");
    g.sample_size(10);
    g.throughput(Throughput::Elements(chunk.len() as u64));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    g.bench_function("evk4_50ms_window_1_thread", |b| {
        b.iter(|| one.install(|| detect_lines(&chunk, &w, 0, &params).unwrap()))
    });
    g.bench_function("evk4_50ms_window_all_threads", |b| {
        b.iter(|| detect_lines(&chunk, &w, 0, &params).unwrap())
    });
    // 8 consecutive windows of the same scene, run in parallel.
    let mut long = rigcal::sources::EventChunk::default();
    for k in 0..8i64 {
        for i in 0..chunk.len() {
            long.push(
                chunk.x[i],
                chunk.y[i],
                chunk.t_ns[i] + k * 50_000_000,
                chunk.polarity[i],
            );
        }
    }
    g.throughput(Throughput::Elements(long.len() as u64));
    g.bench_function("evk4_8_windows_parallel", |b| {
        b.iter(|| {
            detect_lines_in_windows(&long, Windowing::Duration { ns: 50_000_000 }, &params).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
