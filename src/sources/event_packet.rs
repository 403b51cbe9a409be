//! `event_camera_msgs/msg/EventPacket`: the CDR message and the decoders of its `events`
//! payload.
//!
//! ```text
//! std_msgs/Header header   uint32 height   uint32 width   uint64 seq
//! uint64 time_base         string encoding boolean is_bigendian   uint8[] events
//! ```
//!
//! Supported encodings (the three that `event_camera_codecs` ships decoders for and that real
//! drivers publish; `mono` and `trigger` are not written by any driver we know of and are not
//! read):
//! - `evt3`: Prophesee EVT 3.0 words (metavision_driver). Decoded by the EVT3 decoder of
//!   [`super::evt3`] with one decoder state per topic, because EVT3 time-high words carry over
//!   packet boundaries. Times are **sensor time** (µs → ns); `time_base` is not added, as in
//!   `event_camera_codecs`.
//! - `libcaer`: iniVation libcaer polarity events, 8 bytes each, little-endian: `u32 data`
//!   (bit 1 polarity, bits 2‥16 y, bits 17‥31 x) then `i32` µs timestamp. Time is
//!   `time_base + ts · 1000` ns; when the 31-bit µs counter rolls over inside a packet
//!   (`ts < previous ts`), `2³¹ · 1000` ns is added for the rest of the packet.
//! - `libcaer_cmp`: compressed libcaer, 16-bit little-endian words, top 4 bits a code:
//!   0 TIME_HIGH (12 bits, time `<< 12`), 1 TIME_LOW (12 bits), 2 ADDR_X (11 bits),
//!   3 ADDR_Y (11 bits y, bit 11 polarity — emits an event at the current x and time),
//!   4 VECT_BASE_Y (11 bits y, bit 11 polarity), 5 VECT_8 (8-bit mask: events at
//!   `base_y + i`, then `base_y += 8`). Time is `time_base + (high | low) · 1000` ns; high and
//!   low restart at 0 in each packet, x, base_y and polarity carry over. Events outside the
//!   `width × height` array are dropped (as upstream does). Other codes are errors.
//!
//! `decode_until(limit)` stops at the first event whose time is `≥ limit`, as
//! `event_camera_codecs`' `decodeUntil`, and reports whether the packet was consumed.

use super::cdr::{CdrReader, CdrWriter, RosHeader};
use super::error::DecodeError;
use super::events::EventChunk;

/// The ROS 2 message type name.
pub const EVENT_PACKET_TYPE: &str = "event_camera_msgs/msg/EventPacket";

/// A decoded EventPacket message; `events` borrows the message buffer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventPacket<'a> {
    /// Header (stamp = host time of the packet).
    pub header: RosHeader,
    /// Sensor rows.
    pub height: u32,
    /// Sensor columns.
    pub width: u32,
    /// Sequence number (gaps mean lost packets).
    pub seq: u64,
    /// Time base in ns (meaning depends on the encoding).
    pub time_base: u64,
    /// Payload encoding (`evt3`, `libcaer`, `libcaer_cmp`, …).
    pub encoding: &'a str,
    /// Whether the payload is big-endian.
    pub is_bigendian: bool,
    /// The encoded events.
    pub events: &'a [u8],
}

/// Decodes the CDR message. Error offsets are relative to `msg`.
pub fn decode_event_packet(msg: &[u8]) -> Result<EventPacket<'_>, DecodeError> {
    let mut r = CdrReader::new(msg)?;
    let header = RosHeader::read(&mut r)?;
    Ok(EventPacket {
        header,
        height: r.read_u32()?,
        width: r.read_u32()?,
        seq: r.read_u64()?,
        time_base: r.read_u64()?,
        encoding: r.read_string()?,
        is_bigendian: r.read_bool()?,
        events: r.read_bytes()?,
    })
}

/// Encodes an EventPacket as little-endian CDR.
pub fn encode_event_packet(p: &EventPacket<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new(false);
    p.header.write(&mut w);
    w.write_u32(p.height);
    w.write_u32(p.width);
    w.write_u64(p.seq);
    w.write_u64(p.time_base);
    w.write_string(p.encoding);
    w.write_bool(p.is_bigendian);
    w.write_bytes(p.events);
    w.into_bytes()
}

/// The payload encodings rigcal decodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PacketEncoding {
    /// Prophesee EVT 3.0.
    Evt3,
    /// libcaer polarity events (8 bytes each).
    Libcaer,
    /// Compressed libcaer (16-bit words).
    LibcaerCmp,
}

impl PacketEncoding {
    /// Parses the message's `encoding` string.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "evt3" => PacketEncoding::Evt3,
            "libcaer" => PacketEncoding::Libcaer,
            "libcaer_cmp" => PacketEncoding::LibcaerCmp,
            _ => return None,
        })
    }

    /// The names accepted by [`PacketEncoding::parse`].
    pub const SUPPORTED: &'static str = "evt3, libcaer, libcaer_cmp";
}

/// Decodes the payloads of consecutive packets of one topic (state carries across packets;
/// `Clone` snapshots it, which is how bag streams index seek points).
#[derive(Clone, Debug)]
pub struct EventPacketDecoder {
    encoding: PacketEncoding,
    width: u16,
    height: u16,
    cmp: CmpState,
    evt3: Option<super::evt3::Evt3Decoder>,
}

#[derive(Debug, Default, Clone, Copy)]
struct CmpState {
    x: u16,
    base_y: u16,
    polarity: bool,
}

/// µs → ns.
const US: u64 = 1000;

impl EventPacketDecoder {
    /// A decoder for `encoding` on a `width × height` sensor. Errors name the encoding and the
    /// supported ones.
    pub fn new(encoding: &str, width: u32, height: u32) -> Result<Self, String> {
        let enc = PacketEncoding::parse(encoding).ok_or_else(|| {
            format!(
                "event encoding `{encoding}` (supported: {})",
                PacketEncoding::SUPPORTED
            )
        })?;
        let w = u16::try_from(width).map_err(|_| format!("width {width} exceeds 65535"))?;
        let h = u16::try_from(height).map_err(|_| format!("height {height} exceeds 65535"))?;
        Ok(EventPacketDecoder {
            encoding: enc,
            width: w,
            height: h,
            cmp: CmpState::default(),
            evt3: (enc == PacketEncoding::Evt3).then(|| super::evt3::Evt3Decoder::new(w, h)),
        })
    }

    /// The encoding.
    pub fn encoding(&self) -> PacketEncoding {
        self.encoding
    }

    /// Appends all events of `p` to `out`. Error offsets are relative to `p.events`.
    pub fn decode(&mut self, p: &EventPacket<'_>, out: &mut EventChunk) -> Result<(), DecodeError> {
        self.decode_until(p, i64::MAX, out).map(|_| ())
    }

    /// Appends the events of `p` before the first one at or after `limit_ns`; returns `true`
    /// when the whole packet was consumed.
    pub fn decode_until(
        &mut self,
        p: &EventPacket<'_>,
        limit_ns: i64,
        out: &mut EventChunk,
    ) -> Result<bool, DecodeError> {
        if p.is_bigendian && self.encoding != PacketEncoding::Evt3 {
            return Err(DecodeError::new(
                0,
                "big-endian libcaer payloads are not supported (is_bigendian = true)",
            ));
        }
        match self.encoding {
            PacketEncoding::Libcaer => self.libcaer(p, limit_ns, out),
            PacketEncoding::LibcaerCmp => self.libcaer_cmp(p, limit_ns, out),
            PacketEncoding::Evt3 => {
                let dec = self
                    .evt3
                    .as_mut()
                    .expect("an evt3 decoder is created with the evt3 encoding");
                let start = out.len();
                let tstart = out.triggers.len();
                dec.decode(p.events, out)?;
                // Stop at the first event (CD or trigger) at or after the limit.
                let cut = out.t_ns[start..].iter().position(|&t| t >= limit_ns);
                let tcut = out.triggers[tstart..]
                    .iter()
                    .position(|e| e.t_ns >= limit_ns);
                if let Some(c) = cut {
                    truncate(out, start + c);
                }
                if let Some(c) = tcut {
                    out.triggers.truncate(tstart + c);
                }
                Ok(cut.is_none() && tcut.is_none())
            }
        }
    }

    fn libcaer(
        &mut self,
        p: &EventPacket<'_>,
        limit_ns: i64,
        out: &mut EventChunk,
    ) -> Result<bool, DecodeError> {
        let ev = p.events;
        if !ev.len().is_multiple_of(8) {
            return Err(DecodeError::new(
                (ev.len() - ev.len() % 8) as u64,
                format!(
                    "libcaer payload of {} bytes is not a whole number of 8-byte events",
                    ev.len()
                ),
            ));
        }
        out.x.reserve(ev.len() / 8);
        out.y.reserve(ev.len() / 8);
        out.t_ns.reserve(ev.len() / 8);
        out.polarity.reserve(ev.len() / 8);
        let mut high = p.time_base;
        let mut last = 0u64;
        for (i, e) in ev.chunks_exact(8).enumerate() {
            let data = u32::from_le_bytes([e[0], e[1], e[2], e[3]]);
            let ts = i32::from_le_bytes([e[4], e[5], e[6], e[7]]) as i64 as u64;
            if ts < last {
                high = high.wrapping_add((1u64 << 31) * US);
            }
            let t = high.wrapping_add(ts.wrapping_mul(US)) as i64;
            if t >= limit_ns {
                return Ok(false);
            }
            let x = (data >> 17) & 0x7fff;
            let y = (data >> 2) & 0x7fff;
            if x >= u32::from(self.width) || y >= u32::from(self.height) {
                return Err(DecodeError::new(
                    (i * 8) as u64,
                    format!(
                        "libcaer event at ({x}, {y}) outside the {}x{} sensor",
                        self.width, self.height
                    ),
                ));
            }
            out.push(x as u16, y as u16, t, (data >> 1) & 1 == 1);
            last = ts;
        }
        Ok(true)
    }

    fn libcaer_cmp(
        &mut self,
        p: &EventPacket<'_>,
        limit_ns: i64,
        out: &mut EventChunk,
    ) -> Result<bool, DecodeError> {
        let base = p.time_base;
        if base as i64 >= limit_ns {
            return Ok(false);
        }
        let ev = p.events;
        if !ev.len().is_multiple_of(2) {
            return Err(DecodeError::new(
                (ev.len() - 1) as u64,
                "libcaer_cmp payload has an odd number of bytes (16-bit words expected)",
            ));
        }
        let (w, h) = (self.width, self.height);
        let mut s = self.cmp;
        let mut high = 0u64;
        let mut low = 0u64;
        let time = |high: u64, low: u64| ((high | low).wrapping_mul(US)).wrapping_add(base) as i64;
        for (i, b) in ev.chunks_exact(2).enumerate() {
            let word = u16::from_le_bytes([b[0], b[1]]);
            let v = word & 0x0fff;
            match word >> 12 {
                0 => high = u64::from(v) << 12,
                1 => {
                    low = u64::from(v);
                    if time(high, low) >= limit_ns {
                        self.cmp = s;
                        return Ok(false);
                    }
                }
                2 => s.x = v & 0x7ff,
                3 => {
                    let y = v & 0x7ff;
                    if s.x < w && y < h {
                        out.push(s.x, y, time(high, low), v & 0x800 != 0);
                    }
                }
                4 => {
                    s.base_y = v & 0x7ff;
                    s.polarity = v & 0x800 != 0;
                }
                5 => {
                    let t = time(high, low);
                    for k in 0..8u16 {
                        if v & (1 << k) != 0 {
                            let y = s.base_y.wrapping_add(k);
                            if s.x < w && y < h {
                                out.push(s.x, y, t, s.polarity);
                            }
                        }
                    }
                    s.base_y = s.base_y.wrapping_add(8);
                }
                code => {
                    self.cmp = s;
                    return Err(DecodeError::new(
                        (i * 2) as u64,
                        format!(
                            "libcaer_cmp word {word:#06x} has code {code}; expected 0 TIME_HIGH, 1 TIME_LOW, 2 ADDR_X, 3 ADDR_Y, 4 VECT_BASE_Y or 5 VECT_8"
                        ),
                    ));
                }
            }
        }
        self.cmp = s;
        Ok(true)
    }
}

fn truncate(c: &mut EventChunk, n: usize) {
    c.x.truncate(n);
    c.y.truncate(n);
    c.t_ns.truncate(n);
    c.polarity.truncate(n);
}

/// The `ros2msg` schema text of `event_camera_msgs/msg/EventPacket` with its dependencies.
pub const EVENT_PACKET_MSG_DEFINITION: &str = "\
std_msgs/Header header
uint32 height
uint32 width
uint64 seq
uint64 time_base
string encoding
bool is_bigendian
uint8[] events
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

#[cfg(test)]
mod tests {
    use super::*;

    fn packet<'a>(enc: &'a str, events: &'a [u8], time_base: u64) -> EventPacket<'a> {
        EventPacket {
            header: RosHeader::default(),
            height: 260,
            width: 346,
            seq: 0,
            time_base,
            encoding: enc,
            is_bigendian: false,
            events,
        }
    }

    fn caer(x: u32, y: u32, p: u32, ts: i32) -> [u8; 8] {
        let d = (x << 17) | (y << 2) | (p << 1) | 1;
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&d.to_le_bytes());
        b[4..].copy_from_slice(&ts.to_le_bytes());
        b
    }

    #[test]
    fn libcaer_rollover_and_until() {
        let mut ev = Vec::new();
        ev.extend_from_slice(&caer(3, 4, 1, i32::MAX - 1));
        ev.extend_from_slice(&caer(5, 6, 0, 2)); // rolled over
        let p = packet("libcaer", &ev, 1_000);
        let msg = encode_event_packet(&p);
        let p2 = decode_event_packet(&msg).expect("round trip");
        assert_eq!(p2, p);
        let mut d = EventPacketDecoder::new("libcaer", 346, 260).expect("supported");
        let mut out = EventChunk::default();
        d.decode(&p2, &mut out).expect("valid");
        assert_eq!(out.x, vec![3, 5]);
        assert_eq!(out.polarity, vec![true, false]);
        assert_eq!(out.t_ns[0], 1_000 + (i32::MAX as i64 - 1) * 1000);
        assert_eq!(out.t_ns[1], 1_000 + (1i64 << 31) * 1000 + 2000);
        let mut out = EventChunk::default();
        let done = d.decode_until(&p2, out_limit(), &mut out).expect("valid");
        assert!(!done);
        assert_eq!(out.len(), 1);
    }

    fn out_limit() -> i64 {
        1_000 + (i32::MAX as i64) * 1000
    }

    #[test]
    fn libcaer_cmp_words() {
        let words: [u16; 7] = [
            0x0001,              // TIME_HIGH 1 -> 4096 us
            0x1005,              // TIME_LOW 5
            0x2000 | 10,         // ADDR_X 10
            0x3000 | 0x800 | 20, // ADDR_Y 20, ON
            0x4000 | 100,        // VECT_BASE_Y 100, OFF
            0x5000 | 0b101,      // VECT_8: y 100 and 102
            0x3000 | 300,        // ADDR_Y 300: outside 260 rows, dropped
        ];
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        let p = packet("libcaer_cmp", &bytes, 7);
        let mut d = EventPacketDecoder::new("libcaer_cmp", 346, 260).expect("supported");
        let mut out = EventChunk::default();
        d.decode(&p, &mut out).expect("valid");
        assert_eq!(out.y, vec![20, 100, 102]);
        assert_eq!(out.polarity, vec![true, false, false]);
        assert!(out.t_ns.iter().all(|&t| t == 7 + 4101 * 1000));
        let bad: Vec<u8> = [0x7000u16].iter().flat_map(|w| w.to_le_bytes()).collect();
        let e = d
            .decode(&packet("libcaer_cmp", &bad, 0), &mut out)
            .expect_err("code 7");
        assert!(e.what.contains("code 7"), "{e}");
    }

    #[test]
    fn unknown_encoding_lists_supported() {
        let e = EventPacketDecoder::new("mono", 1, 1).expect_err("unsupported");
        assert!(e.contains("libcaer_cmp"), "{e}");
    }
}
