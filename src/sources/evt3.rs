//! Prophesee EVT 3.0 decoder: 16-bit words, vectorised, stateful.
//!
//! EVT 3.0 sends only what changes. Each little-endian 16-bit word carries its type in the top
//! four bits:
//!
//! | type | word | payload |
//! | --- | --- | --- |
//! | `0x0` | EVT_ADDR_Y | `y` (bits 0–10), system type (bit 11, ignored) |
//! | `0x2` | EVT_ADDR_X | one event at `x` (bits 0–10), polarity (bit 11) |
//! | `0x3` | VECT_BASE_X | vector base `x` (bits 0–10) and polarity (bit 11) |
//! | `0x4` | VECT_12 | 12-bit mask: events at `base_x + i` for each set bit `i`; `base_x += 12` |
//! | `0x5` | VECT_8 | 8-bit mask, as VECT_12; `base_x += 8` |
//! | `0x6` | EVT_TIME_LOW | low 12 bits of the 24-bit µs time |
//! | `0x7` | CONTINUED_4 | extra data of the previous OTHERS word (skipped) |
//! | `0x8` | EVT_TIME_HIGH | high 12 bits of the 24-bit µs time |
//! | `0xA` | EXT_TRIGGER | edge (bit 0), channel id (bits 8–11) at the current time |
//! | `0xD` | IMU (Metavision extension, skipped) | |
//! | `0xE` | OTHERS | vendor events, e.g. rate-control counters (skipped) |
//! | `0xF` | CONTINUED_12 | extra data of the previous OTHERS word (skipped) |
//!
//! Types `0x1`, `0x9`, `0xB` and `0xC` are not EVT 3.0 words; they are errors (EVT 2.0 data read
//! as EVT 3.0 meets them within a few words, since every EVT 2.0 CD_ON word begins with `0x1`).
//!
//! Time is `t_µs = loops · 2²⁴ + time_high · 2¹² + time_low`. The 24-bit time wraps every
//! 16.78 s; a wrap is counted when TIME_HIGH falls by at least half its range (2048 steps), the
//! rule of Prophesee's OpenEB decoder, so the small backward steps real sensors sometimes emit
//! are not mistaken for wraps. TIME_LOW is kept when TIME_HIGH changes (the plain
//! `TIME_HIGH << 12 | TIME_LOW` decode of the reference data). Words before the first
//! TIME_HIGH have no time base and are skipped, as OpenEB and `event_camera_codecs` do; their
//! number is [`Evt3Decoder::skipped_words`].

use super::DecodeError;
use super::events::{EventChunk, TriggerEvent};

/// Largest number of 24-bit time wraps accepted; keeps `t_ns` well inside `i64`
/// (2²⁸ · 2²⁴ µs ≈ 142 years).
const MAX_LOOPS: i64 = 1 << 28;

/// Streaming EVT 3.0 decoder. The state (time base, row, vector base, polarity) carries over
/// between [`decode`](Self::decode) calls, so consecutive buffers (the packets of a ROS
/// stream, the blocks of a file) can be decoded one after another.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Evt3Decoder {
    width: u16,
    height: u16,
    y: u16,
    base_x: u16,
    polarity: bool,
    time_low: u16,
    time_high: u16,
    loops: i64,
    has_time_high: bool,
    /// Current time in ns (offset included), cached for the event loop.
    t_ns: i64,
    time_offset_ns: i64,
    skipped_words: u64,
}

impl Evt3Decoder {
    /// A decoder for a `width` × `height` sensor. An event with `x ≥ width` or `y ≥ height`
    /// is a [`DecodeError`].
    pub fn new(width: u16, height: u16) -> Self {
        Evt3Decoder {
            width,
            height,
            y: 0,
            base_x: 0,
            polarity: false,
            time_low: 0,
            time_high: 0,
            loops: 0,
            has_time_high: false,
            t_ns: 0,
            time_offset_ns: 0,
            skipped_words: 0,
        }
    }

    /// Adds `offset_ns` to every decoded time (default 0: times are the sensor's µs × 1000).
    pub fn set_time_offset_ns(&mut self, offset_ns: i64) {
        self.time_offset_ns = offset_ns;
        self.update_time();
    }

    /// Sensor width and height given to [`new`](Self::new).
    pub fn geometry(&self) -> (u16, u16) {
        (self.width, self.height)
    }

    /// Words skipped because no TIME_HIGH had been seen yet.
    pub fn skipped_words(&self) -> u64 {
        self.skipped_words
    }

    /// Whether a TIME_HIGH word has been seen, i.e. events now get a time.
    pub fn has_time_base(&self) -> bool {
        self.has_time_high
    }

    /// The current time in ns (the time the next event would get).
    pub fn current_time_ns(&self) -> i64 {
        self.t_ns
    }

    #[inline]
    fn update_time(&mut self) {
        let us = (self.loops << 24) | ((self.time_high as i64) << 12) | self.time_low as i64;
        self.t_ns = (us * 1000).saturating_add(self.time_offset_ns);
    }

    /// Decodes a little-endian EVT 3.0 byte buffer, appending events and triggers to `out`.
    ///
    /// `bytes.len()` must be even. On error, `out` holds the events decoded before the bad
    /// word and the decoder state is that before the bad word; offsets in the error are
    /// relative to `bytes`.
    pub fn decode(&mut self, bytes: &[u8], out: &mut EventChunk) -> Result<(), DecodeError> {
        if bytes.len() % 2 != 0 {
            return Err(DecodeError::new(
                bytes.len() as u64 - 1,
                format!(
                    "EVT 3.0 data is made of 2-byte words, but the buffer has {} bytes (a \
                     truncated last word)",
                    bytes.len()
                ),
            ));
        }
        let mut words = bytes.chunks_exact(2).enumerate();
        if !self.has_time_high {
            for (i, w) in words.by_ref() {
                let w = u16::from_le_bytes([w[0], w[1]]);
                if w >> 12 == 0x8 {
                    self.has_time_high = true;
                    self.time_high = w & 0xFFF;
                    self.update_time();
                    break;
                }
                if matches!(w >> 12, 0x1 | 0x9 | 0xB | 0xC) {
                    return Err(bad_type(i, w));
                }
                self.skipped_words += 1;
            }
        }
        // Reserve for the common case (about one event per word); pushes grow beyond it.
        let n_words = bytes.len() / 2;
        out.x.reserve(n_words);
        out.y.reserve(n_words);
        out.t_ns.reserve(n_words);
        out.polarity.reserve(n_words);
        let (width, height) = (self.width as u32, self.height);
        for (i, w) in words {
            let w = u16::from_le_bytes([w[0], w[1]]);
            match w >> 12 {
                0x0 => self.y = w & 0x7FF,
                0x2 => {
                    let x = w & 0x7FF;
                    if x as u32 >= width || self.y >= height {
                        return Err(self.out_of_range(i, x as u32));
                    }
                    out.push(x, self.y, self.t_ns, w & 0x800 != 0);
                }
                0x3 => {
                    self.base_x = w & 0x7FF;
                    self.polarity = w & 0x800 != 0;
                }
                0x4 => {
                    self.vector(i, w & 0xFFF, out)?;
                    self.base_x = self.base_x.saturating_add(12);
                }
                0x5 => {
                    self.vector(i, w & 0xFF, out)?;
                    self.base_x = self.base_x.saturating_add(8);
                }
                0x6 => {
                    self.time_low = w & 0xFFF;
                    self.update_time();
                }
                0x8 => {
                    let high = w & 0xFFF;
                    if self.time_high >= high + 2048 {
                        if self.loops >= MAX_LOOPS {
                            return Err(DecodeError::new(
                                2 * i as u64,
                                "more than 2^28 EVT 3.0 time wraps; expected a time below 142 \
                                 years",
                            ));
                        }
                        self.loops += 1;
                    }
                    self.time_high = high;
                    self.update_time();
                }
                0xA => out.triggers.push(TriggerEvent {
                    t_ns: self.t_ns,
                    id: ((w >> 8) & 0xF) as u8,
                    polarity: w & 1 != 0,
                }),
                0x7 | 0xD | 0xE | 0xF => {}
                _ => return Err(bad_type(i, w)),
            }
        }
        Ok(())
    }

    /// Emits the events of a VECT_12 / VECT_8 mask at the current base.
    #[inline(always)]
    fn vector(&self, i: usize, mask: u16, out: &mut EventChunk) -> Result<(), DecodeError> {
        if mask == 0 {
            return Ok(());
        }
        let top = self.base_x as u32 + 15 - mask.leading_zeros();
        if top >= self.width as u32 || self.y >= self.height {
            return Err(self.out_of_range(i, top));
        }
        let n = mask.count_ones() as usize;
        out.y.extend(std::iter::repeat_n(self.y, n));
        out.t_ns.extend(std::iter::repeat_n(self.t_ns, n));
        out.polarity.extend(std::iter::repeat_n(self.polarity, n));
        let mut m = mask;
        while m != 0 {
            out.x.push(self.base_x + m.trailing_zeros() as u16);
            m &= m - 1;
        }
        Ok(())
    }

    #[cold]
    fn out_of_range(&self, i: usize, x: u32) -> DecodeError {
        DecodeError::new(
            2 * i as u64,
            format!(
                "EVT 3.0 event at x {x}, y {} is outside the {}x{} sensor (wrong geometry in \
                 the header, or corrupt data)",
                self.y, self.width, self.height
            ),
        )
    }
}

#[cold]
fn bad_type(i: usize, w: u16) -> DecodeError {
    DecodeError::new(
        2 * i as u64,
        format!(
            "word 0x{w:04x} has type 0x{:x}, which is not an EVT 3.0 word type (expected one of \
             0x0, 0x2–0x8, 0xA, 0xD–0xF; is this EVT 2.0 data?)",
            w >> 12
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le(words: &[u16]) -> Vec<u8> {
        words.iter().flat_map(|w| w.to_le_bytes()).collect()
    }

    #[test]
    fn decodes_every_word_type() {
        let bytes = le(&[
            0x0123, // ADDR_Y before time: skipped
            0x8005, // TIME_HIGH 5
            0x6007, // TIME_LOW 7
            0x000A, // y = 10
            0x2805, // x = 5, ON
            0x3010, // base 16, OFF
            0x4805, // VECT_12 bits 0, 2, 11 -> 16, 18, 27; base 28
            0x5081, // VECT_8 bits 0, 7 -> 28, 35; base 36
            0xA301, // trigger id 3 rising
            0xE014, // OTHERS
            0xF123, // CONTINUED_12
            0x7001, // CONTINUED_4
            0x6008, // TIME_LOW 8
            0x2003, // x = 3 OFF
        ]);
        let mut d = Evt3Decoder::new(64, 32);
        let mut out = EventChunk::default();
        d.decode(&bytes, &mut out).unwrap();
        let t0 = ((5 << 12) | 7) * 1000;
        assert_eq!(out.x, vec![5, 16, 18, 27, 28, 35, 3]);
        assert_eq!(out.y, vec![10; 7]);
        assert_eq!(out.t_ns, vec![t0, t0, t0, t0, t0, t0, t0 + 1000]);
        assert_eq!(
            out.polarity,
            vec![true, false, false, false, false, false, false]
        );
        assert_eq!(
            out.triggers,
            vec![TriggerEvent {
                t_ns: t0,
                id: 3,
                polarity: true
            }]
        );
        assert_eq!(d.skipped_words(), 1);
    }

    #[test]
    fn time_high_wrap_extends_time() {
        let mut d = Evt3Decoder::new(8, 8);
        let mut out = EventChunk::default();
        // high 4095, then 0 (a wrap), then a small step back 3 -> 1 (not a wrap).
        let bytes = le(&[0x8FFF, 0x2000, 0x8000, 0x2000, 0x8003, 0x8001, 0x2000]);
        d.decode(&bytes, &mut out).unwrap();
        assert_eq!(
            out.t_ns,
            vec![
                (4095i64 << 12) * 1000,
                (1i64 << 24) * 1000,
                ((1i64 << 24) + (1 << 12)) * 1000
            ]
        );
    }

    #[test]
    fn state_carries_across_calls() {
        let all = le(&[0x8001, 0x6002, 0x0003, 0x3004, 0x4FFF, 0x50FF, 0x2001]);
        let mut whole = EventChunk::default();
        Evt3Decoder::new(64, 8).decode(&all, &mut whole).unwrap();
        for split in (0..=all.len()).step_by(2) {
            let mut d = Evt3Decoder::new(64, 8);
            let mut parts = EventChunk::default();
            d.decode(&all[..split], &mut parts).unwrap();
            d.decode(&all[split..], &mut parts).unwrap();
            assert_eq!(parts, whole, "split at {split}");
        }
        assert_eq!(whole.len(), 21);
    }

    #[test]
    fn rejects_out_of_range_and_foreign_words() {
        let mut out = EventChunk::default();
        let e = Evt3Decoder::new(16, 16)
            .decode(&le(&[0x8000, 0x0003, 0x3008, 0x4100]), &mut out)
            .unwrap_err();
        assert_eq!(e.offset, 6, "{e}");
        assert!(e.what.contains("x 16"), "{e}");
        let e = Evt3Decoder::new(16, 16)
            .decode(&le(&[0x8000, 0x0010, 0x2000]), &mut out)
            .unwrap_err();
        assert_eq!(e.offset, 4);
        let e = Evt3Decoder::new(16, 16)
            .decode(&le(&[0x8000, 0x9000]), &mut out)
            .unwrap_err();
        assert_eq!(e.offset, 2);
        assert!(e.what.contains("type 0x9"));
        let e = Evt3Decoder::new(16, 16)
            .decode(&[0, 0x80, 1], &mut out)
            .unwrap_err();
        assert_eq!(e.offset, 2);
    }

    #[test]
    fn time_offset_applies() {
        let mut d = Evt3Decoder::new(8, 8);
        d.set_time_offset_ns(-5);
        let mut out = EventChunk::default();
        d.decode(&le(&[0x8000, 0x6001, 0x2000]), &mut out).unwrap();
        assert_eq!(out.t_ns, vec![995]);
    }
}
