//! Every event decoder against the real reference recordings in `shared/data` and the counts
//! and checksums in their PROVENANCE files.

use rigcal::sources::{EventChunk, EventFormat, EventStream, Resolution, open_event_file};
use rigcal::testing::data_file;

/// Reads a whole stream, checking the chunk bound on the way.
fn read_all(s: &mut dyn EventStream) -> EventChunk {
    let mut all = EventChunk::default();
    while let Some(c) = s.next_chunk().expect("decodes") {
        assert!(
            !c.is_empty() || !c.triggers.is_empty(),
            "empty chunk returned"
        );
        assert!(c.len() <= rigcal::sources::MAX_CHUNK_EVENTS);
        all.x.extend_from_slice(&c.x);
        all.y.extend_from_slice(&c.y);
        all.t_ns.extend_from_slice(&c.t_ns);
        all.polarity.extend_from_slice(&c.polarity);
        all.triggers.extend_from_slice(&c.triggers);
    }
    all
}

/// (sum t in µs, sum x, sum y, sum p).
fn sums(c: &EventChunk) -> (i64, u64, u64, u64) {
    assert!(
        c.t_ns.iter().all(|t| t % 1000 == 0),
        "µs sensors give whole µs"
    );
    (
        c.t_ns.iter().map(|t| t / 1000).sum(),
        c.x.iter().map(|&v| v as u64).sum(),
        c.y.iter().map(|&v| v as u64).sum(),
        c.polarity.iter().filter(|&&p| p).count() as u64,
    )
}

/// Minimal `.npy` reader for the structured `evt3_sample.npy`: returns (x, y, p) per row.
fn read_npy_xyp(bytes: &[u8]) -> Vec<(i16, i16, u8)> {
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(&bytes[start..start + hlen]).unwrap();
    assert!(
        header.contains("('t', '<i8'), ('x', '<i2'), ('y', '<i2'), ('p', '|u1'), ('', '|V3')"),
        "unexpected npy layout: {header}"
    );
    let body = &bytes[start + hlen..];
    assert_eq!(body.len() % 16, 0);
    body.chunks_exact(16)
        .map(|r| {
            (
                i16::from_le_bytes([r[8], r[9]]),
                i16::from_le_bytes([r[10], r[11]]),
                r[12],
            )
        })
        .collect()
}

#[test]
fn evt3_raw_matches_counts_sums_and_npy() {
    let Some(path) = data_file("expelliarmus_evt/evt3_sample.raw") else {
        return;
    };
    let mut s = open_event_file(&path).unwrap();
    assert_eq!(s.format(), EventFormat::Evt3);
    assert_eq!(
        s.resolution(),
        Some(Resolution {
            width: 1280,
            height: 720
        })
    );
    let all = read_all(s.as_mut());
    assert_eq!(all.len(), 219_596);
    assert_eq!(
        sums(&all),
        (2_574_324_900_467, 159_113_225, 85_638_051, 115_532)
    );
    assert!(
        all.t_ns.windows(2).all(|w| w[0] <= w[1]),
        "plain decode never decreases"
    );
    assert_eq!(all.t_ns[0], 11_718_656_000);
    assert_eq!(*all.t_ns.last().unwrap(), 11_727_457_000);

    let npy = std::fs::read(data_file("expelliarmus_evt/evt3_sample.npy").unwrap()).unwrap();
    let rows = read_npy_xyp(&npy);
    assert_eq!(rows.len(), all.len());
    for (i, &(x, y, p)) in rows.iter().enumerate() {
        assert_eq!(
            (x as u16, y as u16, p == 1),
            (all.x[i], all.y[i], all.polarity[i]),
            "row {i}"
        );
    }
}

#[test]
fn evt2_raw_matches_counts_and_sums() {
    let Some(path) = data_file("expelliarmus_evt/evt2_sample.raw") else {
        return;
    };
    let mut s = open_event_file(&path).unwrap();
    assert_eq!(s.format(), EventFormat::Evt2);
    assert_eq!(
        s.resolution(),
        Some(Resolution {
            width: 640,
            height: 480
        })
    );
    let all = read_all(s.as_mut());
    assert_eq!(all.len(), 539_481);
    let on = all.polarity.iter().filter(|&&p| p).count();
    assert_eq!((all.len() - on, on), (171_626, 367_855));
    assert_eq!(
        sums(&all),
        (724_340_275_912, 171_811_022, 110_162_026, 367_855)
    );
    assert_eq!(all.t_ns[0], 1_317_888_000);
    assert_eq!(*all.t_ns.last().unwrap(), 1_367_888_000);
    assert_eq!(*all.x.iter().max().unwrap(), 599);
    assert_eq!(*all.y.iter().max().unwrap(), 475);
}

#[test]
fn dat_matches_count_and_time_range() {
    let Some(path) = data_file("tonic_aedat4/sample_ncars.dat") else {
        return;
    };
    let mut s = open_event_file(&path).unwrap();
    assert_eq!(s.format(), EventFormat::Dat);
    let all = read_all(s.as_mut());
    assert_eq!(all.len(), 2009);
    assert_eq!(all.t_ns.iter().min(), Some(&0));
    assert_eq!(all.t_ns.iter().max(), Some(&99_952_000));
    assert_eq!(*all.x.iter().max().unwrap(), 77);
    assert_eq!(*all.y.iter().max().unwrap(), 41);
}

#[test]
fn ecd_text_matches_counts_and_first_last() {
    let cases = [
        ("shapes_rotation", 20_000, 2_097_134_001, 2_195_729_000),
        ("boxes_rotation", 30_000, 13_582_595_999, 13_595_874_999),
        ("dynamic_rotation", 30_000, 19_098_314_000, 19_119_366_000),
        ("poster_rotation", 30_000, 636_764_000, 660_948_999),
    ];
    for (seq, n, first, last) in cases {
        let Some(path) = data_file(&format!("ecd_rotation_slices_tubrip/{seq}/events.txt")) else {
            return;
        };
        let mut s = open_event_file(&path).unwrap();
        assert_eq!(s.format(), EventFormat::EcdText, "{seq}");
        assert_eq!(s.resolution(), None);
        let all = rigcal::sources::read_all(s.as_mut()).unwrap();
        assert_eq!(all.len(), n, "{seq}");
        assert_eq!(all.t_ns[0], first, "{seq}");
        assert_eq!(*all.t_ns.last().unwrap(), last, "{seq}");
        assert!(
            all.x.iter().all(|&x| x < 240) && all.y.iter().all(|&y| y < 180),
            "{seq}"
        );
    }
}

/// Seeking lands on the first event at or after the target, for every format, from any
/// position, and reading on gives exactly the tail of the full decode.
#[test]
fn seek_gives_the_tail_of_the_full_decode() {
    for rel in [
        "expelliarmus_evt/evt3_sample.raw",
        "expelliarmus_evt/evt2_sample.raw",
        "tonic_aedat4/sample_ncars.dat",
        "tonic_aedat4/sample.aedat4",
        "ecd_rotation_slices_tubrip/boxes_rotation/events.txt",
    ] {
        let Some(path) = data_file(rel) else {
            return;
        };
        let full = read_all(open_event_file(&path).unwrap().as_mut());
        let mut s = open_event_file(&path).unwrap();
        let (t0, t1) = (full.t_ns[0], *full.t_ns.last().unwrap());
        // Forward and backward seeks, before the start and past the end.
        for frac in [0.7, 0.2, 0.95, -0.1, 0.5, 1.2, 0.0] {
            let t = t0 + ((t1 - t0) as f64 * frac) as i64;
            s.seek(t).unwrap();
            let tail = read_all(s.as_mut());
            let k = full
                .t_ns
                .iter()
                .position(|&ti| ti >= t)
                .unwrap_or(full.len());
            assert_eq!(tail.len(), full.len() - k, "{rel} frac {frac}");
            assert_eq!(tail.t_ns[..], full.t_ns[k..], "{rel} frac {frac}");
            assert_eq!(tail.x[..], full.x[k..], "{rel} frac {frac}");
        }
    }
}

#[test]
fn aedat4_matches_counts_and_time_range() {
    let Some(path) = data_file("tonic_aedat4/sample.aedat4") else {
        return;
    };
    let mut r = rigcal::sources::aedat4::Aedat4Reader::open(&path).unwrap();
    assert_eq!(r.format(), EventFormat::Aedat4);
    assert_eq!(
        r.resolution(),
        Some(Resolution {
            width: 320,
            height: 240
        })
    );
    assert_eq!(
        r.header().compression,
        rigcal::sources::aedat4::Compression::Lz4
    );
    let all = read_all(&mut r);
    assert_eq!(all.len(), 111_954);
    let c = r.counts();
    assert_eq!((c.event_packets, c.imu_samples, c.triggers), (59, 475, 0));
    assert_eq!(all.t_ns.iter().min(), Some(&1_605_537_493_718_345_000));
    assert_eq!(all.t_ns.iter().max(), Some(&1_605_537_494_308_262_000));
    // Seeking back must not count packets twice.
    r.seek(all.t_ns[all.len() / 2]).unwrap();
    let tail = read_all(&mut r);
    assert_eq!(
        tail.t_ns[..],
        all.t_ns[all
            .t_ns
            .iter()
            .position(|&t| t >= all.t_ns[all.len() / 2])
            .unwrap()..]
    );
    assert_eq!(r.counts(), c);
}

/// The format is found from the content when the extension says nothing.
#[test]
fn open_event_file_sniffs_content() {
    let cases = [
        ("expelliarmus_evt/evt3_sample.raw", EventFormat::Evt3),
        ("expelliarmus_evt/evt2_sample.raw", EventFormat::Evt2),
        ("tonic_aedat4/sample_ncars.dat", EventFormat::Dat),
        ("tonic_aedat4/sample.aedat4", EventFormat::Aedat4),
        (
            "ecd_rotation_slices_tubrip/poster_rotation/events.txt",
            EventFormat::EcdText,
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (i, (rel, format)) in cases.into_iter().enumerate() {
        let Some(src) = data_file(rel) else {
            return;
        };
        let p = dir.path().join(format!("recording{i}.bin"));
        std::fs::copy(&src, &p).unwrap();
        let mut s = open_event_file(&p).unwrap();
        assert_eq!(s.format(), format, "{rel}");
        assert!(s.next_chunk().unwrap().is_some(), "{rel}");
    }
    let p = dir.path().join("garbage.bin");
    std::fs::write(&p, b"\x00\x01\x02 not events").unwrap();
    let e = open_event_file(&p).err().expect("garbage is refused");
    assert!(
        e.to_string().contains("garbage.bin") && e.to_string().contains("expected"),
        "{e}"
    );
}
