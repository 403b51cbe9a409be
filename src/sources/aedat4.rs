//! iniVation AEDAT 4.0: an IOHeader FlatBuffer, then compressed FlatBuffer packets.
//!
//! Layout: `#!AER-DAT4.0\r\n`, an `i32` size and the IOHeader FlatBuffer (compression,
//! data-table position, and an XML description of the streams), then packets until the
//! data table (or the end of the file). Each packet is `i32 stream id`, `i32 size` and `size`
//! bytes, compressed as the header says (none, LZ4 frame, zstd). The decompressed bytes are a
//! size-prefixed FlatBuffer; for an `EVTS` stream its root table holds a vector of 16-byte
//! `Event` structs (`i64 t_µs`, `i16 x`, `i16 y`, `u8 polarity`, padding). IMU (`IMUS`) and
//! trigger (`TRIG`) packets are counted and skipped.
//!
//! The FlatBuffers are read by hand with every offset checked — only the few fields needed —
//! rather than through generated code. Packets are bounded: at most 64 MiB compressed and
//! 16 MiB (1 M events) decompressed, checked before anything is allocated.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::events::{
    EventChunk, EventFormat, EventStream, MAX_CHUNK_EVENTS, Resolution, open_with_len, read_full,
};
use super::seek_index::{BlockSource, IndexedStream};
use super::{DecodeError, SourceError};

/// The first bytes of every AEDAT 4.0 file.
pub const AEDAT4_MAGIC: &[u8] = b"#!AER-DAT4.0\r\n";

/// Largest compressed packet accepted.
const MAX_PACKET_BYTES: u64 = 64 << 20;
/// Largest decompressed packet accepted: 1 M events of 16 bytes, plus FlatBuffer overhead.
const MAX_PACKET_DECOMPRESSED: u64 = (MAX_CHUNK_EVENTS as u64) * 16 + 4096;
/// Largest IOHeader accepted.
const MAX_IO_HEADER_BYTES: u64 = 16 << 20;

/// Packet compression named by the IOHeader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// Stored as is.
    None,
    /// LZ4 frame format (`LZ4` and `LZ4_HIGH`).
    Lz4,
    /// Zstandard frame (`ZSTD` and `ZSTD_HIGH`).
    Zstd,
}

/// One stream described in the IOHeader's XML.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Aedat4Stream {
    /// The stream id that packets carry.
    pub id: i32,
    /// Four-letter type: `EVTS`, `IMUS`, `TRIG`, `FRME`, ….
    pub type_identifier: String,
    /// Sensor size, for event and frame streams.
    pub resolution: Option<Resolution>,
}

/// A little-endian FlatBuffer view with checked reads.
struct Fb<'a> {
    buf: &'a [u8],
}

impl<'a> Fb<'a> {
    fn u16(&self, at: usize) -> Option<u16> {
        Some(u16::from_le_bytes(
            self.buf.get(at..at + 2)?.try_into().ok()?,
        ))
    }
    fn u32(&self, at: usize) -> Option<u32> {
        Some(u32::from_le_bytes(
            self.buf.get(at..at + 4)?.try_into().ok()?,
        ))
    }
    fn i64(&self, at: usize) -> Option<i64> {
        Some(i64::from_le_bytes(
            self.buf.get(at..at + 8)?.try_into().ok()?,
        ))
    }
    /// Position of the root table.
    fn root(&self) -> Option<usize> {
        self.u32(0).map(|o| o as usize)
    }
    /// Absolute position of field `index` of the table at `table`, if present.
    fn field(&self, table: usize, index: usize) -> Option<usize> {
        let soffset = self.u32(table)? as i32 as i64;
        let vtable = usize::try_from(table as i64 - soffset).ok()?;
        let vsize = self.u16(vtable)? as usize;
        let slot = 4 + 2 * index;
        if slot + 2 > vsize {
            return None;
        }
        match self.u16(vtable + slot)? {
            0 => None,
            off => Some(table + off as usize),
        }
    }
    /// The `(start, length)` of the vector or string referenced at `at`.
    fn vector(&self, at: usize) -> Option<(usize, usize)> {
        let v = at.checked_add(self.u32(at)? as usize)?;
        let len = self.u32(v)? as usize;
        Some((v + 4, len))
    }
}

/// What the IOHeader says.
#[derive(Clone, Debug)]
pub struct Aedat4Header {
    /// Packet compression.
    pub compression: Compression,
    /// Byte offset of the file data table, which ends the packets (`None` if unknown).
    pub data_table_position: Option<u64>,
    /// Streams in the file.
    pub streams: Vec<Aedat4Stream>,
    /// Byte offset of the first packet.
    pub first_packet: u64,
}

/// Parses the IOHeader FlatBuffer `fb` (without its size prefix), which starts at file offset
/// `base`.
fn parse_io_header(fb: &[u8], base: u64) -> Result<Aedat4Header, DecodeError> {
    let f = Fb { buf: fb };
    let bad = |what: &str| DecodeError::new(base, format!("IOHeader FlatBuffer: {what}"));
    let root = f.root().ok_or_else(|| bad("too short for a root offset"))?;
    let compression = match f.field(root, 0) {
        None => 0,
        Some(at) => f
            .u32(at)
            .ok_or_else(|| bad("compression field out of bounds"))?,
    };
    let compression = match compression {
        0 => Compression::None,
        1 | 2 => Compression::Lz4,
        3 | 4 => Compression::Zstd,
        c => return Err(bad(&format!("unknown compression {c}; expected 0–4"))),
    };
    let data_table_position = match f.field(root, 1) {
        None => None,
        Some(at) => {
            let p = f
                .i64(at)
                .ok_or_else(|| bad("dataTablePosition out of bounds"))?;
            u64::try_from(p).ok()
        }
    };
    let xml = match f.field(root, 2) {
        None => "",
        Some(at) => {
            let (s, n) = f
                .vector(at)
                .ok_or_else(|| bad("infoNode string out of bounds"))?;
            let bytes = fb
                .get(s..s.saturating_add(n))
                .ok_or_else(|| bad("infoNode string runs past the header"))?;
            std::str::from_utf8(bytes).map_err(|_| bad("infoNode is not UTF-8"))?
        }
    };
    Ok(Aedat4Header {
        compression,
        data_table_position,
        streams: parse_streams(xml),
        first_packet: 0,
    })
}

/// Reads the streams from the IOHeader XML: each `<node name="N">` with a numeric name is a
/// stream; its attributes `typeIdentifier`, `sizeX`, `sizeY` follow it.
fn parse_streams(xml: &str) -> Vec<Aedat4Stream> {
    let mut starts = Vec::new();
    let mut from = 0;
    while let Some(p) = xml[from..].find("<node name=\"") {
        let at = from + p + "<node name=\"".len();
        let name_end = xml[at..].find('"').map_or(xml.len(), |e| at + e);
        if let Ok(id) = xml[at..name_end].parse::<i32>() {
            starts.push((id, at));
        }
        from = at;
    }
    let attr = |seg: &str, key: &str| -> Option<String> {
        let k = format!("<attr key=\"{key}\"");
        let p = seg.find(&k)?;
        let gt = seg[p..].find('>')? + p + 1;
        let end = seg[gt..].find('<')? + gt;
        Some(seg[gt..end].trim().to_string())
    };
    starts
        .iter()
        .enumerate()
        .map(|(i, &(id, at))| {
            let end = starts.get(i + 1).map_or(xml.len(), |s| s.1);
            let seg = &xml[at..end];
            let dim = |k| attr(seg, k).and_then(|v| v.parse::<u16>().ok());
            Aedat4Stream {
                id,
                type_identifier: attr(seg, "typeIdentifier").unwrap_or_default(),
                resolution: match (dim("sizeX"), dim("sizeY")) {
                    (Some(width), Some(height)) => Some(Resolution { width, height }),
                    _ => None,
                },
            }
        })
        .collect()
}

/// Decodes a decompressed `EVTS` packet (a size-prefixed EventPacket FlatBuffer), appending
/// to `out`. `resolution` bounds the coordinates.
pub fn decode_event_packet(
    fb: &[u8],
    resolution: Option<Resolution>,
    out: &mut EventChunk,
) -> Result<(), DecodeError> {
    let (elements, n) = packet_elements(fb, 16)?;
    if n > MAX_CHUNK_EVENTS {
        return Err(DecodeError::new(
            0,
            format!(
                "event packet holds {n} events; rigcal reads packets of at most {MAX_CHUNK_EVENTS}"
            ),
        ));
    }
    let (w, h) = resolution.map_or((i16::MAX as i32 + 1, i16::MAX as i32 + 1), |r| {
        (r.width as i32, r.height as i32)
    });
    out.x.reserve(n);
    out.y.reserve(n);
    out.t_ns.reserve(n);
    out.polarity.reserve(n);
    let body = &fb[elements..elements + 16 * n];
    for (i, e) in body.chunks_exact(16).enumerate() {
        let t = i64::from_le_bytes(e[0..8].try_into().expect("chunks_exact(16) gives 16 bytes"));
        let x = i16::from_le_bytes([e[8], e[9]]) as i32;
        let y = i16::from_le_bytes([e[10], e[11]]) as i32;
        let at = (elements + 16 * i) as u64;
        if !(0..w).contains(&x) || !(0..h).contains(&y) {
            return Err(DecodeError::new(
                at,
                format!("AEDAT4 event at x {x}, y {y} is outside the {w}x{h} sensor of the stream"),
            ));
        }
        let t_ns = t.checked_mul(1000).ok_or_else(|| {
            DecodeError::new(
                at,
                format!("AEDAT4 event time {t} µs overflows i64 nanoseconds"),
            )
        })?;
        out.push(x as u16, y as u16, t_ns, e[12] != 0);
    }
    Ok(())
}

/// Position and number of the `elements` of a size-prefixed packet FlatBuffer whose vector
/// holds structs of `stride` bytes.
fn packet_elements(fb: &[u8], stride: usize) -> Result<(usize, usize), DecodeError> {
    let bad = |what: String| DecodeError::new(0, format!("packet FlatBuffer: {what}"));
    // Size-prefixed: u32 size, then the buffer (root offset relative to it).
    let f = Fb { buf: fb };
    let size = f.u32(0).ok_or_else(|| bad("shorter than 4 bytes".into()))? as usize;
    if size + 4 != fb.len() {
        return Err(bad(format!(
            "size prefix {size} does not match the {} decompressed bytes",
            fb.len().saturating_sub(4)
        )));
    }
    let inner = Fb { buf: &fb[4..] };
    let root = inner.root().ok_or_else(|| bad("no root offset".into()))?;
    let Some(at) = inner.field(root, 0) else {
        return Ok((4, 0));
    };
    let (start, n) = inner
        .vector(at)
        .ok_or_else(|| bad("elements vector offset out of bounds".into()))?;
    if n.checked_mul(stride)
        .and_then(|b| b.checked_add(start))
        .is_none_or(|end| end > inner.buf.len())
    {
        return Err(bad(format!(
            "elements vector claims {n} elements of {stride} bytes, beyond the packet"
        )));
    }
    Ok((start + 4, n))
}

struct Aedat4Source {
    path: PathBuf,
    file: File,
    header: Aedat4Header,
    events_stream: Option<i32>,
    resolution: Option<Resolution>,
    end: u64,
    position: u64,
    /// Packets before this offset have been counted already.
    counted_until: u64,
    counts: Aedat4Counts,
    compressed: Vec<u8>,
    decompressed: Vec<u8>,
}

/// Packet and sample counts of an AEDAT 4.0 file, accumulated as it is read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Aedat4Counts {
    /// Packets of the event stream.
    pub event_packets: u64,
    /// IMU samples (all `IMUS` packets).
    pub imu_samples: u64,
    /// Trigger events (all `TRIG` packets).
    pub triggers: u64,
    /// Packets of other streams (frames, other event streams).
    pub other_packets: u64,
}

impl Aedat4Source {
    fn corrupt(&self, offset: u64, what: impl Into<String>) -> SourceError {
        SourceError::Corrupt {
            path: self.path.clone(),
            offset,
            what: what.into(),
        }
    }

    fn decompress(&mut self, at: u64) -> Result<(), SourceError> {
        self.decompressed.clear();
        let limit = MAX_PACKET_DECOMPRESSED + 1;
        let r = match self.header.compression {
            Compression::None => {
                self.decompressed.extend_from_slice(&self.compressed);
                Ok(())
            }
            Compression::Lz4 => lz4_flex::frame::FrameDecoder::new(&self.compressed[..])
                .take(limit)
                .read_to_end(&mut self.decompressed)
                .map(|_| ()),
            Compression::Zstd => zstd::stream::read::Decoder::new(&self.compressed[..])
                .and_then(|mut d| {
                    // A hostile frame may declare a huge window; 32 MiB covers any packet.
                    d.window_log_max(25)?;
                    d.take(limit).read_to_end(&mut self.decompressed)
                })
                .map(|_| ()),
        };
        r.map_err(|e| self.corrupt(at, format!("packet does not decompress: {e}")))?;
        if self.decompressed.len() as u64 > MAX_PACKET_DECOMPRESSED {
            return Err(self.corrupt(
                at,
                format!("packet decompresses to more than {MAX_PACKET_DECOMPRESSED} bytes"),
            ));
        }
        Ok(())
    }
}

impl BlockSource for Aedat4Source {
    type State = ();

    fn format(&self) -> EventFormat {
        EventFormat::Aedat4
    }

    fn resolution(&self) -> Option<Resolution> {
        self.resolution
    }

    fn position(&self) -> u64 {
        self.position
    }

    fn state(&self) {}

    fn restore(&mut self, position: u64, _: &()) -> Result<(), SourceError> {
        self.position = position;
        Ok(())
    }

    fn decode_block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        if self.position >= self.end {
            return Ok(false);
        }
        let at = self.position;
        if self.end - at < 8 {
            return Err(self.corrupt(at, "the file ends inside a packet header (8 bytes)"));
        }
        self.file
            .seek(SeekFrom::Start(at))
            .map_err(|e| SourceError::io(&self.path, e))?;
        let mut ph = [0u8; 8];
        read_full(&mut self.file, &mut ph).map_err(|e| SourceError::io(&self.path, e))?;
        let stream = i32::from_le_bytes([ph[0], ph[1], ph[2], ph[3]]);
        let size = i32::from_le_bytes([ph[4], ph[5], ph[6], ph[7]]);
        let size = u64::try_from(size).unwrap_or(u64::MAX);
        if size > MAX_PACKET_BYTES || size > self.end - at - 8 {
            return Err(self.corrupt(
                at + 4,
                format!(
                    "packet size {size} runs past the packets' end at byte {} (or above the \
                     {MAX_PACKET_BYTES}-byte limit)",
                    self.end
                ),
            ));
        }
        let is_new = at >= self.counted_until;
        let kind = self
            .header
            .streams
            .iter()
            .find(|s| s.id == stream)
            .map(|s| s.type_identifier.clone());
        let kind = kind.as_deref();
        let wanted = Some(stream) == self.events_stream;
        if wanted || (is_new && matches!(kind, Some("IMUS" | "TRIG"))) {
            self.compressed.resize(size as usize, 0);
            let n = read_full(&mut self.file, &mut self.compressed)
                .map_err(|e| SourceError::io(&self.path, e))?;
            if n as u64 != size {
                return Err(self.corrupt(at + 8, "the file ends inside a packet"));
            }
            self.decompress(at + 8)?;
            let located = |e: DecodeError| SourceError::Corrupt {
                path: self.path.clone(),
                offset: at + 8,
                what: format!(
                    "stream {stream} packet, at decompressed byte {}: {}",
                    e.offset, e.what
                ),
            };
            if wanted {
                decode_event_packet(&self.decompressed, self.resolution, out).map_err(located)?;
                if is_new {
                    self.counts.event_packets += 1;
                }
            } else if kind == Some("IMUS") {
                let (_, n) = packet_elements(&self.decompressed, 48).map_err(located)?;
                self.counts.imu_samples += n as u64;
            } else {
                let (_, n) = packet_elements(&self.decompressed, 16).map_err(located)?;
                self.counts.triggers += n as u64;
            }
        } else if is_new {
            self.counts.other_packets += 1;
        }
        self.position = at + 8 + size;
        self.counted_until = self.counted_until.max(self.position);
        Ok(true)
    }
}

/// Streaming reader of the (first) polarity-event stream of an AEDAT 4.0 file, with seeking.
pub struct Aedat4Reader {
    inner: IndexedStream<Aedat4Source>,
}

impl Aedat4Reader {
    /// Opens `path`, reads its IOHeader and picks the first `EVTS` stream.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        let (mut file, len) = open_with_len(&path)?;
        let corrupt = |offset, what: String| SourceError::Corrupt {
            path: path.clone(),
            offset,
            what,
        };
        let mut head = [0u8; 18];
        let n = read_full(&mut file, &mut head).map_err(|e| SourceError::io(&path, e))?;
        if n < 18 || !head.starts_with(AEDAT4_MAGIC) {
            return Err(corrupt(
                0,
                "expected `#!AER-DAT4.0\\r\\n` and an IOHeader size".into(),
            ));
        }
        let hsize = u32::from_le_bytes([head[14], head[15], head[16], head[17]]) as u64;
        if hsize > MAX_IO_HEADER_BYTES || hsize > len - 18 {
            return Err(corrupt(
                14,
                format!("IOHeader size {hsize} runs past the end of the file ({len} bytes)"),
            ));
        }
        let mut fb = vec![0u8; hsize as usize];
        read_full(&mut file, &mut fb).map_err(|e| SourceError::io(&path, e))?;
        let mut header = parse_io_header(&fb, 18).map_err(|e| SourceError::corrupt(&path, 0, e))?;
        header.first_packet = 18 + hsize;
        let end = match header.data_table_position {
            Some(p) if p >= header.first_packet && p <= len => p,
            _ => len,
        };
        let events = header.streams.iter().find(|s| s.type_identifier == "EVTS");
        let (events_stream, resolution) = (events.map(|s| s.id), events.and_then(|s| s.resolution));
        Ok(Aedat4Reader {
            inner: IndexedStream::new(Aedat4Source {
                path,
                file,
                position: header.first_packet,
                header,
                events_stream,
                resolution,
                end,
                counted_until: 0,
                counts: Aedat4Counts::default(),
                compressed: Vec::new(),
                decompressed: Vec::new(),
            }),
        })
    }

    /// The parsed IOHeader.
    pub fn header(&self) -> &Aedat4Header {
        &self.inner.source().header
    }

    /// Counts over the packets read so far (complete once the stream has been read to its
    /// end).
    pub fn counts(&self) -> Aedat4Counts {
        self.inner.source().counts
    }
}

impl EventStream for Aedat4Reader {
    fn format(&self) -> EventFormat {
        EventFormat::Aedat4
    }

    fn resolution(&self) -> Option<Resolution> {
        self.inner.resolution()
    }

    fn next_chunk(&mut self) -> Result<Option<EventChunk>, SourceError> {
        self.inner.next_chunk()
    }

    fn read_chunk(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        self.inner.read_chunk(out)
    }

    fn seek(&mut self, t_ns: i64) -> Result<(), SourceError> {
        self.inner.seek(t_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_from_xml() {
        let xml = r#"<dv version="2.0"><node name="outInfo" path="/o/"><node name="0" path="/o/0/">
            <attr key="typeIdentifier" type="string">EVTS</attr><node name="info" path="/o/0/info/">
            <attr key="sizeX" type="int">320</attr><attr key="sizeY" type="int">240</attr></node></node>
            <node name="2" path="/o/2/"><attr key="typeIdentifier" type="string">IMUS</attr></node></node></dv>"#;
        let s = parse_streams(xml);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].id, s[0].type_identifier.as_str()), (0, "EVTS"));
        assert_eq!(
            s[0].resolution,
            Some(Resolution {
                width: 320,
                height: 240
            })
        );
        assert_eq!((s[1].id, s[1].resolution), (2, None));
    }

    #[test]
    fn event_packet_bounds_are_checked() {
        // Size prefix; then root offset, vtable at 4, table at 12, vector at 20.
        let mut fb = vec![0u8; 4];
        let mut inner: Vec<u8> = Vec::new();
        inner.extend_from_slice(&8u32.to_le_bytes()); // root at 8
        inner.extend_from_slice(&6u16.to_le_bytes()); // vtable size (at 4)
        inner.extend_from_slice(&8u16.to_le_bytes()); // table size
        inner.extend_from_slice(&4u16.to_le_bytes()); // field 0 at table+4
        inner.extend_from_slice(&[0, 0]); // padding: the table starts at 12
        let table = inner.len();
        assert_eq!(table, 12);
        inner[0..4].copy_from_slice(&(table as u32).to_le_bytes());
        inner.extend_from_slice(&((table - 4) as i32).to_le_bytes());
        // field 0: uoffset to vector at table+8.
        inner.extend_from_slice(&4u32.to_le_bytes());
        inner.extend_from_slice(&1u32.to_le_bytes()); // one element
        inner.extend_from_slice(&5i64.to_le_bytes());
        inner.extend_from_slice(&3i16.to_le_bytes());
        inner.extend_from_slice(&2i16.to_le_bytes());
        inner.extend_from_slice(&[1, 0, 0, 0]);
        fb[0..4].copy_from_slice(&(inner.len() as u32).to_le_bytes());
        fb.extend_from_slice(&inner);
        let mut out = EventChunk::default();
        let r = Resolution {
            width: 4,
            height: 4,
        };
        decode_event_packet(&fb, Some(r), &mut out).unwrap();
        assert_eq!(
            (out.x[0], out.y[0], out.t_ns[0], out.polarity[0]),
            (3, 2, 5000, true)
        );
        let small = Resolution {
            width: 3,
            height: 4,
        };
        assert!(decode_event_packet(&fb, Some(small), &mut out).is_err());
        // A vector length claiming more elements than the packet holds.
        let n_at = 4 + table + 8;
        fb[n_at..n_at + 4].copy_from_slice(&1000u32.to_le_bytes());
        let e = decode_event_packet(&fb, Some(r), &mut out).unwrap_err();
        assert!(e.what.contains("1000 elements"), "{e}");
    }
}
