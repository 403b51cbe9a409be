//! EVT 3.0 decode throughput measured in CPU time, for machines shared with other work.
//!
//! `cargo bench --bench evt3_decode` measures wall time, which on a loaded machine counts the
//! time other processes hold the core. This example decodes the same synthetic stream (10 M
//! events of a moving edge, rigcal's encoder) and divides by the time the decoding thread
//! actually ran, read from `/proc/thread-self/schedstat` (Linux, nanoseconds).
//!
//! Run: `CARGO_TARGET_DIR=/work/wt/release-target cargo run --release --example
//! evt3_throughput [block_KiB] [repetitions]` (defaults 64 and 20).

use rigcal::sources::evt3::Evt3Decoder;
use rigcal::sources::evt3_writer::encode_evt3;
use rigcal::sources::synthetic_events::moving_edge;
use rigcal::sources::{EventChunk, Resolution};

/// CPU time of the calling thread in ns.
fn thread_cpu_ns() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").expect("Linux schedstat");
    s.split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .expect("schedstat starts with the run time in ns")
}

fn main() {
    let mut args = std::env::args().skip(1);
    let block_kib: usize = args
        .next()
        .map_or(64, |a| a.parse().expect("block size in KiB"));
    let reps: usize = args.next().map_or(20, |a| a.parse().expect("repetitions"));
    let r = Resolution {
        width: 1280,
        height: 720,
    };
    let events = moving_edge(r, 10_000_000, 1);
    let bytes = encode_evt3(&events, r).expect("synthetic events are valid");
    let n = events.len();
    drop(events);
    println!(
        "stream: {n} events, {} bytes, {:.2} events per word; blocks of {block_kib} KiB",
        bytes.len(),
        n as f64 / (bytes.len() / 2) as f64
    );
    let mut out = EventChunk::with_capacity(1 << 20);
    let mut best_cpu = f64::INFINITY;
    let (mut sum_cpu, mut sum_wall) = (0.0, 0.0);
    for _ in 0..reps {
        let (c0, w0) = (thread_cpu_ns(), std::time::Instant::now());
        let mut d = Evt3Decoder::new(r.width, r.height);
        let mut total = 0usize;
        for block in bytes.chunks(block_kib << 10) {
            out.clear();
            d.decode(block, &mut out).expect("valid stream");
            total += out.len();
        }
        let cpu = (thread_cpu_ns() - c0) as f64 * 1e-9;
        let wall = w0.elapsed().as_secs_f64();
        assert_eq!(total, n);
        best_cpu = best_cpu.min(cpu);
        sum_cpu += cpu;
        sum_wall += wall;
    }
    let m = n as f64 * 1e-6;
    println!(
        "decode: {:.0} Mev/s per CPU-second (mean), {:.0} Mev/s (best run), {:.0} Mev/s wall (mean)",
        m * reps as f64 / sum_cpu,
        m / best_cpu,
        m * reps as f64 / sum_wall
    );
}
