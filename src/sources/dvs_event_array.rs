//! `dvs_msgs/msg/EventArray` (rpg_dvs_ros, ported to ROS 2): a header, the sensor size and a
//! sequence of `dvs_msgs/msg/Event { uint16 x, uint16 y, builtin_interfaces/Time ts,
//! bool polarity }`. Each event's absolute stamp becomes `t_ns`.
//!
//! In CDR an event takes 13 bytes plus alignment padding, so the element count is checked
//! against the bytes left (≥ 13 per event) before the output grows.

use super::cdr::{CdrReader, RosHeader, read_time_ns};
use super::error::DecodeError;
use super::events::EventChunk;

/// The ROS 2 message type name.
pub const DVS_EVENT_ARRAY_TYPE: &str = "dvs_msgs/msg/EventArray";

/// Decodes one EventArray, appending its events to `out`; returns the header, width and
/// height. Events outside `width × height` are errors naming their byte offset.
pub fn decode_dvs_event_array(
    msg: &[u8],
    out: &mut EventChunk,
) -> Result<(RosHeader, u32, u32), DecodeError> {
    let mut r = CdrReader::new(msg)?;
    let header = RosHeader::read(&mut r)?;
    let height = r.read_u32()?;
    let width = r.read_u32()?;
    let n = r.read_seq_len(13)?;
    out.x.reserve(n);
    out.y.reserve(n);
    out.t_ns.reserve(n);
    out.polarity.reserve(n);
    for _ in 0..n {
        let at = r.position();
        let x = r.read_u16()?;
        let y = r.read_u16()?;
        let t = read_time_ns(&mut r)?;
        let p = r.read_bool()?;
        if u32::from(x) >= width || u32::from(y) >= height {
            return Err(DecodeError::new(
                at as u64,
                format!("event at ({x}, {y}) outside the {width}x{height} sensor"),
            ));
        }
        out.push(x, y, t, p);
    }
    Ok((header, width, height))
}

/// Encodes events as a little-endian CDR `dvs_msgs/msg/EventArray` (for tests and the
/// simulator).
pub fn encode_dvs_event_array(
    header: &RosHeader,
    width: u32,
    height: u32,
    ev: &EventChunk,
) -> Vec<u8> {
    let mut w = super::cdr::CdrWriter::new(false);
    header.write(&mut w);
    w.write_u32(height);
    w.write_u32(width);
    w.write_seq_len(ev.len());
    for i in 0..ev.len() {
        w.write_u16(ev.x[i]);
        w.write_u16(ev.y[i]);
        super::cdr::write_time_ns(&mut w, ev.t_ns[i]);
        w.write_bool(ev.polarity[i]);
    }
    w.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_padding_between_events() {
        let mut ev = EventChunk::default();
        ev.push(1, 2, 1_000_000_007, true);
        ev.push(239, 179, 2_500_000_000, false);
        let h = RosHeader {
            stamp_ns: 3,
            frame_id: "davis".into(),
        };
        let b = encode_dvs_event_array(&h, 240, 180, &ev);
        let mut out = EventChunk::default();
        let (h2, w, hh) = decode_dvs_event_array(&b, &mut out).expect("own output");
        assert_eq!((h2, w, hh), (h, 240, 180));
        assert_eq!(out, ev);
        let e = decode_dvs_event_array(&b[..b.len() - 3], &mut out).expect_err("truncated");
        assert!(e.what.contains("ends"), "{e}");
    }
}
