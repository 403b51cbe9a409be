//! An event topic of a ROS 2 bag as an [`EventStream`]: chunked pull iteration and seeking,
//! like the `.raw` / `.dat` / AEDAT4 readers, so a rig's `source = { mcap = …, topic = … }`
//! is read through the same interface as an event file.
//!
//! One block is one message (`EventPacket` or `dvs_msgs/EventArray`). The block index of
//! [`IndexedStream`] records, per message, its ordinal and the payload decoder's state before
//! it (EVT3 time base, libcaer_cmp address state), so a seek resumes decoding at the right
//! message with the right state and never decodes the events before it again. Resuming at a
//! message re-opens the storage at that message: for sqlite an `OFFSET` query, for MCAP a
//! streaming pass that skips (reads, but does not decode) the earlier messages.
//!
//! Messages stream in storage order: `(timestamp, id)` for sqlite, file order for MCAP (which
//! is log-time order for files rosbag2 writes). A message whose events exceed
//! [`MAX_CHUNK_EVENTS`](super::events::MAX_CHUNK_EVENTS) becomes one larger chunk.

use std::collections::VecDeque;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags};

use super::bag::open_bag;
use super::dvs_event_array::{DVS_EVENT_ARRAY_TYPE, decode_dvs_event_array};
use super::error::{DecodeError, SourceError};
use super::event_packet::{
    EVENT_PACKET_TYPE, EventPacketDecoder, PacketEncoding, decode_event_packet,
};
use super::events::{EventChunk, EventFormat, EventStream, Resolution};
use super::mcap_bag::MAX_RECORD_BYTES;
use super::seek_index::{BlockSource, IndexedStream};

/// Opens `topic` of the bag at `path` (`.mcap`, `.db3` or a rosbag2 folder) as an event
/// stream. The topic must be `event_camera_msgs/msg/EventPacket` (evt3, libcaer,
/// libcaer_cmp) or `dvs_msgs/msg/EventArray`; a missing topic lists those present.
pub fn open_bag_event_stream(
    path: impl AsRef<Path>,
    topic: &str,
) -> Result<Box<dyn EventStream>, SourceError> {
    let bag = open_bag(path.as_ref())?;
    let info = bag.topic(topic)?.clone();
    let file = bag.path().to_path_buf();
    let is_dvs = match info.message_type.as_str() {
        EVENT_PACKET_TYPE => false,
        DVS_EVENT_ARRAY_TYPE => true,
        other => {
            return Err(SourceError::Unsupported {
                path: file,
                what: format!(
                    "topic `{topic}` has type {other}; event topics must be {EVENT_PACKET_TYPE} or {DVS_EVENT_ARRAY_TYPE}"
                ),
            });
        }
    };
    let storage = if bag.format() == "mcap" {
        Storage::Mcap
    } else {
        Storage::Db3
    };
    drop(bag);
    let mut src = BagTopicSource {
        path: file,
        topic: topic.to_string(),
        storage,
        is_dvs,
        cursor: None,
        ordinal: 0,
        decoder: None,
        resolution: None,
    };
    src.open_cursor(0)?;
    src.peek_resolution()?;
    Ok(Box::new(IndexedStream::new(src)))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Storage {
    Mcap,
    Db3,
}

/// A pull cursor over the messages of one topic.
enum Cursor {
    Mcap(Box<mcap::io::MessageReader<BufReader<File>>>),
    Db3 {
        conn: Box<Connection>,
        topic_id: i64,
        offset: u64,
        page: VecDeque<Vec<u8>>,
        done: bool,
    },
}

/// Messages fetched per sqlite query.
const DB3_PAGE: u64 = 32;

struct BagTopicSource {
    path: PathBuf,
    topic: String,
    storage: Storage,
    is_dvs: bool,
    cursor: Option<Cursor>,
    /// Ordinal of the next message the cursor yields.
    ordinal: u64,
    decoder: Option<EventPacketDecoder>,
    resolution: Option<Resolution>,
}

impl BagTopicSource {
    fn msg_err(&self, index: u64, e: DecodeError) -> SourceError {
        SourceError::Message {
            path: self.path.clone(),
            topic: self.topic.clone(),
            index,
            what: e.to_string(),
        }
    }

    /// Opens a cursor positioned at message `start` of the topic.
    fn open_cursor(&mut self, start: u64) -> Result<(), SourceError> {
        let cursor = match self.storage {
            Storage::Mcap => {
                let f = File::open(&self.path).map_err(|e| SourceError::io(&self.path, e))?;
                let opts = mcap::sans_io::LinearReaderOptions::default()
                    .with_record_length_limit(MAX_RECORD_BYTES);
                Cursor::Mcap(Box::new(mcap::io::MessageReader::new_with_options(
                    BufReader::with_capacity(1 << 20, f),
                    opts,
                )))
            }
            Storage::Db3 => {
                let sql = |e: rusqlite::Error| SourceError::Corrupt {
                    path: self.path.clone(),
                    offset: 0,
                    what: format!("rosbag2 sqlite3: {e}"),
                };
                let conn = Connection::open_with_flags(
                    &self.path,
                    OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
                )
                .map_err(sql)?;
                let topic_id: i64 = conn
                    .query_row(
                        "SELECT id FROM topics WHERE name = ?1",
                        [&self.topic],
                        |r| r.get(0),
                    )
                    .map_err(sql)?;
                Cursor::Db3 {
                    conn: Box::new(conn),
                    topic_id,
                    offset: start,
                    page: VecDeque::new(),
                    done: false,
                }
            }
        };
        self.cursor = Some(cursor);
        self.ordinal = 0;
        if self.storage == Storage::Db3 {
            self.ordinal = start;
        }
        while self.ordinal < start {
            if self.next_message()?.is_none() {
                break;
            }
        }
        Ok(())
    }

    /// The next message of the topic, or `None` at the end.
    fn next_message(&mut self) -> Result<Option<Vec<u8>>, SourceError> {
        let index = self.ordinal;
        let path = self.path.clone();
        let topic = self.topic.clone();
        let bad = |what: String| SourceError::Message {
            path: path.clone(),
            topic: topic.clone(),
            index,
            what,
        };
        let msg = match self
            .cursor
            .as_mut()
            .expect("a cursor is opened before reading")
        {
            Cursor::Mcap(r) => loop {
                match r.next() {
                    None => break None,
                    Some(Err(e)) => {
                        return Err(bad(format!("invalid MCAP record before this message: {e}")));
                    }
                    Some(Ok(m)) if m.channel.topic == topic => break Some(m.data.into_owned()),
                    Some(Ok(_)) => {}
                }
            },
            Cursor::Db3 {
                conn,
                topic_id,
                offset,
                page,
                done,
            } => {
                if page.is_empty() && !*done {
                    let mut st = conn
                        .prepare_cached(
                            "SELECT data FROM messages WHERE topic_id = ?1 ORDER BY timestamp, id LIMIT ?2 OFFSET ?3",
                        )
                        .map_err(|e| bad(format!("sqlite: {e}")))?;
                    let rows = st
                        .query_map(
                            rusqlite::params![*topic_id, DB3_PAGE as i64, *offset as i64],
                            |r| r.get::<_, Vec<u8>>(0),
                        )
                        .map_err(|e| bad(format!("sqlite: {e}")))?;
                    for r in rows {
                        page.push_back(r.map_err(|e| bad(format!("sqlite: {e}")))?);
                    }
                    *offset += page.len() as u64;
                    *done = (page.len() as u64) < DB3_PAGE;
                }
                page.pop_front()
            }
        };
        if msg.is_some() {
            self.ordinal += 1;
        }
        Ok(msg)
    }

    /// Reads the first message for the resolution, then rewinds.
    fn peek_resolution(&mut self) -> Result<(), SourceError> {
        if let Some(m) = self.next_message()? {
            let (w, h) = if self.is_dvs {
                let mut scratch = EventChunk::default();
                let (_, w, h) =
                    decode_dvs_event_array(&m, &mut scratch).map_err(|e| self.msg_err(0, e))?;
                (w, h)
            } else {
                let p = decode_event_packet(&m).map_err(|e| self.msg_err(0, e))?;
                (p.width, p.height)
            };
            if let (Ok(width), Ok(height)) = (u16::try_from(w), u16::try_from(h)) {
                self.resolution = Some(Resolution { width, height });
            }
        }
        self.open_cursor(0)
    }
}

impl BlockSource for BagTopicSource {
    type State = Option<EventPacketDecoder>;

    fn format(&self) -> EventFormat {
        EventFormat::Ros2Bag
    }

    fn resolution(&self) -> Option<Resolution> {
        self.resolution
    }

    fn position(&self) -> u64 {
        self.ordinal
    }

    fn state(&self) -> Self::State {
        self.decoder.clone()
    }

    fn restore(&mut self, position: u64, state: &Self::State) -> Result<(), SourceError> {
        if position != self.ordinal {
            self.open_cursor(position)?;
        }
        self.decoder = state.clone();
        Ok(())
    }

    fn decode_block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        let index = self.ordinal;
        let Some(m) = self.next_message()? else {
            return Ok(false);
        };
        if self.is_dvs {
            decode_dvs_event_array(&m, out).map_err(|e| self.msg_err(index, e))?;
            return Ok(true);
        }
        let p = decode_event_packet(&m).map_err(|e| self.msg_err(index, e))?;
        if self.decoder.is_none() {
            let d = EventPacketDecoder::new(p.encoding, p.width, p.height).map_err(|what| {
                SourceError::Unsupported {
                    path: self.path.clone(),
                    what: format!("topic `{}` message {index}: {what}", self.topic),
                }
            })?;
            self.decoder = Some(d);
        }
        let d = self.decoder.as_mut().expect("decoder created above");
        if Some(d.encoding()) != PacketEncoding::parse(p.encoding) {
            return Err(self.msg_err(
                index,
                DecodeError::new(
                    0,
                    format!("encoding changed to `{}` within the topic", p.encoding),
                ),
            ));
        }
        let payload_off = (p.events.as_ptr() as usize - m.as_ptr() as usize) as u64;
        let r = d.decode(&p, out);
        r.map_err(|e| {
            self.msg_err(
                index,
                DecodeError::new(
                    payload_off + e.offset,
                    format!("{} payload: {}", p.encoding, e.what),
                ),
            )
        })?;
        Ok(true)
    }
}
