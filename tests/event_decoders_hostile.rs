//! Hostile input: mutated copies of every real event file — bit flips, truncations, splices,
//! random bytes, insertions, length fields claiming gigabytes — go through every decoder.
//! Each must return `Ok` or an error that names the file and a byte offset inside it; none
//! may panic or make an allocation larger than 64 MiB. Seeds are fixed, iterations bounded.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rigcal::sources::aedat4::decode_event_packet;
use rigcal::sources::dat::{DatState, decode_dat_records};
use rigcal::sources::ecd_text::decode_ecd_text;
use rigcal::sources::evt2::Evt2Decoder;
use rigcal::sources::evt3::Evt3Decoder;
use rigcal::sources::raw_header::parse_raw_header;
use rigcal::sources::{EventChunk, SourceError, open_event_file};
use rigcal::testing::data_file;

/// Records the largest single allocation of this test binary.
struct MaxAlloc;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only records sizes.
unsafe impl GlobalAlloc for MaxAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: MaxAlloc = MaxAlloc;

const ALLOC_LIMIT: usize = 64 << 20;

/// SplitMix64: deterministic mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutated copy of `orig`; `other` is another real file to splice from.
fn mutate(orig: &[u8], other: &[u8], rng: &mut Rng) -> (Vec<u8>, &'static str) {
    let mut b = orig.to_vec();
    let n = b.len();
    match rng.below(8) {
        0 => {
            for _ in 0..1 + rng.below(16) {
                let i = rng.below(n);
                b[i] ^= 1 << rng.below(8);
            }
            (b, "bit flips")
        }
        1 => {
            b.truncate(rng.below(n));
            (b, "truncation")
        }
        2 => {
            let src = if rng.below(2) == 0 { orig } else { other };
            let len = 1 + rng.below(4096);
            let a = rng.below(src.len().saturating_sub(len));
            let at = rng.below(n.saturating_sub(len));
            let piece = &src[a..(a + len).min(src.len())];
            let end = (at + piece.len()).min(n);
            b[at..end].copy_from_slice(&piece[..end - at]);
            (b, "splice")
        }
        3 => {
            let at = rng.below(n);
            let end = (at + 1 + rng.below(4096)).min(n);
            for v in &mut b[at..end] {
                *v = rng.next() as u8;
            }
            (b, "random bytes")
        }
        4 => {
            let at = rng.below(n);
            let ins: Vec<u8> = (0..1 + rng.below(7)).map(|_| rng.next() as u8).collect();
            b.splice(at..at, ins);
            (b, "insertion")
        }
        5 => {
            // A length-like field claiming ~2 GiB at a 4-aligned place.
            let at = rng.below(n / 4) * 4;
            if at + 4 <= n {
                b[at..at + 4].copy_from_slice(&0x7FFF_FFF0u32.to_le_bytes());
            }
            (b, "huge length")
        }
        6 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(n.min(256));
                b[i] ^= 1 << rng.below(8);
            }
            (b, "header bit flips")
        }
        _ => {
            let len = rng.below(4096);
            ((0..len).map(|_| rng.next() as u8).collect(), "random file")
        }
    }
}

/// Checks that an error names the file and, if it has one, an offset inside the file.
fn check_error(e: &SourceError, path: &Path, len: usize, what: &str) {
    let msg = e.to_string();
    let name = path.file_name().unwrap().to_string_lossy();
    assert!(
        msg.contains(name.as_ref()),
        "{what}: error without the file name: {msg}"
    );
    match e {
        SourceError::Corrupt {
            offset, what: w, ..
        } => {
            assert!(
                *offset <= len as u64,
                "{what}: offset {offset} beyond {len} bytes: {msg}"
            );
            assert!(!w.is_empty());
        }
        SourceError::Unsupported { .. } => {}
        other => panic!("{what}: unexpected error kind: {other}"),
    }
}

/// Opens, streams (bounded) and seeks one file; returns whether it decoded without error.
fn run_file(path: &Path, len: usize, what: &str, rng: &mut Rng) -> bool {
    let mut s = match open_event_file(path) {
        Ok(s) => s,
        Err(e) => {
            check_error(&e, path, len, what);
            return false;
        }
    };
    let mut chunk = EventChunk::default();
    let mut last_t = None;
    for _ in 0..10_000 {
        match s.read_chunk(&mut chunk) {
            Ok(true) => last_t = chunk.t_ns.last().copied().or(last_t),
            Ok(false) => break,
            Err(e) => {
                check_error(&e, path, len, what);
                return false;
            }
        }
    }
    let t = last_t.unwrap_or(0) - rng.below(1_000_000_000) as i64;
    if let Err(e) = s.seek(t).and_then(|_| s.next_chunk().map(|_| ())) {
        check_error(&e, path, len, what);
        return false;
    }
    true
}

/// Feeds the bytes to the in-memory decoders directly (no header parsing in between).
fn run_buffers(bytes: &[u8]) {
    let mut out = EventChunk::default();
    let even = &bytes[..bytes.len() & !1];
    let _ = Evt3Decoder::new(1280, 720).decode(even, &mut out);
    out.clear();
    let _ = Evt2Decoder::new(640, 480).decode(&bytes[..bytes.len() & !3], &mut out);
    out.clear();
    let _ = decode_ecd_text(bytes, &mut out);
    out.clear();
    let _ = decode_dat_records(
        &bytes[..bytes.len() - bytes.len() % 8],
        8,
        None,
        &mut DatState::default(),
        &mut out,
    );
    out.clear();
    let _ = decode_event_packet(bytes, None, &mut out);
    let _ = parse_raw_header(bytes);
    if let Err(e) = Evt3Decoder::new(1280, 720).decode(even, &mut out) {
        assert!(e.offset < even.len() as u64, "{e}");
    }
}

#[test]
fn mutated_real_files_never_panic() {
    let rels = [
        "expelliarmus_evt/evt3_sample.raw",
        "expelliarmus_evt/evt2_sample.raw",
        "tonic_aedat4/sample_ncars.dat",
        "tonic_aedat4/sample.aedat4",
        "ecd_rotation_slices_tubrip/boxes_rotation/events.txt",
    ];
    let Some(paths) = rels
        .iter()
        .map(|r| data_file(r))
        .collect::<Option<Vec<_>>>()
    else {
        return;
    };
    let originals: Vec<Vec<u8>> = paths.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(0x5EED_0004);
    let (mut ok, mut failed) = (0usize, 0usize);
    for (k, (path, orig)) in paths.iter().zip(&originals).enumerate() {
        let other = &originals[(k + 1) % originals.len()];
        let ext = path.extension().unwrap().to_string_lossy().into_owned();
        for i in 0..48 {
            let (bytes, kind) = mutate(orig, other, &mut rng);
            let what = format!("{} #{i} ({kind})", rels[k]);
            let p = dir.path().join(format!("m{k}_{i}.{ext}"));
            std::fs::write(&p, &bytes).unwrap();
            if run_file(&p, bytes.len(), &what, &mut rng) {
                ok += 1;
            } else {
                failed += 1;
            }
            run_buffers(&bytes[..bytes.len().min(64 << 10)]);
            std::fs::remove_file(&p).unwrap();
        }
    }
    let largest = LARGEST.load(Ordering::Relaxed);
    eprintln!(
        "mutated files: {ok} decoded, {failed} rejected with an error; largest allocation {largest} bytes"
    );
    assert!(
        failed > 0 && ok > 0,
        "the mutations should both pass and fail"
    );
    assert!(largest < ALLOC_LIMIT, "largest allocation {largest} bytes");
}

/// Truncations of EVT 3.0 at an odd length and of AEDAT4 inside a packet are errors that
/// give the offset of the cut.
#[test]
fn truncations_are_located() {
    let Some(p) = data_file("expelliarmus_evt/evt3_sample.raw") else {
        return;
    };
    let bytes = std::fs::read(&p).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cut = dir.path().join("cut.raw");
    std::fs::write(&cut, &bytes[..300_001]).unwrap();
    let mut s = open_event_file(&cut).unwrap();
    let e = loop {
        match s.next_chunk() {
            Ok(Some(_)) => {}
            Ok(None) => panic!("odd-length EVT 3.0 body accepted"),
            Err(e) => break e,
        }
    };
    match &e {
        SourceError::Corrupt { offset, what, .. } => {
            assert_eq!(*offset, 300_000, "{e}");
            assert!(what.contains("truncated"), "{e}");
        }
        other => panic!("{other}"),
    }

    let Some(p) = data_file("tonic_aedat4/sample.aedat4") else {
        return;
    };
    let bytes = std::fs::read(&p).unwrap();
    let cut = dir.path().join("cut.aedat4");
    // Keep the IOHeader and part of the first packet; drop the data table position's target.
    std::fs::write(&cut, &bytes[..5000]).unwrap();
    let mut s = open_event_file(&cut).unwrap();
    let e = std::iter::from_fn(|| Some(s.next_chunk()))
        .take(100)
        .find_map(|r| r.err())
        .expect("a packet cut short is an error");
    assert!(e.to_string().contains("cut.aedat4"), "{e}");
    // A packet size field claiming 2 GiB is refused before any allocation.
    let mut huge = bytes.clone();
    huge[2334 + 4..2334 + 8].copy_from_slice(&0x7FFF_FFF0i32.to_le_bytes());
    let p2 = dir.path().join("huge.aedat4");
    std::fs::write(&p2, &huge).unwrap();
    let before = LARGEST.load(Ordering::Relaxed);
    let e = open_event_file(&p2).unwrap().next_chunk().unwrap_err();
    assert!(e.to_string().contains("at byte 2338"), "{e}");
    assert!(LARGEST.load(Ordering::Relaxed) < ALLOC_LIMIT.max(before));
}
