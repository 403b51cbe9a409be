//! Streaming a multi-gigabyte `.raw` keeps memory flat.
//!
//! Writes a synthetic EVT 3.0 recording of the given size (default 2 GiB; a moving edge on a
//! 1280x720 sensor, rigcal's encoder, chunk by chunk) to a temporary file, then streams it
//! back with `RawFileReader::read_chunk`, checks every event count and the last time, seeks to
//! the middle and back, and prints the peak resident memory (`VmHWM` in `/proc/self/status`)
//! after each phase. The file is deleted at the end.
//!
//! Run: `CARGO_TARGET_DIR=/work/wt/release-target cargo run --release --example
//! stream_memory [size_GiB] [dir]` (defaults 2 and the system temp dir).

use std::time::Instant;

use rigcal::sources::evt3_writer::RawFileWriter;
use rigcal::sources::raw_file::RawFileReader;
use rigcal::sources::synthetic_events::MovingEdge;
use rigcal::sources::{EventChunk, EventStream, Resolution};

/// Peak resident set size in MiB, from `/proc/self/status`.
fn vm_hwm_mib() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").expect("Linux /proc/self/status");
    let kb: f64 = s
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .expect("VmHWM line");
    kb / 1024.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let gib: f64 = args.next().map_or(Ok(2.0), |a| a.parse())?;
    let dir = args.next().map_or_else(std::env::temp_dir, Into::into);
    let target = (gib * (1u64 << 30) as f64) as u64;
    let r = Resolution {
        width: 1280,
        height: 720,
    };
    let path = dir.join(format!("rigcal_stream_memory_{}.raw", std::process::id()));

    let t0 = Instant::now();
    let mut w = RawFileWriter::create(&path, r)?;
    let mut edge = MovingEdge::new(r, 0, 42);
    let mut chunk = EventChunk::default();
    let (mut written, mut n_events, mut last_t) = (0u64, 0u64, 0i64);
    while written < target {
        chunk.clear();
        edge.fill(1 << 20, &mut chunk);
        w.write_chunk(&chunk)?;
        n_events += chunk.len() as u64;
        last_t = *chunk.t_ns.last().expect("fill adds events");
        written = std::fs::metadata(&path)?.len();
    }
    w.finish()?;
    let size = std::fs::metadata(&path)?.len();
    println!(
        "wrote {} ({:.2} GiB, {n_events} events, last t {:.3} s) in {:.1} s; peak RSS {:.1} MiB",
        path.display(),
        size as f64 / (1u64 << 30) as f64,
        last_t as f64 * 1e-9,
        t0.elapsed().as_secs_f64(),
        vm_hwm_mib()
    );

    let t1 = Instant::now();
    let mut s = RawFileReader::open(&path)?;
    let (mut read, mut chunks, mut max_chunk, mut read_last) = (0u64, 0u64, 0usize, 0i64);
    while s.read_chunk(&mut chunk)? {
        read += chunk.len() as u64;
        chunks += 1;
        max_chunk = max_chunk.max(chunk.len());
        read_last = *chunk.t_ns.last().unwrap_or(&read_last);
    }
    assert_eq!(read, n_events, "every event read back");
    assert_eq!(read_last, last_t);
    let secs = t1.elapsed().as_secs_f64();
    println!(
        "streamed {read} events in {chunks} chunks (largest {max_chunk}) in {secs:.1} s \
         ({:.0} Mev/s wall, with I/O); peak RSS {:.1} MiB",
        read as f64 * 1e-6 / secs,
        vm_hwm_mib()
    );

    let t2 = Instant::now();
    s.seek(last_t / 2)?;
    let first = s.next_chunk()?.expect("events after the middle");
    assert!(first.t_ns[0] >= last_t / 2);
    s.seek(last_t / 4)?;
    let first = s.next_chunk()?.expect("events after a quarter");
    assert!(first.t_ns[0] >= last_t / 4);
    println!(
        "two indexed seeks in {:.1} ms; peak RSS {:.1} MiB",
        t2.elapsed().as_secs_f64() * 1e3,
        vm_hwm_mib()
    );
    std::fs::remove_file(&path)?;
    let peak = vm_hwm_mib();
    assert!(peak < 200.0, "peak RSS {peak:.1} MiB exceeds 200 MiB");
    println!("peak RSS over the whole run: {peak:.1} MiB (< 200 MiB)");
    Ok(())
}
