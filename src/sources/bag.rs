//! The common "messages by topic" interface of ROS 2 bags (MCAP and rosbag2 sqlite3), and the
//! typed readers on top of it: event topics (`EventPacket`, `dvs_msgs/EventArray`) as
//! [`EventChunk`]s, point-cloud topics (`PointCloud2`) as [`PointCloud`]s and image topics
//! (`sensor_msgs/msg/Image`) as [`ImageMessage`]s.
//!
//! A bag is opened with [`open_bag`] from a `.mcap` file, a `.db3` file, or a rosbag2 folder
//! (its `metadata.yaml` names the storage files; without it the single `.mcap`/`.db3` inside
//! is used). Messages are visited in a streaming callback — never loaded all at once — and a
//! visit can stop early ([`ControlFlow::Break`]). Asking for a topic that is not there gives
//! [`SourceError::TopicNotFound`] listing every topic with its type.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use super::dvs_event_array::{DVS_EVENT_ARRAY_TYPE, decode_dvs_event_array};
use super::error::{DecodeError, SourceError};
use super::event_packet::{
    EVENT_PACKET_TYPE, EventPacket, EventPacketDecoder, decode_event_packet,
};
use super::events::EventChunk;
use super::image_msg::{IMAGE_TYPE, ImageMessage, decode_image};
use super::pointcloud::PointCloud;
use super::pointcloud2::{POINTCLOUD2_TYPE, decode_pointcloud2};

/// A topic of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name (`/event_camera/events`).
    pub name: String,
    /// ROS 2 message type (`event_camera_msgs/msg/EventPacket`).
    pub message_type: String,
    /// Serialisation (`cdr`).
    pub serialization: String,
    /// Number of messages, when the bag records it (MCAP statistics, sqlite count).
    pub message_count: Option<u64>,
}

impl TopicInfo {
    /// `name (type)`, as error messages list topics.
    pub fn describe(&self) -> String {
        format!("{} ({})", self.name, self.message_type)
    }
}

/// One message as a bag hands it out.
#[derive(Clone, Copy, Debug)]
pub struct BagMessage<'a> {
    /// Index of the message within its topic, from 0.
    pub index: u64,
    /// Recording time in ns (rosbag2 `timestamp`, MCAP `log_time`).
    pub log_time_ns: i64,
    /// The serialised message (CDR).
    pub data: &'a [u8],
}

/// A visitor of messages: returns `Break` to stop early.
pub type MessageVisitor<'v> =
    dyn FnMut(BagMessage<'_>) -> Result<ControlFlow<()>, SourceError> + 'v;

/// A ROS 2 bag.
pub trait Bag: std::fmt::Debug {
    /// The file the bag was opened from.
    fn path(&self) -> &Path;
    /// `mcap` or `rosbag2 sqlite3`.
    fn format(&self) -> &'static str;
    /// Topics with types and counts.
    fn topics(&self) -> &[TopicInfo];
    /// First and last message log times in ns, when known.
    fn time_span_ns(&self) -> Option<(i64, i64)>;
    /// Visits the messages of `topic` in recording order.
    fn for_each_message(
        &mut self,
        topic: &str,
        f: &mut MessageVisitor<'_>,
    ) -> Result<(), SourceError>;

    /// The topic, or [`SourceError::TopicNotFound`] listing those present.
    fn topic(&self, topic: &str) -> Result<&TopicInfo, SourceError> {
        self.topics()
            .iter()
            .find(|t| t.name == topic)
            .ok_or_else(|| SourceError::TopicNotFound {
                path: self.path().to_path_buf(),
                topic: topic.to_string(),
                available: self.topics().iter().map(TopicInfo::describe).collect(),
            })
    }
}

/// Opens a bag: a `.mcap` file, a `.db3` file, or a rosbag2 folder.
pub fn open_bag(path: impl AsRef<Path>) -> Result<Box<dyn Bag>, SourceError> {
    let path = path.as_ref();
    let file = if path.is_dir() {
        storage_file_in(path)?
    } else {
        path.to_path_buf()
    };
    match file.extension().and_then(|e| e.to_str()) {
        Some("mcap") => Ok(Box::new(super::mcap_bag::McapBag::open(&file)?)),
        Some("db3") => Ok(Box::new(super::rosbag2_db3::Db3Bag::open(&file)?)),
        _ => {
            // Sniff the magic: MCAP files start with 0x89 "MCAP", sqlite with "SQLite format 3".
            use std::io::Read;
            let mut head = [0u8; 16];
            let n = std::fs::File::open(&file)
                .and_then(|mut f| f.read(&mut head))
                .map_err(|e| SourceError::io(&file, e))?;
            if head[..n].starts_with(b"\x89MCAP") {
                Ok(Box::new(super::mcap_bag::McapBag::open(&file)?))
            } else if head[..n].starts_with(b"SQLite format 3") {
                Ok(Box::new(super::rosbag2_db3::Db3Bag::open(&file)?))
            } else {
                Err(SourceError::Unsupported {
                    path: file,
                    what: "bag format: expected an MCAP file (magic 89 4D 43 41 50), a rosbag2 sqlite3 .db3 file or a rosbag2 folder".into(),
                })
            }
        }
    }
}

/// The storage file of a rosbag2 folder: the first `relative_file_paths` entry of
/// `metadata.yaml` (read as plain lines, no YAML dependency), else the only `.mcap`/`.db3`.
fn storage_file_in(dir: &Path) -> Result<PathBuf, SourceError> {
    let meta = dir.join("metadata.yaml");
    if let Ok(text) = std::fs::read_to_string(&meta) {
        let mut in_list = false;
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("relative_file_paths:") {
                in_list = true;
                continue;
            }
            if in_list {
                if let Some(rest) = t.strip_prefix("- ") {
                    let f = dir.join(rest.trim().trim_matches('"'));
                    if f.is_file() {
                        return Ok(f);
                    }
                } else {
                    break;
                }
            }
        }
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| SourceError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3")))
        .collect();
    found.sort();
    found
        .into_iter()
        .next()
        .ok_or_else(|| SourceError::Unsupported {
            path: dir.to_path_buf(),
            what: "rosbag2 folder: no metadata.yaml storage file and no .mcap or .db3 file inside"
                .into(),
        })
}

fn message_error(path: &Path, topic: &str, index: u64, e: DecodeError) -> SourceError {
    SourceError::Message {
        path: path.to_path_buf(),
        topic: topic.to_string(),
        index,
        what: e.to_string(),
    }
}

/// A visitor of decoded event messages: returns `Break` to stop early.
pub type EventVisitor<'v> =
    dyn FnMut(&EventMessageInfo, &EventChunk) -> Result<ControlFlow<()>, SourceError> + 'v;

/// Metadata of one decoded event message, handed to [`for_each_event_chunk`]'s callback.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventMessageInfo {
    /// Message index within the topic.
    pub index: u64,
    /// Recording time in ns.
    pub log_time_ns: i64,
    /// Header stamp in ns.
    pub stamp_ns: i64,
    /// Sensor width.
    pub width: u32,
    /// Sensor height.
    pub height: u32,
    /// Payload encoding (`evt3`, `libcaer`, `libcaer_cmp`, or `dvs_msgs` for EventArray).
    pub encoding: String,
}

/// Decodes an event topic (`event_camera_msgs/msg/EventPacket` or `dvs_msgs/msg/EventArray`)
/// message by message; `f` gets each message's events in a reused chunk. With
/// `until_ns = Some(t)`, each packet is decoded only up to its first event at or after `t`
/// (the `decodeUntil` semantics of `event_camera_codecs`), and the visit stops after the
/// first packet that was cut.
pub fn for_each_event_chunk(
    bag: &mut dyn Bag,
    topic: &str,
    until_ns: Option<i64>,
    f: &mut EventVisitor<'_>,
) -> Result<(), SourceError> {
    let ty = bag.topic(topic)?.message_type.clone();
    let path = bag.path().to_path_buf();
    let mut chunk = EventChunk::default();
    if ty == EVENT_PACKET_TYPE {
        let mut dec: Option<EventPacketDecoder> = None;
        bag.for_each_message(topic, &mut |m: BagMessage<'_>| {
            let p: EventPacket<'_> =
                decode_event_packet(m.data).map_err(|e| message_error(&path, topic, m.index, e))?;
            let d = match &mut dec {
                Some(d) => d,
                None => dec.insert(
                    EventPacketDecoder::new(p.encoding, p.width, p.height).map_err(|what| {
                        SourceError::Unsupported {
                            path: path.clone(),
                            what: format!("topic `{topic}` message {}: {what}", m.index),
                        }
                    })?,
                ),
            };
            if Some(d.encoding()) != super::event_packet::PacketEncoding::parse(p.encoding) {
                return Err(SourceError::Message {
                    path: path.clone(),
                    topic: topic.to_string(),
                    index: m.index,
                    what: format!("encoding changed to `{}` within the topic", p.encoding),
                });
            }
            chunk.clear();
            let payload_off = (p.events.as_ptr() as usize - m.data.as_ptr() as usize) as u64;
            let whole = d
                .decode_until(&p, until_ns.unwrap_or(i64::MAX), &mut chunk)
                .map_err(|e| {
                    message_error(
                        &path,
                        topic,
                        m.index,
                        DecodeError::new(
                            payload_off + e.offset,
                            format!("{} payload: {}", p.encoding, e.what),
                        ),
                    )
                })?;
            let info = EventMessageInfo {
                index: m.index,
                log_time_ns: m.log_time_ns,
                stamp_ns: p.header.stamp_ns,
                width: p.width,
                height: p.height,
                encoding: p.encoding.to_string(),
            };
            let flow = f(&info, &chunk)?;
            Ok(if whole { flow } else { ControlFlow::Break(()) })
        })
    } else if ty == DVS_EVENT_ARRAY_TYPE {
        bag.for_each_message(topic, &mut |m: BagMessage<'_>| {
            chunk.clear();
            let (header, width, height) = decode_dvs_event_array(m.data, &mut chunk)
                .map_err(|e| message_error(&path, topic, m.index, e))?;
            let cut = until_ns.and_then(|u| chunk.t_ns.iter().position(|&t| t >= u));
            if let Some(c) = cut {
                chunk.x.truncate(c);
                chunk.y.truncate(c);
                chunk.t_ns.truncate(c);
                chunk.polarity.truncate(c);
            }
            let info = EventMessageInfo {
                index: m.index,
                log_time_ns: m.log_time_ns,
                stamp_ns: header.stamp_ns,
                width,
                height,
                encoding: "dvs_msgs".into(),
            };
            let flow = f(&info, &chunk)?;
            Ok(if cut.is_none() {
                flow
            } else {
                ControlFlow::Break(())
            })
        })
    } else {
        Err(SourceError::Unsupported {
            path,
            what: format!(
                "topic `{topic}` has type {ty}; event topics must be {EVENT_PACKET_TYPE} or {DVS_EVENT_ARRAY_TYPE}"
            ),
        })
    }
}

/// Decodes a `sensor_msgs/msg/PointCloud2` topic message by message.
pub fn for_each_pointcloud(
    bag: &mut dyn Bag,
    topic: &str,
    f: &mut dyn FnMut(u64, PointCloud) -> Result<ControlFlow<()>, SourceError>,
) -> Result<(), SourceError> {
    let ty = bag.topic(topic)?.message_type.clone();
    let path = bag.path().to_path_buf();
    if ty != POINTCLOUD2_TYPE {
        return Err(SourceError::Unsupported {
            path,
            what: format!(
                "topic `{topic}` has type {ty}; point-cloud topics must be {POINTCLOUD2_TYPE}"
            ),
        });
    }
    bag.for_each_message(topic, &mut |m: BagMessage<'_>| {
        let c = decode_pointcloud2(m.data).map_err(|e| message_error(&path, topic, m.index, e))?;
        f(m.index, c)
    })
}

/// A visitor of decoded image messages (`index`, image): returns `Break` to stop early.
pub type ImageVisitor<'v> =
    dyn FnMut(u64, &ImageMessage<'_>) -> Result<ControlFlow<()>, SourceError> + 'v;

/// Decodes a `sensor_msgs/msg/Image` topic message by message: `f(index, image)` with the
/// image borrowing the message's bytes (convert with [`ImageMessage::to_gray`]).
pub fn for_each_image(
    bag: &mut dyn Bag,
    topic: &str,
    f: &mut ImageVisitor<'_>,
) -> Result<(), SourceError> {
    let ty = bag.topic(topic)?.message_type.clone();
    let path = bag.path().to_path_buf();
    if ty != IMAGE_TYPE {
        return Err(SourceError::Unsupported {
            path,
            what: format!("topic `{topic}` has type {ty}; image topics must be {IMAGE_TYPE}"),
        });
    }
    bag.for_each_message(topic, &mut |m: BagMessage<'_>| {
        let img = decode_image(m.data).map_err(|e| message_error(&path, topic, m.index, e))?;
        f(m.index, &img)
    })
}
