//! `rigcal inspect FILE…`: what is in a recording, fast.
//!
//! For each file: the format; for bags the topics with message types and counts, the time
//! span, and per event topic the resolution and encoding (from its first message), per
//! point-cloud topic the fields and points per message (from its first message); for point
//! cloud files the fields and point counts. MCAP bags answer from their summary section, so a
//! multi-GB bag takes milliseconds. Counting events needs every payload decoded, so it is
//! opt-in: `--count` decodes each event topic fully and adds the event count, the span of
//! event times and the mean event rate.
//!
//! Event files (`.raw` EVT 3.0/2.0, `.dat`, AEDAT 4.0, Event Camera Dataset text) are opened
//! with `sources::open_event_file`: format, resolution and first event time by default, the
//! full count, span and rate with `--count`.
//!
//! Exit code: 0 when every file was read, 1 when one holds invalid data, 2 for I/O or usage
//! problems (unreadable file, unknown format); the highest one wins.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use serde::Serialize;

use rigcal::sources::SourceError;
use rigcal::sources::bag::{Bag, BagMessage, for_each_event_chunk, open_bag};
use rigcal::sources::dvs_event_array::DVS_EVENT_ARRAY_TYPE;
use rigcal::sources::event_packet::{EVENT_PACKET_TYPE, decode_event_packet};
use rigcal::sources::pcd::parse_pcd;
use rigcal::sources::pointcloud::PointCloud;
use rigcal::sources::pointcloud2::{POINTCLOUD2_TYPE, decode_pointcloud2_layout};
use rigcal::sources::{EventChunk, EventStream, kitti_bin, open_event_file, ply};

/// Arguments of `rigcal inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// Recordings: .mcap, .db3 or rosbag2 folders, .pcd, .ply, KITTI .bin, event files
    /// (.raw, .dat, .aedat4, `t x y p` text).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print one JSON array (one object per file) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Decode every event message to count events and measure rates (reads the whole file).
    #[arg(long)]
    pub count: bool,
}

/// What `inspect` found in one file.
#[derive(Debug, Serialize)]
pub struct FileReport {
    /// The path as given.
    pub path: String,
    /// Format name (`mcap`, `rosbag2 sqlite3`, `pcd binary_compressed`, `ply`, `kitti bin`).
    pub format: String,
    /// Bag-level facts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bag: Option<BagReport>,
    /// Point-cloud file facts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cloud: Option<CloudReport>,
    /// Event-file facts (.raw, .dat, AEDAT4, text).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub events: Option<EventFileReport>,
}

/// Facts about an event file.
#[derive(Debug, Serialize)]
pub struct EventFileReport {
    /// `[width, height]`, when the file states it.
    pub resolution: Option<[u16; 2]>,
    /// Time of the first event, ns.
    pub first_event_ns: Option<i64>,
    /// Events (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub events: Option<u64>,
    /// External-trigger events (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triggers: Option<u64>,
    /// First and last event time, ns (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub event_time_span_ns: Option<[i64; 2]>,
    /// Mean event rate, events per second (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub event_rate_hz: Option<f64>,
}

/// Facts about a bag.
#[derive(Debug, Serialize)]
pub struct BagReport {
    /// Total messages.
    pub messages: u64,
    /// First and last message log times, ns.
    pub time_span_ns: Option<[i64; 2]>,
    /// Duration in seconds.
    pub duration_s: Option<f64>,
    /// Topics.
    pub topics: Vec<TopicReport>,
}

/// Facts about one topic.
#[derive(Debug, Serialize)]
pub struct TopicReport {
    /// Topic name.
    pub topic: String,
    /// Message type.
    pub message_type: String,
    /// Messages on the topic.
    pub messages: Option<u64>,
    /// `[width, height]` of an event topic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution: Option<[u32; 2]>,
    /// Event payload encoding.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoding: Option<String>,
    /// Events (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub events: Option<u64>,
    /// First and last event time, ns (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub event_time_span_ns: Option<[i64; 2]>,
    /// Mean event rate, events per second (with `--count`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub event_rate_hz: Option<f64>,
    /// Point fields of a PointCloud2 topic (first message).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point_fields: Option<Vec<String>>,
    /// Points in the first message of a PointCloud2 topic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_per_message: Option<u64>,
}

/// Facts about a point-cloud file.
#[derive(Debug, Serialize)]
pub struct CloudReport {
    /// Points.
    pub points: u64,
    /// Points with finite x, y, z.
    pub finite_points: u64,
    /// `[width, height]`.
    pub organisation: [u32; 2],
    /// Fields as the file names them.
    pub fields: Vec<String>,
    /// Which source field gave per-point time.
    pub time_field: Option<String>,
}

/// Runs the command.
pub fn run(args: &InspectArgs) -> u8 {
    let mut code = 0u8;
    let mut reports = Vec::new();
    for f in &args.files {
        match inspect_file(f, args.count) {
            Ok(r) => {
                if !args.json {
                    print_text(&r);
                }
                reports.push(r);
            }
            Err(e) => {
                eprintln!("rigcal: {e}");
                code = code.max(exit_code(&e));
            }
        }
    }
    if args.json {
        match serde_json::to_string_pretty(&reports) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("rigcal: {e}");
                return 2;
            }
        }
    }
    code
}

fn exit_code(e: &SourceError) -> u8 {
    match e {
        SourceError::Io { .. } | SourceError::Unsupported { .. } => 2,
        _ => 1,
    }
}

fn kind_of(path: &Path) -> &'static str {
    if path.is_dir() {
        return "bag";
    }
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("mcap" | "db3") => "bag",
        Some("pcd") => "pcd",
        Some("ply") => "ply",
        Some("bin") => "kitti",
        _ => "events",
    }
}

/// Inspects one file.
pub fn inspect_file(path: &Path, count: bool) -> Result<FileReport, SourceError> {
    let shown = path.display().to_string();
    match kind_of(path) {
        "bag" => {
            let mut bag = open_bag(path)?;
            let b = inspect_bag(bag.as_mut(), count)?;
            Ok(FileReport {
                path: shown,
                format: bag.format().to_string(),
                bag: Some(b),
                cloud: None,
                events: None,
            })
        }
        "pcd" => {
            let bytes = std::fs::read(path).map_err(|e| SourceError::io(path, e))?;
            let (h, cloud) = parse_pcd(&bytes).map_err(|e| SourceError::corrupt(path, 0, e))?;
            Ok(FileReport {
                path: shown,
                format: format!("pcd {}", h.data.as_str()),
                bag: None,
                cloud: Some(cloud_report(&cloud)),
                events: None,
            })
        }
        "ply" => Ok(FileReport {
            path: shown,
            format: "ply".into(),
            bag: None,
            cloud: Some(cloud_report(&ply::read_ply(path)?)),
            events: None,
        }),
        "kitti" => Ok(FileReport {
            path: shown,
            format: "kitti bin".into(),
            bag: None,
            cloud: Some(cloud_report(&kitti_bin::read_kitti_bin(path)?)),
            events: None,
        }),
        _ => {
            let mut stream = match open_event_file(path) {
                Err(SourceError::Unsupported { .. }) => {
                    return Err(SourceError::Unsupported {
                        path: path.to_path_buf(),
                        what: "file type: expected .mcap, .db3 or a rosbag2 folder, .pcd, .ply, \
                               KITTI .bin, or an event file (.raw, .dat, AEDAT4, `t x y p` text)"
                            .into(),
                    });
                }
                r => r?,
            };
            let format = stream.format().to_string();
            let e = inspect_event_stream(stream.as_mut(), count)?;
            Ok(FileReport {
                path: shown,
                format,
                bag: None,
                cloud: None,
                events: Some(e),
            })
        }
    }
}

fn inspect_event_stream(
    s: &mut dyn EventStream,
    count: bool,
) -> Result<EventFileReport, SourceError> {
    let mut r = EventFileReport {
        resolution: s.resolution().map(|r| [r.width, r.height]),
        first_event_ns: None,
        events: None,
        triggers: None,
        event_time_span_ns: None,
        event_rate_hz: None,
    };
    let mut chunk = EventChunk::default();
    let (mut n, mut nt, mut lo, mut hi) = (0u64, 0u64, i64::MAX, i64::MIN);
    while s.read_chunk(&mut chunk)? {
        if r.first_event_ns.is_none() {
            r.first_event_ns = chunk.t_ns.first().copied();
        }
        if !count {
            if r.first_event_ns.is_some() {
                break;
            }
            continue;
        }
        n += chunk.len() as u64;
        nt += chunk.triggers.len() as u64;
        if let (Some(&a), Some(&b)) = (chunk.t_ns.first(), chunk.t_ns.last()) {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    if count {
        r.events = Some(n);
        r.triggers = Some(nt);
        if n > 0 {
            r.event_time_span_ns = Some([lo, hi]);
            if hi > lo {
                r.event_rate_hz = Some(n as f64 / ((hi - lo) as f64 * 1e-9));
            }
        }
    }
    Ok(r)
}

fn cloud_report(c: &PointCloud) -> CloudReport {
    CloudReport {
        points: c.len() as u64,
        finite_points: c.finite_count() as u64,
        organisation: [c.width, c.height],
        fields: c.source_fields.clone(),
        time_field: c.time_field.clone(),
    }
}

fn inspect_bag(bag: &mut dyn Bag, count: bool) -> Result<BagReport, SourceError> {
    let span = bag.time_span_ns();
    let topics_info = bag.topics().to_vec();
    let mut topics = Vec::new();
    for t in &topics_info {
        let mut r = TopicReport {
            topic: t.name.clone(),
            message_type: t.message_type.clone(),
            messages: t.message_count,
            resolution: None,
            encoding: None,
            events: None,
            event_time_span_ns: None,
            event_rate_hz: None,
            point_fields: None,
            points_per_message: None,
        };
        let is_events =
            t.message_type == EVENT_PACKET_TYPE || t.message_type == DVS_EVENT_ARRAY_TYPE;
        if t.message_count != Some(0) && (is_events || t.message_type == POINTCLOUD2_TYPE) {
            first_message_facts(bag, &t.name, &t.message_type, &mut r)?;
        }
        if is_events && count {
            let mut n = 0u64;
            let mut lo = i64::MAX;
            let mut hi = i64::MIN;
            for_each_event_chunk(bag, &t.name, None, &mut |_, c| {
                n += c.len() as u64;
                if let (Some(&a), Some(&b)) = (c.t_ns.first(), c.t_ns.last()) {
                    lo = lo.min(a);
                    hi = hi.max(b);
                }
                Ok(ControlFlow::Continue(()))
            })?;
            r.events = Some(n);
            if n > 0 {
                r.event_time_span_ns = Some([lo, hi]);
                if hi > lo {
                    r.event_rate_hz = Some(n as f64 / ((hi - lo) as f64 * 1e-9));
                }
            }
        }
        topics.push(r);
    }
    Ok(BagReport {
        messages: topics_info.iter().filter_map(|t| t.message_count).sum(),
        time_span_ns: span.map(|(a, b)| [a, b]),
        duration_s: span.map(|(a, b)| (b - a) as f64 * 1e-9),
        topics,
    })
}

fn first_message_facts(
    bag: &mut dyn Bag,
    topic: &str,
    ty: &str,
    r: &mut TopicReport,
) -> Result<(), SourceError> {
    let path = bag.path().to_path_buf();
    let bad = |index: u64, e: rigcal::sources::DecodeError| SourceError::Message {
        path: path.clone(),
        topic: topic.to_string(),
        index,
        what: e.to_string(),
    };
    bag.for_each_message(topic, &mut |m: BagMessage<'_>| {
        if ty == EVENT_PACKET_TYPE {
            let p = decode_event_packet(m.data).map_err(|e| bad(m.index, e))?;
            r.resolution = Some([p.width, p.height]);
            r.encoding = Some(p.encoding.to_string());
        } else if ty == DVS_EVENT_ARRAY_TYPE {
            let mut c = rigcal::sources::EventChunk::default();
            let (_, w, h) =
                rigcal::sources::dvs_event_array::decode_dvs_event_array(m.data, &mut c)
                    .map_err(|e| bad(m.index, e))?;
            r.resolution = Some([w, h]);
            r.encoding = Some("dvs_msgs".into());
        } else {
            let (l, _, _) = decode_pointcloud2_layout(m.data).map_err(|e| bad(m.index, e))?;
            r.point_fields = Some(l.fields.iter().map(|f| f.name.clone()).collect());
            r.points_per_message = Some(u64::from(l.width) * u64::from(l.height));
        }
        Ok(ControlFlow::Break(()))
    })
}

fn fmt_ns(t: i64) -> String {
    format!(
        "{}.{:09}",
        t.div_euclid(1_000_000_000),
        t.rem_euclid(1_000_000_000)
    )
}

fn print_text(r: &FileReport) {
    println!("{}: {}", r.path, r.format);
    if let Some(b) = &r.bag {
        match (b.time_span_ns, b.duration_s) {
            (Some([a, z]), Some(d)) => println!(
                "  {} messages, {d:.3} s ({} .. {})",
                b.messages,
                fmt_ns(a),
                fmt_ns(z)
            ),
            _ => println!("  {} messages", b.messages),
        }
        for t in &b.topics {
            let mut line = format!(
                "  {}  {}  {} msgs",
                t.topic,
                t.message_type,
                t.messages.map_or("?".into(), |n| n.to_string())
            );
            if let Some([w, h]) = t.resolution {
                line.push_str(&format!("  {w}x{h}"));
            }
            if let Some(e) = &t.encoding {
                line.push_str(&format!("  {e}"));
            }
            if let Some(n) = t.events {
                line.push_str(&format!("  {n} events"));
            }
            if let Some(rate) = t.event_rate_hz {
                line.push_str(&format!(" ({:.3} Mev/s)", rate * 1e-6));
            }
            if let Some(f) = &t.point_fields {
                line.push_str(&format!("  fields: {}", f.join(" ")));
            }
            if let Some(n) = t.points_per_message {
                line.push_str(&format!("  {n} points/msg"));
            }
            println!("{line}");
        }
    }
    if let Some(e) = &r.events {
        let mut parts = Vec::new();
        if let Some([w, h]) = e.resolution {
            parts.push(format!("{w}x{h}"));
        }
        if let Some(t) = e.first_event_ns {
            parts.push(format!("first event at {} s", fmt_ns(t)));
        }
        if let (Some(n), Some(nt)) = (e.events, e.triggers) {
            parts.push(format!("{n} events, {nt} triggers"));
        }
        if let Some([a, z]) = e.event_time_span_ns {
            let rate = e
                .event_rate_hz
                .map_or(String::new(), |r| format!(", {:.3} Mev/s", r * 1e-6));
            parts.push(format!("({} .. {} s{rate})", fmt_ns(a), fmt_ns(z)));
        }
        println!("  {}", parts.join("  "));
    }
    if let Some(c) = &r.cloud {
        println!(
            "  {} points ({} finite), {} x {}",
            c.points, c.finite_points, c.organisation[0], c.organisation[1]
        );
        let time = c
            .time_field
            .as_ref()
            .map_or(String::new(), |t| format!(" (per-point time: {t})"));
        println!("  fields: {}{time}", c.fields.join(" "));
    }
}
