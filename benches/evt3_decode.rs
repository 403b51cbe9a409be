//! EVT 3.0 decode throughput on one core, in events per second.
//!
//! The stream is 10 M events of a synthetic moving edge (runs of 1–24 neighbouring pixels per
//! row and µs, ≈ 3 events per word), encoded by rigcal's own EVT 3.0 encoder. Two cases:
//! - `blocks_64KiB`: the buffer decoded in 64 KiB blocks into one reused chunk, cleared per
//!   block — what `RawFileReader` does while streaming a file (I/O excluded);
//! - `whole_buffer`: all 10 M events decoded into one chunk (130 MB of output, so it
//!   measures memory bandwidth as much as the decoder).
//!
//! Run: `CARGO_TARGET_DIR=/work/wt/release-target cargo bench --bench evt3_decode`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rigcal::sources::evt3::Evt3Decoder;
use rigcal::sources::evt3_writer::encode_evt3;
use rigcal::sources::synthetic_events::moving_edge;
use rigcal::sources::{EventChunk, Resolution};

fn bench(c: &mut Criterion) {
    let r = Resolution {
        width: 1280,
        height: 720,
    };
    let events = moving_edge(r, 10_000_000, 1);
    let bytes = encode_evt3(&events, r).expect("synthetic events are valid");
    let n = events.len();
    eprintln!(
        "{n} events in {} bytes ({:.2} events per 16-bit word)",
        bytes.len(),
        n as f64 / (bytes.len() / 2) as f64
    );
    drop(events);

    let mut g = c.benchmark_group("evt3_decode");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(20);
    g.bench_function("blocks_64KiB", |b| {
        let mut out = EventChunk::with_capacity(1 << 20);
        b.iter(|| {
            let mut d = Evt3Decoder::new(r.width, r.height);
            let mut total = 0usize;
            for block in bytes.chunks(64 << 10) {
                out.clear();
                d.decode(block, &mut out).expect("valid stream");
                total += out.len();
            }
            assert_eq!(total, n);
            total
        })
    });
    g.bench_function("whole_buffer", |b| {
        let mut out = EventChunk::with_capacity(n);
        b.iter(|| {
            out.clear();
            Evt3Decoder::new(r.width, r.height)
                .decode(&bytes, &mut out)
                .expect("valid stream");
            out.len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
