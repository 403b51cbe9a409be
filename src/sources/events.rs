//! The event-stream abstraction every event decoder produces.
//!
//! Events arrive in chunks, struct-of-arrays, so that later stages can vectorise over one
//! field at a time. Timestamps are `i64` nanoseconds; pixels follow the OpenCV convention.
//!
//! [`EventStream`] is what every file reader implements; [`open_event_file`] sniffs the format.

use super::SourceError;

/// One external-trigger event (Prophesee EXT_TRIGGER, DAVIS special events).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TriggerEvent {
    /// Time in nanoseconds.
    pub t_ns: i64,
    /// Trigger channel id.
    pub id: u8,
    /// Edge: `true` for rising.
    pub polarity: bool,
}

/// A chunk of change-detection events, struct-of-arrays, plus the triggers in the same span.
///
/// Invariant: `x`, `y`, `t_ns` and `polarity` have the same length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EventChunk {
    /// Column, 0 = left.
    pub x: Vec<u16>,
    /// Row, 0 = top.
    pub y: Vec<u16>,
    /// Time in nanoseconds.
    pub t_ns: Vec<i64>,
    /// `true` for ON (brightness increase), `false` for OFF.
    pub polarity: Vec<bool>,
    /// External-trigger events, in time order.
    pub triggers: Vec<TriggerEvent>,
}

impl EventChunk {
    /// An empty chunk with room for `n` events.
    pub fn with_capacity(n: usize) -> Self {
        EventChunk {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            t_ns: Vec::with_capacity(n),
            polarity: Vec::with_capacity(n),
            triggers: Vec::new(),
        }
    }

    /// Number of change-detection events.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// Whether the chunk holds no change-detection events.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// Appends one event.
    #[inline]
    pub fn push(&mut self, x: u16, y: u16, t_ns: i64, polarity: bool) {
        self.x.push(x);
        self.y.push(y);
        self.t_ns.push(t_ns);
        self.polarity.push(polarity);
    }

    /// Appends all events and triggers of `other`.
    pub fn append(&mut self, other: &EventChunk) {
        self.x.extend_from_slice(&other.x);
        self.y.extend_from_slice(&other.y);
        self.t_ns.extend_from_slice(&other.t_ns);
        self.polarity.extend_from_slice(&other.polarity);
        self.triggers.extend_from_slice(&other.triggers);
    }

    /// Removes all events and triggers, keeping the allocations.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.t_ns.clear();
        self.polarity.clear();
        self.triggers.clear();
    }
}

/// Largest number of change-detection events an [`EventStream`] puts in one chunk.
///
/// Chunks stay bounded so that streaming a multi-gigabyte recording keeps memory flat
/// (≤ 1 M events ≈ 13 MB per chunk).
pub const MAX_CHUNK_EVENTS: usize = 1 << 20;

/// Sensor size in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Resolution {
    /// Number of columns; valid `x` are `0..width`.
    pub width: u16,
    /// Number of rows; valid `y` are `0..height`.
    pub height: u16,
}

impl std::fmt::Display for Resolution {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// The on-disk format of an event recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum EventFormat {
    /// Prophesee `.raw` with EVT 3.0 body (16-bit vectorised words).
    Evt3,
    /// Prophesee `.raw` with EVT 2.0 body (32-bit words).
    Evt2,
    /// Prophesee / Chronocam `.dat` (8-byte records).
    Dat,
    /// iniVation AEDAT 4.0 (FlatBuffer packets, LZ4 or zstd).
    Aedat4,
    /// Event Camera Dataset text, one `t x y p` line per event, `t` in seconds.
    EcdText,
    /// An event topic of a ROS 2 bag (MCAP or sqlite3): `EventPacket` or `dvs_msgs/EventArray`.
    Ros2Bag,
}

impl std::fmt::Display for EventFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EventFormat::Evt3 => "Prophesee RAW EVT 3.0",
            EventFormat::Evt2 => "Prophesee RAW EVT 2.0",
            EventFormat::Dat => "Prophesee DAT",
            EventFormat::Aedat4 => "iniVation AEDAT 4.0",
            EventFormat::EcdText => "Event Camera Dataset text",
            EventFormat::Ros2Bag => "ROS 2 bag event topic",
        })
    }
}

/// A recording of events read chunk by chunk, with seeking.
///
/// Every reader in [`crate::sources`] implements it; [`open_event_file`] picks the reader from
/// the file's content. Chunks hold at most [`MAX_CHUNK_EVENTS`] events and come in file order;
/// an empty chunk is never returned (`Ok(None)` marks the end).
pub trait EventStream: Send {
    /// The format of the underlying file.
    fn format(&self) -> EventFormat;

    /// The sensor resolution, when the file states it (`.raw` headers, AEDAT4 stream info,
    /// `.dat` geometry lines). Event Camera Dataset text carries none.
    fn resolution(&self) -> Option<Resolution>;

    /// The next chunk of events, or `None` at the end of the recording.
    fn next_chunk(&mut self) -> Result<Option<EventChunk>, SourceError>;

    /// Like [`next_chunk`](Self::next_chunk), but decodes into `out` (cleared first), reusing
    /// its allocations; returns `false` at the end. Streaming through this keeps memory flat.
    fn read_chunk(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        match self.next_chunk()? {
            Some(c) => {
                *out = c;
                Ok(true)
            }
            None => {
                out.clear();
                Ok(false)
            }
        }
    }

    /// Positions the stream so that the next chunk starts at the first event (in file order)
    /// with `t_ns ≥ t`. Triggers earlier than `t` are dropped as well.
    ///
    /// Readers keep an index of decoder states taken at block boundaries while they read, so a
    /// seek to a time already passed costs one block of decoding; a seek beyond the indexed
    /// part decodes forward from the last indexed block (it never restarts from the file start).
    fn seek(&mut self, t_ns: i64) -> Result<(), SourceError>;
}

/// Reads the rest of `stream` into one chunk (memory grows with the recording: for long
/// recordings iterate with [`EventStream::read_chunk`] instead).
pub fn read_all(stream: &mut dyn EventStream) -> Result<EventChunk, SourceError> {
    let mut all = EventChunk::default();
    let mut chunk = EventChunk::default();
    while stream.read_chunk(&mut chunk)? {
        all.append(&chunk);
    }
    Ok(all)
}

/// Opens an event recording, choosing the reader from the file's first bytes (and, for `%`
/// headers, the `.dat` / `.raw` extension and header keys).
///
/// | first bytes | format |
/// | --- | --- |
/// | `#!AER-DAT4.0` | AEDAT 4.0 |
/// | `%` header with `evt`, `format`, `geometry` or `plugin_name` keys, or `.raw` | `.raw`, EVT 3.0 or 2.0 by header |
/// | `%` header otherwise, or `.dat` | DAT |
/// | a `t x y p` line of numbers | Event Camera Dataset text |
///
/// ```no_run
/// use rigcal::sources::{EventChunk, open_event_file};
///
/// let mut stream = open_event_file("recording.raw")?;
/// println!("{} {:?}", stream.format(), stream.resolution());
/// stream.seek(2_000_000_000)?; // the first event at or after t = 2 s
/// let mut chunk = EventChunk::default();
/// while stream.read_chunk(&mut chunk)? {
///     // chunk.x, chunk.y, chunk.t_ns, chunk.polarity: at most MAX_CHUNK_EVENTS events
/// }
/// # Ok::<(), rigcal::sources::SourceError>(())
/// ```
pub fn open_event_file(
    path: impl AsRef<std::path::Path>,
) -> Result<Box<dyn EventStream>, SourceError> {
    let path = path.as_ref();
    let mut head = [0u8; 4096];
    let n = {
        let mut f = std::fs::File::open(path).map_err(|e| SourceError::io(path, e))?;
        read_full(&mut f, &mut head).map_err(|e| SourceError::io(path, e))?
    };
    let head = &head[..n];
    if head.starts_with(super::aedat4::AEDAT4_MAGIC) {
        return Ok(Box::new(super::aedat4::Aedat4Reader::open(path)?));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if head.first() == Some(&b'%') || ext.as_deref() == Some("raw") || ext.as_deref() == Some("dat")
    {
        let is_raw = match ext.as_deref() {
            Some("raw") => true,
            Some("dat") => false,
            _ => super::raw_header::looks_like_raw_header(head),
        };
        return if is_raw {
            Ok(Box::new(super::raw_file::RawFileReader::open(path)?))
        } else {
            Ok(Box::new(super::dat::DatReader::open(path)?))
        };
    }
    if super::ecd_text::looks_like_ecd_text(head) {
        return Ok(Box::new(super::ecd_text::EcdTextReader::open(path)?));
    }
    Err(SourceError::Unsupported {
        path: path.to_path_buf(),
        what: "event file format: expected a Prophesee .raw (EVT 2.0/3.0) or .dat, an AEDAT 4.0 \
               file (#!AER-DAT4.0) or Event Camera Dataset text (`t x y p` lines)"
            .into(),
    })
}

/// Opens `path` for reading and returns the file with its length in bytes.
pub(crate) fn open_with_len(path: &std::path::Path) -> Result<(std::fs::File, u64), SourceError> {
    let file = std::fs::File::open(path).map_err(|e| SourceError::io(path, e))?;
    let len = file.metadata().map_err(|e| SourceError::io(path, e))?.len();
    Ok((file, len))
}

/// Reads the first `min(len, max)` bytes of `file` (a header), fewer when the file ends early.
pub(crate) fn read_head(
    file: &mut std::fs::File,
    path: &std::path::Path,
    len: u64,
    max: usize,
) -> Result<Vec<u8>, SourceError> {
    let mut head = vec![0u8; usize::try_from(len).unwrap_or(usize::MAX).min(max)];
    let n = read_full(file, &mut head).map_err(|e| SourceError::io(path, e))?;
    head.truncate(n);
    Ok(head)
}

/// Reads into `buf` until it is full or the reader ends; returns the number of bytes read.
pub(crate) fn read_full(r: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}
