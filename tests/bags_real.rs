//! Real ROS 2 bags from event_camera_codecs and event_camera_py (shared/data): every count and
//! checksum their PROVENANCE files list, decoded through rigcal's bag readers.
//!
//! Checksums follow upstream's `CheckSumProcessor`: plain `u64` sums (wrapping) of t [ns], x, y
//! and polarity over all decoded CD events.

use std::ops::ControlFlow;

use rigcal::sources::bag::{Bag, for_each_event_chunk, open_bag};
use rigcal::sources::{EventChunk, SourceError};
use rigcal::testing::data_file;

const TOPIC: &str = "/event_camera/events";

#[derive(Debug, Default, PartialEq, Eq)]
struct Sums {
    t: u64,
    x: u64,
    y: u64,
    p: u64,
    n_off: u64,
    n_on: u64,
    trig_t: u64,
    trig_edge: u64,
    trig_id: u64,
    n_trig: u64,
    last_t: u64,
    messages: u64,
}

impl Sums {
    fn add(&mut self, c: &EventChunk) {
        for i in 0..c.len() {
            self.t = self.t.wrapping_add(c.t_ns[i] as u64);
            self.x += u64::from(c.x[i]);
            self.y += u64::from(c.y[i]);
            self.p += u64::from(c.polarity[i]);
            if c.polarity[i] {
                self.n_on += 1
            } else {
                self.n_off += 1
            }
            self.last_t = c.t_ns[i] as u64;
        }
        for e in &c.triggers {
            self.trig_t = self.trig_t.wrapping_add(e.t_ns as u64);
            self.trig_edge += u64::from(e.polarity);
            self.trig_id += u64::from(e.id);
            self.n_trig += 1;
        }
        self.messages += 1;
    }
}

fn sums(bag: &mut dyn Bag, until: Option<i64>) -> Result<Sums, SourceError> {
    let mut s = Sums::default();
    for_each_event_chunk(bag, TOPIC, until, &mut |_, c| {
        s.add(c);
        Ok(ControlFlow::Continue(()))
    })?;
    Ok(s)
}

#[test]
fn libcaer_rollover_db3_topics_and_full_checksum() {
    let Some(p) = data_file("ecc_rosbag2_db3/libcaer_rollover") else {
        return;
    };
    let mut bag = open_bag(&p).expect("rosbag2 folder opens");
    assert_eq!(bag.format(), "rosbag2 sqlite3");
    let t = bag.topic(TOPIC).expect("topic");
    assert_eq!(t.message_type, "event_camera_msgs/msg/EventPacket");
    assert_eq!(t.message_count, Some(201));
    let s = sums(bag.as_mut(), None).expect("decodes");
    assert_eq!(s.messages, 201);
    // upstream libcaer_decode: verifyCheckSumCD(15762826572202229126, 111651612, 82801007, 181908)
    assert_eq!(
        (s.t, s.x, s.y, s.p),
        (15762826572202229126, 111651612, 82801007, 181908)
    );
}

#[test]
fn libcaer_rollover_decode_until_cases() {
    let Some(p) = data_file("ecc_rosbag2_db3/libcaer_rollover/libcaer_rollover_0.db3") else {
        return;
    };
    // (until, sum t, sum x, sum y, sum p, last time) from upstream decoder_test.cpp.
    let cases: [(i64, u64, u64, u64, u64, u64); 4] = [
        (1702309120762236018, 0, 0, 0, 0, 0),
        (
            1702309120772229018,
            15706488888233371866,
            533572,
            401707,
            872,
            1702309120772213018,
        ),
        (
            1702309120773239018,
            3141897757159270998,
            582593,
            442271,
            951,
            1702309120773233018,
        ),
        (
            1702309120782222018,
            12099893362926800844,
            1068301,
            808043,
            1788,
            1702309120782216018,
        ),
    ];
    for (until, t, x, y, pp, last) in cases {
        let mut bag = open_bag(&p).expect("db3 opens");
        let s = sums(bag.as_mut(), Some(until)).expect("decodes");
        assert_eq!(
            (s.t, s.x, s.y, s.p, s.last_t),
            (t, x, y, pp, last),
            "until {until}"
        );
    }
}

#[test]
fn libcaer_first_packet_summary_and_second_packet_first_time() {
    let Some(p) = data_file("ecc_rosbag2_db3/libcaer_rollover") else {
        return;
    };
    let mut bag = open_bag(&p).expect("opens");
    let mut per: Vec<(i64, i64, u64, u64)> = Vec::new();
    for_each_event_chunk(bag.as_mut(), TOPIC, None, &mut |_, c| {
        let on = c.polarity.iter().filter(|&&p| p).count() as u64;
        per.push((
            c.t_ns[0],
            *c.t_ns.last().expect("events"),
            c.len() as u64 - on,
            on,
        ));
        Ok(if per.len() == 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        })
    })
    .expect("decodes");
    // libcaer_summarize: first 1702309120762236018, last 1702309120772213018, 741 OFF, 872 ON.
    assert_eq!(per[0], (1702309120762236018, 1702309120772213018, 741, 872));
    // libcaer_find_first (second packet): 1702309120772229018.
    assert_eq!(per[1].0, 1702309120772229018);
}

#[test]
fn ecpy_mcap_libcaer_cmp_counts_and_summary() {
    let Some(p) = data_file("ecpy_mcap_events/test_events_2_0.mcap") else {
        return;
    };
    let mut bag = open_bag(&p).expect("mcap opens");
    assert_eq!(bag.format(), "mcap");
    assert_eq!(
        bag.time_span_ns(),
        Some((1744227144744197147, 1744227145734665546))
    );
    let t = bag.topic(TOPIC).expect("topic");
    assert_eq!(t.message_count, Some(100));
    assert_eq!(t.serialization, "cdr");
    let mut s = Sums::default();
    let mut first: Option<i64> = None;
    let mut sum_rel_us = 0u64;
    for_each_event_chunk(bag.as_mut(), TOPIC, None, &mut |info, c| {
        assert_eq!((info.width, info.height), (346, 260));
        assert_eq!(info.encoding, "libcaer_cmp");
        let t0 = *first.get_or_insert(c.t_ns[0]);
        sum_rel_us += c
            .t_ns
            .iter()
            .map(|&t| ((t - t0) / 1000) as u64)
            .sum::<u64>();
        s.add(c);
        Ok(ControlFlow::Continue(()))
    })
    .expect("decodes");
    assert_eq!(s.messages, 100);
    // event_camera_py test_2.py: 360,223 OFF, 211,043 ON; first sensor time 1744227144732712 us;
    // sum_time 335555680277, which is the sum of event times in us relative to that first time.
    assert_eq!((s.n_off, s.n_on), (360_223, 211_043));
    assert_eq!(first, Some(1_744_227_144_732_712_000));
    assert_eq!(sum_rel_us, 335_555_680_277);
}

#[test]
fn wrong_topic_lists_topics_with_types() {
    let Some(p) = data_file("ecpy_mcap_events/test_events_2_0.mcap") else {
        return;
    };
    let bag = open_bag(&p).expect("opens");
    let e = bag.topic("/ouster/points").expect_err("absent").to_string();
    assert!(e.contains("test_events_2_0.mcap"), "{e}");
    assert!(
        e.contains("/event_camera/events (event_camera_msgs/msg/EventPacket)"),
        "{e}"
    );
}

// ---- EVT3 payloads (decoded by sources::evt3) ----

#[test]
fn evt3_trigger_db3_full_checksums() {
    let Some(p) = data_file("ecc_rosbag2_db3/evt3_trigger") else {
        return;
    };
    let mut bag = open_bag(&p).expect("opens");
    assert_eq!(bag.topic(TOPIC).expect("topic").message_count, Some(105));
    let s = sums(bag.as_mut(), None).expect("decodes");
    // upstream evt3_decode: CD (1222326831810000, 42078718, 31656267, 41439), trigger (29096982000, 1, 0)
    assert_eq!(
        (s.t, s.x, s.y, s.p),
        (1222326831810000, 42078718, 31656267, 41439)
    );
    assert_eq!((s.trig_t, s.trig_edge, s.trig_id), (29096982000, 1, 0));
    assert_eq!((s.n_off, s.n_on, s.n_trig), (41030, 41439, 2));
}

#[test]
fn evt3_trigger_db3_decode_until_cases() {
    let Some(p) = data_file("ecc_rosbag2_db3/evt3_trigger") else {
        return;
    };
    let cases: [(i64, u64, u64, u64, u64, u64); 3] = [
        (
            14252072000,
            29004181874000,
            897009,
            773502,
            1028,
            14252063000,
        ),
        (
            14251634000,
            28491115518000,
            880131,
            758865,
            1006,
            14251630000,
        ),
        (
            14252063000,
            28989929811000,
            896982,
            773451,
            1027,
            14252047000,
        ),
    ];
    for (until, t, x, y, pp, last) in cases {
        let mut bag = open_bag(&p).expect("opens");
        let s = sums(bag.as_mut(), Some(until)).expect("decodes");
        assert_eq!(
            (s.t, s.x, s.y, s.p, s.last_t),
            (t, x, y, pp, last),
            "until {until}"
        );
    }
}

#[test]
fn ecpy_evt3_trigger_db3_counts_and_time_sum() {
    let Some(p) = data_file("ecpy_evt3_trigger_db3") else {
        return;
    };
    let mut bag = open_bag(&p).expect("opens");
    assert_eq!(bag.topic(TOPIC).expect("topic").message_count, Some(517));
    let mut sum_us = 0u64;
    let mut first_t: Option<i64> = None;
    let mut s = Sums::default();
    for_each_event_chunk(bag.as_mut(), TOPIC, None, &mut |info, c| {
        assert_eq!((info.width, info.height), (640, 480));
        first_t.get_or_insert_with(|| c.t_ns[0]);
        sum_us += c.t_ns.iter().map(|&t| (t / 1000) as u64).sum::<u64>();
        sum_us += c
            .triggers
            .iter()
            .map(|e| (e.t_ns / 1000) as u64)
            .sum::<u64>();
        s.add(c);
        Ok(ControlFlow::Continue(()))
    })
    .expect("decodes");
    // event_camera_py test_1.py: 218291 OFF, 125183 ON, sum_time 2885601049874 us over CD and
    // triggers; first sensor time 7139845 us. PROVENANCE: 4157 triggers (2078 p=0, 2079 p=1),
    // trigger id sum 24942, CD sums x 116731888, y 80879209.
    assert_eq!((s.n_off, s.n_on), (218_291, 125_183));
    assert_eq!(sum_us, 2_885_601_049_874);
    assert_eq!(first_t, Some(7_139_845_000));
    assert_eq!((s.n_trig, s.trig_edge, s.trig_id), (4157, 2079, 24942));
    assert_eq!((s.x, s.y), (116_731_888, 80_879_209));
}

// ---- bag event topics as EventStream (chunks + seek) ----

fn drain(s: &mut dyn rigcal::sources::EventStream) -> EventChunk {
    let mut all = EventChunk::default();
    let mut c = EventChunk::default();
    while s.read_chunk(&mut c).expect("decodes") {
        all.x.extend_from_slice(&c.x);
        all.y.extend_from_slice(&c.y);
        all.t_ns.extend_from_slice(&c.t_ns);
        all.polarity.extend_from_slice(&c.polarity);
        all.triggers.extend_from_slice(&c.triggers);
    }
    all
}

#[test]
fn bag_event_stream_reproduces_checksums_db3_and_mcap() {
    use rigcal::sources::bag_event_stream::open_bag_event_stream;
    use rigcal::sources::{EventFormat, Resolution};
    let Some(db3) = data_file("ecc_rosbag2_db3/libcaer_rollover") else {
        return;
    };
    let mut s = open_bag_event_stream(&db3, TOPIC).expect("opens");
    assert_eq!(s.format(), EventFormat::Ros2Bag);
    assert_eq!(
        s.resolution(),
        Some(Resolution {
            width: 640,
            height: 480
        })
    );
    let all = drain(s.as_mut());
    let mut sums = Sums::default();
    sums.add(&all);
    assert_eq!(
        (sums.t, sums.x, sums.y, sums.p),
        (15762826572202229126, 111651612, 82801007, 181908)
    );

    let Some(mcap) = data_file("ecpy_mcap_events/test_events_2_0.mcap") else {
        return;
    };
    let mut s = open_bag_event_stream(&mcap, TOPIC).expect("opens");
    assert_eq!(
        s.resolution(),
        Some(Resolution {
            width: 346,
            height: 260
        })
    );
    let all = drain(s.as_mut());
    let on = all.polarity.iter().filter(|&&p| p).count();
    assert_eq!((all.len() - on, on), (360_223, 211_043));

    let Some(evt3) = data_file("ecc_rosbag2_db3/evt3_trigger") else {
        return;
    };
    let mut s = open_bag_event_stream(&evt3, TOPIC).expect("opens");
    let mut sums = Sums::default();
    sums.add(&drain(s.as_mut()));
    assert_eq!(
        (sums.t, sums.x, sums.y, sums.p),
        (1222326831810000, 42078718, 31656267, 41439)
    );
    assert_eq!(
        (sums.trig_t, sums.trig_edge, sums.trig_id),
        (29096982000, 1, 0)
    );
}

#[test]
fn bag_event_stream_seeks_forward_and_backward_exactly() {
    use rigcal::sources::bag_event_stream::open_bag_event_stream;
    for rel in [
        "ecpy_evt3_trigger_db3",
        "ecpy_mcap_events/test_events_2_0.mcap",
    ] {
        let Some(p) = data_file(rel) else { return };
        let mut s = open_bag_event_stream(&p, TOPIC).expect("opens");
        let all = drain(s.as_mut());
        let n = all.len();
        for frac in [0.6, 0.3, 0.95, 0.0] {
            let target = all.t_ns[(n as f64 * frac) as usize];
            let k = all
                .t_ns
                .iter()
                .position(|&t| t >= target)
                .expect("target exists");
            s.seek(target).expect("seek");
            let mut c = EventChunk::default();
            assert!(s.read_chunk(&mut c).expect("decodes"), "{rel} {frac}");
            let m = c.len().min(1000);
            assert_eq!(&c.t_ns[..m], &all.t_ns[k..k + m], "{rel} seek to {target}");
            assert_eq!(&c.x[..m], &all.x[k..k + m]);
            assert_eq!(&c.y[..m], &all.y[k..k + m]);
        }
    }
}
