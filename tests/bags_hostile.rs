//! Hostile input for every bag, message and point-cloud reader: mutated copies (bit flips,
//! truncations, splices) of every real bag and PCD in shared/data, plus hand-made files with
//! garbage headers and length fields claiming terabytes. Every reader must return `Ok` or an
//! error — never panic, never allocate what a length field claims — and errors must name the
//! file and the place.
//!
//! Mutations come from a fixed-seed xorshift generator, so every run tests the same inputs.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rigcal::sources::bag::{Bag, BagMessage, for_each_event_chunk, for_each_pointcloud, open_bag};
use rigcal::sources::bag_event_stream::open_bag_event_stream;
use rigcal::sources::cdr::{CdrWriter, RosHeader};
use rigcal::sources::event_packet::{
    EventPacket, EventPacketDecoder, decode_event_packet, encode_event_packet,
};
use rigcal::sources::mcap_bag::McapBag;
use rigcal::sources::pointcloud2::{decode_pointcloud2, encode_pointcloud2};
use rigcal::sources::rosbag2_db3::Db3Bag;
use rigcal::sources::{EventChunk, SourceError, kitti_bin, pcd, ply};
use rigcal::testing::data_dir;

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// `count` mutated copies: bit flips (1–64 bits), a truncation, a splice of another region,
/// and a region overwritten with 0xFF (length fields at their maximum).
fn mutations(orig: &[u8], count: usize, seed: u64) -> Vec<Vec<u8>> {
    let mut rng = XorShift(seed | 1);
    let mut out = Vec::new();
    for k in 0..count {
        let mut b = orig.to_vec();
        match k % 4 {
            0 => {
                for _ in 0..1 + rng.below(64) {
                    let i = rng.below(b.len());
                    b[i] ^= 1 << rng.below(8);
                }
            }
            1 => b.truncate(rng.below(orig.len())),
            2 => {
                let (src, dst) = (rng.below(b.len()), rng.below(b.len()));
                let len = rng.below(4096).min(b.len() - src).min(b.len() - dst);
                let piece = orig[src..src + len].to_vec();
                b[dst..dst + len].copy_from_slice(&piece);
            }
            _ => {
                let i = rng.below(b.len());
                let len = (1 + rng.below(16)).min(b.len() - i);
                b[i..i + len].fill(0xFF);
            }
        }
        out.push(b);
    }
    out
}

/// Runs every reader over a bag: all topics, all typed decoders. Returns the first error.
fn read_whole_bag(bag: &mut dyn Bag) -> Result<(), SourceError> {
    let topics: Vec<(String, String)> = bag
        .topics()
        .iter()
        .map(|t| (t.name.clone(), t.message_type.clone()))
        .collect();
    for (name, ty) in topics {
        let mut n = 0u64;
        bag.for_each_message(&name, &mut |m: BagMessage<'_>| {
            n += m.data.len() as u64;
            Ok(ControlFlow::Continue(()))
        })?;
        if ty.ends_with("EventPacket") || ty.ends_with("EventArray") {
            for_each_event_chunk(bag, &name, None, &mut |_, _| Ok(ControlFlow::Continue(())))?;
        } else if ty.ends_with("PointCloud2") {
            for_each_pointcloud(bag, &name, &mut |_, _| Ok(ControlFlow::Continue(())))?;
        }
    }
    Ok(())
}

fn real_files(dir: &Path) -> Vec<PathBuf> {
    [
        "ecc_rosbag2_db3/evt3_trigger/test_data_evt3_trigger_0.db3",
        "ecc_rosbag2_db3/libcaer_rollover/libcaer_rollover_0.db3",
        "ecpy_evt3_trigger_db3/test_events_1.db3",
        "ecpy_mcap_events/test_events_2_0.mcap",
        "opencalib_lidar2cam/calib.pcd",
        "opencalib_lidar2lidar/p64.pcd",
        "opencalib_lidar2lidar/qt.pcd",
        "opencalib_circle_board/2022-01-18-15-25-03-449.pcd",
    ]
    .iter()
    .map(|r| dir.join(r))
    .collect()
}

/// Every mutated copy of every real file, through every reader.
#[test]
fn mutated_real_files_never_panic_in_any_reader() {
    let Some(dir) = data_dir() else { return };
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut errors = 0usize;
    let mut oks = 0usize;
    for (fi, f) in real_files(&dir).iter().enumerate() {
        let orig = std::fs::read(f).expect("real file");
        for (k, m) in mutations(&orig, 8, 0x9E37_79B9_7F4A_7C15 ^ fi as u64)
            .into_iter()
            .enumerate()
        {
            // In-memory point-cloud parsers.
            for r in [
                pcd::parse_pcd(&m).map(|_| ()).map_err(|e| e.to_string()),
                ply::parse_ply(&m).map(|_| ()).map_err(|e| e.to_string()),
                kitti_bin::parse_kitti_bin(&m)
                    .map(|_| ())
                    .map_err(|e| e.to_string()),
            ] {
                match r {
                    Ok(()) => oks += 1,
                    Err(e) => {
                        assert!(e.contains("at byte"), "error without offset: {e}");
                        errors += 1
                    }
                }
            }
            // File readers: the same bytes as an MCAP and as a sqlite bag.
            for ext in ["mcap", "db3"] {
                let p = tmp.path().join(format!("m{fi}_{k}.{ext}"));
                std::fs::write(&p, &m).expect("write temp");
                let opened: Result<Box<dyn Bag>, SourceError> = if ext == "mcap" {
                    McapBag::open(&p).map(|b| Box::new(b) as Box<dyn Bag>)
                } else {
                    Db3Bag::open(&p).map(|b| Box::new(b) as Box<dyn Bag>)
                };
                match opened.and_then(|mut b| read_whole_bag(b.as_mut())) {
                    Ok(()) => oks += 1,
                    Err(e) => {
                        let s = e.to_string();
                        assert!(
                            s.contains(&format!("m{fi}_{k}.{ext}")),
                            "error without file: {s}"
                        );
                        errors += 1;
                    }
                }
                // The pull/seek stream over the event topic, when the topic survived.
                if let Ok(mut st) = open_bag_event_stream(&p, "/event_camera/events") {
                    let mut c = EventChunk::default();
                    let mut res = Ok(());
                    for _ in 0..3 {
                        match st.read_chunk(&mut c) {
                            Ok(true) => {}
                            Ok(false) => break,
                            Err(e) => {
                                res = Err(e);
                                break;
                            }
                        }
                    }
                    if res.is_ok() {
                        res = st
                            .seek(i64::MAX / 2)
                            .and_then(|_| st.read_chunk(&mut c).map(|_| ()));
                    }
                    if let Err(e) = res {
                        assert!(e.to_string().contains(&format!("m{fi}_{k}.{ext}")), "{e}");
                    }
                }
                std::fs::remove_file(&p).expect("remove temp");
            }
        }
    }
    // Most mutations must be detected (a reader that accepts everything would pass silently).
    assert!(errors > oks, "{errors} errors vs {oks} ok");
}

/// Mutated real EventPacket messages straight into the CDR and payload decoders.
#[test]
fn mutated_real_event_packets_never_panic() {
    let Some(dir) = data_dir() else { return };
    let mut msgs: Vec<Vec<u8>> = Vec::new();
    for rel in [
        "ecc_rosbag2_db3/libcaer_rollover",
        "ecpy_mcap_events/test_events_2_0.mcap",
        "ecc_rosbag2_db3/evt3_trigger",
    ] {
        let mut bag = open_bag(dir.join(rel)).expect("real bag");
        bag.for_each_message("/event_camera/events", &mut |m: BagMessage<'_>| {
            msgs.push(m.data.to_vec());
            Ok(if m.index >= 3 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            })
        })
        .expect("read");
    }
    let mut detected = 0;
    for (i, msg) in msgs.iter().enumerate() {
        for m in mutations(msg, 16, 77 + i as u64) {
            let Ok(p) = decode_event_packet(&m) else {
                detected += 1;
                continue;
            };
            if let Ok(mut d) = EventPacketDecoder::new(p.encoding, p.width, p.height) {
                let mut out = EventChunk::default();
                if d.decode(&p, &mut out).is_err() {
                    detected += 1;
                }
                assert!(
                    out.len() <= p.events.len() * 8,
                    "events bounded by payload bytes"
                );
            } else {
                detected += 1;
            }
        }
    }
    assert!(detected > 0);
}

#[test]
fn event_packet_claiming_terabytes_is_an_error_with_message_index() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("huge.mcap");
    let mut w = rigcal::sources::mcap_writer::McapBagWriter::create(&path).expect("create");
    let ch = w.add_event_packet_channel("/ev").expect("channel");
    let good = EventPacket {
        header: RosHeader {
            stamp_ns: 1,
            frame_id: "c".into(),
        },
        height: 260,
        width: 346,
        seq: 0,
        time_base: 0,
        encoding: "libcaer",
        is_bigendian: false,
        events: &[],
    };
    w.write_event_packet(ch, &good).expect("write");
    // Second message: the events length field says 4 GiB.
    let mut bytes = encode_event_packet(&good);
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
    w.write_raw(ch, 2, &bytes).expect("write raw");
    w.finish().expect("finish");
    let mut bag = open_bag(&path).expect("opens");
    let e = for_each_event_chunk(bag.as_mut(), "/ev", None, &mut |_, _| {
        Ok(ControlFlow::Continue(()))
    })
    .expect_err("claims 4 GiB");
    let s = e.to_string();
    assert!(
        s.contains("huge.mcap") && s.contains("message 1") && s.contains("exceeds"),
        "{s}"
    );
}

#[test]
fn unknown_encoding_and_wrong_topic_errors() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("mono.mcap");
    let mut w = rigcal::sources::mcap_writer::McapBagWriter::create(&path).expect("create");
    let ch = w.add_event_packet_channel("/ev").expect("channel");
    let pc = w.add_pointcloud2_channel("/points").expect("channel");
    let p = EventPacket {
        header: RosHeader::default(),
        height: 1,
        width: 1,
        seq: 0,
        time_base: 0,
        encoding: "mono",
        is_bigendian: false,
        events: &[1, 2, 3],
    };
    w.write_event_packet(ch, &p).expect("write");
    let _ = pc;
    w.finish().expect("finish");
    let mut bag = open_bag(&path).expect("opens");
    let e = for_each_event_chunk(bag.as_mut(), "/ev", None, &mut |_, _| {
        Ok(ControlFlow::Continue(()))
    })
    .expect_err("mono unsupported")
    .to_string();
    assert!(
        e.contains("mono.mcap") && e.contains("`mono`") && e.contains("evt3, libcaer, libcaer_cmp"),
        "{e}"
    );
    let e = bag.topic("/camera/events").expect_err("absent").to_string();
    assert!(
        e.contains("/ev (event_camera_msgs/msg/EventPacket)")
            && e.contains("/points (sensor_msgs/msg/PointCloud2)"),
        "{e}"
    );
    let e = for_each_pointcloud(bag.as_mut(), "/ev", &mut |_, _| {
        Ok(ControlFlow::Continue(()))
    })
    .expect_err("wrong type")
    .to_string();
    assert!(e.contains("sensor_msgs/msg/PointCloud2"), "{e}");
}

#[test]
fn pointcloud2_claiming_more_points_than_data_is_an_error() {
    let mut c = rigcal::sources::pointcloud::PointCloud::with_capacity(1);
    c.x = vec![1.0];
    c.y = vec![2.0];
    c.z = vec![3.0];
    c.width = 1;
    let mut msg = encode_pointcloud2(&c).expect("consistent");
    // Header: 4 enc + 8 stamp + 4 len + "\0" (1) → pad to 20; height at 20, width at 24.
    msg[24..28].copy_from_slice(&4_000_000_000u32.to_le_bytes());
    let e = decode_pointcloud2(&msg).expect_err("width lies");
    assert!(
        e.what.contains("row_step") || e.what.contains("data ends"),
        "{e}"
    );
    // Random bytes.
    let mut rng = XorShift(5);
    for len in [0usize, 3, 4, 17, 100, 1000] {
        let b: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        let _ = decode_pointcloud2(&b);
        let _ = decode_event_packet(&b);
        let mut out = EventChunk::default();
        let _ = rigcal::sources::dvs_event_array::decode_dvs_event_array(&b, &mut out);
    }
    let mut w = CdrWriter::new(false);
    w.write_u32(u32::MAX);
    assert!(decode_pointcloud2(&w.into_bytes()).is_err());
}

#[test]
fn garbage_and_truncated_files_name_file_and_offset() {
    let dir = tempfile::tempdir().expect("temp dir");
    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, b"this is not an mcap file at all").expect("write");
    let e = open_bag(&garbage).expect_err("garbage").to_string();
    assert!(
        e.contains("garbage.mcap") && e.contains("at byte 0") && e.contains("magic"),
        "{e}"
    );

    let db = dir.path().join("garbage.db3");
    std::fs::write(&db, vec![0x42; 4096]).expect("write");
    let e = open_bag(&db).expect_err("garbage db3").to_string();
    assert!(e.contains("garbage.db3"), "{e}");

    let pcd_path = dir.path().join("tb.pcd");
    std::fs::write(
        &pcd_path,
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4294967295\nHEIGHT 1\nDATA binary_compressed\n\x10\0\0\0\xf4\xff\xff\xff",
    )
    .expect("write");
    let e = pcd::read_pcd(&pcd_path).expect_err("terabytes").to_string();
    assert!(
        e.contains("tb.pcd") && e.contains("uncompressed size"),
        "{e}"
    );

    let Some(data) = data_dir() else { return };
    let real = std::fs::read(data.join("ecpy_mcap_events/test_events_2_0.mcap")).expect("real");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &real[..real.len() / 2]).expect("write");
    let r = open_bag(&cut).and_then(|mut b| read_whole_bag(b.as_mut()));
    let e = r.expect_err("half an MCAP").to_string();
    assert!(e.contains("cut.mcap"), "{e}");
}
