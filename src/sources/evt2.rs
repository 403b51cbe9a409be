//! Prophesee EVT 2.0 decoder: 32-bit little-endian words, one event per word.
//!
//! | type (bits 28–31) | word | payload |
//! | --- | --- | --- |
//! | `0x0` / `0x1` | CD_OFF / CD_ON | time low (bits 22–27), `x` (bits 11–21), `y` (bits 0–10) |
//! | `0x8` | EVT_TIME_HIGH | time high (bits 0–27) = `t_µs >> 6` |
//! | `0xA` | EXT_TRIGGER | time low (22–27), channel id (8–12), edge (bit 0) |
//! | `0xE` / `0xF` | OTHERS / CONTINUED | vendor extensions (skipped) |
//!
//! Any other type is an error (EVT 3.0 data read as EVT 2.0 meets one within a few words).
//! Time is `t_µs = loops · 2³⁴ + time_high · 2⁶ + time_low`; a wrap of the 28-bit time high is
//! counted when it falls by at least half its range. Words before the first TIME_HIGH are
//! skipped (no time base), as in Metavision.

use super::DecodeError;
use super::events::{EventChunk, TriggerEvent};

/// Largest number of 34-bit time wraps accepted (2¹⁶ · 2³⁴ µs fits `i64` ns).
const MAX_LOOPS: i64 = 1 << 16;

/// Streaming EVT 2.0 decoder; state (time high) carries over between calls.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Evt2Decoder {
    width: u16,
    height: u16,
    time_high: u32,
    loops: i64,
    has_time_high: bool,
    /// `(loops · 2²⁸ + time_high) · 64` in µs.
    base_us: i64,
    time_offset_ns: i64,
    skipped_words: u64,
}

impl Evt2Decoder {
    /// A decoder for a `width` × `height` sensor; events outside it are errors.
    pub fn new(width: u16, height: u16) -> Self {
        Evt2Decoder {
            width,
            height,
            time_high: 0,
            loops: 0,
            has_time_high: false,
            base_us: 0,
            time_offset_ns: 0,
            skipped_words: 0,
        }
    }

    /// Adds `offset_ns` to every decoded time.
    pub fn set_time_offset_ns(&mut self, offset_ns: i64) {
        self.time_offset_ns = offset_ns;
    }

    /// Words skipped because no TIME_HIGH had been seen yet.
    pub fn skipped_words(&self) -> u64 {
        self.skipped_words
    }

    /// Decodes a little-endian EVT 2.0 buffer (length a multiple of 4), appending to `out`.
    /// Offsets in errors are relative to `bytes`.
    pub fn decode(&mut self, bytes: &[u8], out: &mut EventChunk) -> Result<(), DecodeError> {
        if !bytes.len().is_multiple_of(4) {
            return Err(DecodeError::new(
                (bytes.len() - bytes.len() % 4) as u64,
                format!(
                    "EVT 2.0 data is made of 4-byte words, but the buffer has {} bytes (a \
                     truncated last word)",
                    bytes.len()
                ),
            ));
        }
        let n = bytes.len() / 4;
        out.x.reserve(n);
        out.y.reserve(n);
        out.t_ns.reserve(n);
        out.polarity.reserve(n);
        for (i, w) in bytes.chunks_exact(4).enumerate() {
            let w = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            let kind = w >> 28;
            if !self.has_time_high && kind != 0x8 {
                if !matches!(kind, 0x0 | 0x1 | 0xA | 0xE | 0xF) {
                    return Err(bad_type(i, w));
                }
                self.skipped_words += 1;
                continue;
            }
            match kind {
                0x0 | 0x1 => {
                    let x = ((w >> 11) & 0x7FF) as u16;
                    let y = (w & 0x7FF) as u16;
                    if x >= self.width || y >= self.height {
                        return Err(DecodeError::new(
                            4 * i as u64,
                            format!(
                                "EVT 2.0 event at x {x}, y {y} is outside the {}x{} sensor \
                                 (wrong geometry in the header, or corrupt data)",
                                self.width, self.height
                            ),
                        ));
                    }
                    let t_us = self.base_us + ((w >> 22) & 0x3F) as i64;
                    out.push(
                        x,
                        y,
                        (t_us * 1000).saturating_add(self.time_offset_ns),
                        kind == 1,
                    );
                }
                0x8 => {
                    let high = w & 0x0FFF_FFFF;
                    if self.has_time_high && self.time_high >= high + (1 << 27) {
                        if self.loops >= MAX_LOOPS {
                            return Err(DecodeError::new(
                                4 * i as u64,
                                "more than 2^16 EVT 2.0 time wraps; expected a time below 35 \
                                 years",
                            ));
                        }
                        self.loops += 1;
                    }
                    self.has_time_high = true;
                    self.time_high = high;
                    self.base_us = ((self.loops << 28) + high as i64) << 6;
                }
                0xA => {
                    let t_us = self.base_us + ((w >> 22) & 0x3F) as i64;
                    out.triggers.push(TriggerEvent {
                        t_ns: (t_us * 1000).saturating_add(self.time_offset_ns),
                        id: ((w >> 8) & 0x1F) as u8,
                        polarity: w & 1 != 0,
                    });
                }
                0xE | 0xF => {}
                _ => return Err(bad_type(i, w)),
            }
        }
        Ok(())
    }
}

#[cold]
fn bad_type(i: usize, w: u32) -> DecodeError {
    DecodeError::new(
        4 * i as u64,
        format!(
            "word 0x{w:08x} has type 0x{:x}, which is not an EVT 2.0 word type (expected 0x0, \
             0x1, 0x8, 0xA, 0xE or 0xF; is this EVT 3.0 data?)",
            w >> 28
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le(words: &[u32]) -> Vec<u8> {
        words.iter().flat_map(|w| w.to_le_bytes()).collect()
    }

    fn cd(on: bool, low: u32, x: u32, y: u32) -> u32 {
        ((on as u32) << 28) | (low << 22) | (x << 11) | y
    }

    #[test]
    fn decodes_words_and_wraps() {
        let bytes = le(&[
            cd(true, 1, 1, 1), // before time: skipped
            0x8000_0010,
            cd(true, 5, 7, 3),
            0xA000_0000 | (2 << 22) | (4 << 8) | 1,
            0xE000_0000,
            0x8FFF_FFFF,
            cd(false, 63, 0, 0),
            0x8000_0001, // wrap
            cd(false, 0, 639, 479),
        ]);
        let mut d = Evt2Decoder::new(640, 480);
        let mut out = EventChunk::default();
        d.decode(&bytes, &mut out).unwrap();
        assert_eq!(d.skipped_words(), 1);
        assert_eq!(out.x, vec![7, 0, 639]);
        assert_eq!(out.polarity, vec![true, false, false]);
        assert_eq!(
            out.t_ns,
            vec![
                (16 * 64 + 5) * 1000,
                ((0x0FFF_FFFFi64 << 6) + 63) * 1000,
                (((1i64 << 28) + 1) << 6) * 1000
            ]
        );
        assert_eq!(out.triggers.len(), 1);
        assert_eq!(
            (out.triggers[0].t_ns, out.triggers[0].id),
            ((16 * 64 + 2) * 1000, 4)
        );
    }

    #[test]
    fn rejects_foreign_words_and_bad_lengths() {
        let mut out = EventChunk::default();
        let e = Evt2Decoder::new(8, 8)
            .decode(&le(&[0x8000_0000, 0x3000_0000]), &mut out)
            .unwrap_err();
        assert_eq!(e.offset, 4);
        let e = Evt2Decoder::new(8, 8)
            .decode(&le(&[0x8000_0000, cd(true, 0, 8, 0)]), &mut out)
            .unwrap_err();
        assert!(e.what.contains("outside"), "{e}");
        assert!(Evt2Decoder::new(8, 8).decode(&[0; 6], &mut out).is_err());
    }
}
