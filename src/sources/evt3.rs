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

use std::mem::MaybeUninit;

use super::DecodeError;
use super::events::{EventChunk, TriggerEvent};

/// Words decoded between two reservations of output capacity.
const SUB_BLOCK_WORDS: usize = 4096;

/// For each byte value, the positions of its set bits in increasing order (padded with 0).
const BIT_POSITIONS: [[u8; 8]; 256] = {
    let mut t = [[0u8; 8]; 256];
    let mut b = 0;
    while b < 256 {
        let (mut k, mut i) = (0, 0);
        while i < 8 {
            if b & (1 << i) != 0 {
                t[b][k] = i as u8;
                k += 1;
            }
            i += 1;
        }
        b += 1;
    }
    t
};

/// Largest number of 24-bit time wraps accepted; keeps `t_ns` well inside `i64`
/// (2²⁸ · 2²⁴ µs ≈ 142 years).
const MAX_LOOPS: i64 = 1 << 28;

/// Streaming EVT 3.0 decoder. The state (time base, row, vector base, polarity) carries over
/// between [`decode`](Self::decode) calls, so consecutive buffers (the packets of a ROS
/// stream, the blocks of a file) can be decoded one after another.
///
/// ```
/// use rigcal::sources::{EventChunk, evt3::Evt3Decoder};
///
/// // TIME_HIGH 1, TIME_LOW 2, row 3, base x 16 (ON), VECT_12 with bits 0 and 2.
/// let words: [u16; 5] = [0x8001, 0x6002, 0x0003, 0x3810, 0x4005];
/// let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
/// let mut decoder = Evt3Decoder::new(1280, 720);
/// let mut events = EventChunk::default();
/// decoder.decode(&bytes, &mut events)?;
/// assert_eq!(events.x, [16, 18]);
/// assert_eq!(events.t_ns, [4_098_000, 4_098_000]); // (1 << 12 | 2) µs
/// # Ok::<(), rigcal::sources::DecodeError>(())
/// ```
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
    drop_out_of_range: bool,
    dropped_out_of_range: u64,
}

impl Evt3Decoder {
    /// A decoder for a `width` × `height` sensor. An event with `x ≥ width` or `y ≥ height`
    /// is a [`DecodeError`] (see [`set_drop_out_of_range`](Self::set_drop_out_of_range) for
    /// the lenient alternative).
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
            drop_out_of_range: false,
            dropped_out_of_range: 0,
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

    /// Drop events outside the sensor (counting them in
    /// [`dropped_out_of_range`](Self::dropped_out_of_range)) instead of returning an error —
    /// what `event_camera_codecs` and OpenEB do with such events. Default `false`: a stream
    /// with coordinates beyond its stated geometry is an error.
    pub fn set_drop_out_of_range(&mut self, drop: bool) {
        self.drop_out_of_range = drop;
    }

    /// Events dropped for lying outside the sensor (only with
    /// [`set_drop_out_of_range`](Self::set_drop_out_of_range)).
    pub fn dropped_out_of_range(&self) -> u64 {
        self.dropped_out_of_range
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
        if !bytes.len().is_multiple_of(2) {
            return Err(DecodeError::new(
                bytes.len() as u64 - 1,
                format!(
                    "EVT 3.0 data is made of 2-byte words, but the buffer has {} bytes (a \
                     truncated last word)",
                    bytes.len()
                ),
            ));
        }
        let mut first = 0usize;
        if !self.has_time_high {
            for (i, w) in bytes.chunks_exact(2).enumerate() {
                let w = u16::from_le_bytes([w[0], w[1]]);
                if w >> 12 == 0x8 {
                    self.has_time_high = true;
                    self.time_high = w & 0xFFF;
                    self.update_time();
                    first = i + 1;
                    break;
                }
                if matches!(w >> 12, 0x1 | 0x9 | 0xB | 0xC) {
                    return Err(bad_type(i, w));
                }
                self.skipped_words += 1;
                first = i + 1;
            }
        }
        let mut word0 = first;
        for sub in bytes[2 * first..].chunks(2 * SUB_BLOCK_WORDS) {
            self.decode_sub_block(sub, word0, out)?;
            word0 += sub.len() / 2;
        }
        Ok(())
    }

    /// Decodes up to [`SUB_BLOCK_WORDS`] words whose first is word `word0` of the caller's
    /// buffer.
    ///
    /// The hot loop writes into the vectors' spare capacity, reserved beforehand for the
    /// worst case (12 events per word plus one vector's slack), through fixed-size array
    /// views: one bounds check per word rather than per event, and vector words store their
    /// row, time and polarity as straight-line 12-wide writes that the compiler vectorises.
    /// Columns of a mask come from a table of bit positions per byte. The lengths are set
    /// once at the end, to the number of slots written in order.
    fn decode_sub_block(
        &mut self,
        bytes: &[u8],
        word0: usize,
        out: &mut EventChunk,
    ) -> Result<(), DecodeError> {
        let n_words = bytes.len() / 2;
        let slack = n_words * 12 + 32;
        out.x.reserve(slack);
        out.y.reserve(slack);
        out.t_ns.reserve(slack);
        out.polarity.reserve(slack);
        let len0 = out.len();
        let sx = &mut out.x.spare_capacity_mut()[..slack];
        let sy = &mut out.y.spare_capacity_mut()[..slack];
        let st = &mut out.t_ns.spare_capacity_mut()[..slack];
        let sp = &mut out.polarity.spare_capacity_mut()[..slack];
        let (width, height) = (self.width, self.height);
        let (mut y, mut base_x, mut polarity, mut t_ns) =
            (self.y, self.base_x, self.polarity, self.t_ns);
        let mut k = 0usize;
        let mut err = None;
        let (lenient, mut dropped) = (self.drop_out_of_range, 0u64);
        for (i, w) in bytes.chunks_exact(2).enumerate() {
            let w = u16::from_le_bytes([w[0], w[1]]);
            match w >> 12 {
                0x0 => y = w & 0x7FF,
                0x2 => {
                    let x = w & 0x7FF;
                    if x >= width || y >= height {
                        if lenient {
                            dropped += 1;
                            continue;
                        }
                        err = Some(out_of_range(word0 + i, x as u32, y, width, height));
                        break;
                    }
                    sx[k].write(x);
                    sy[k].write(y);
                    st[k].write(t_ns);
                    sp[k].write(w & 0x800 != 0);
                    k += 1;
                }
                0x3 => {
                    base_x = w & 0x7FF;
                    polarity = w & 0x800 != 0;
                }
                kind @ (0x4 | 0x5) => {
                    let mut mask = if kind == 0x4 { w & 0xFFF } else { w & 0xFF };
                    if mask != 0 {
                        let top = base_x as u32 + 15 - mask.leading_zeros();
                        if top >= width as u32 || y >= height {
                            if !lenient {
                                err = Some(out_of_range(word0 + i, top, y, width, height));
                                break;
                            }
                            let inside = if y >= height {
                                0
                            } else {
                                // Columns base_x + b < width are kept.
                                let n = (width as u32).saturating_sub(base_x as u32).min(16);
                                ((1u32 << n) - 1) as u16
                            };
                            dropped += (mask & !inside).count_ones() as u64;
                            mask &= inside;
                        }
                    }
                    if mask != 0 {
                        // k ≤ 12·i, so k + 16 ≤ slack (reserved above).
                        let dy: &mut [MaybeUninit<u16>; 12] =
                            (&mut sy[k..k + 12]).try_into().expect("slice of length 12");
                        let dt: &mut [MaybeUninit<i64>; 12] =
                            (&mut st[k..k + 12]).try_into().expect("slice of length 12");
                        let dp: &mut [MaybeUninit<bool>; 12] =
                            (&mut sp[k..k + 12]).try_into().expect("slice of length 12");
                        for s in dy {
                            s.write(y);
                        }
                        for s in dt {
                            s.write(t_ns);
                        }
                        for s in dp {
                            s.write(polarity);
                        }
                        let lo = (mask & 0xFF) as usize;
                        let dx: &mut [MaybeUninit<u16>; 8] =
                            (&mut sx[k..k + 8]).try_into().expect("slice of length 8");
                        for (s, &o) in dx.iter_mut().zip(&BIT_POSITIONS[lo]) {
                            s.write(base_x + o as u16);
                        }
                        k += lo.count_ones() as usize;
                        let hi = (mask >> 8) as usize;
                        let dx: &mut [MaybeUninit<u16>; 4] =
                            (&mut sx[k..k + 4]).try_into().expect("slice of length 4");
                        for (s, &o) in dx.iter_mut().zip(&BIT_POSITIONS[hi]) {
                            s.write(base_x + 8 + o as u16);
                        }
                        k += hi.count_ones() as usize;
                    }
                    base_x = base_x.saturating_add(if kind == 0x4 { 12 } else { 8 });
                }
                0x6 => {
                    self.time_low = w & 0xFFF;
                    self.update_time();
                    t_ns = self.t_ns;
                }
                0x8 => {
                    let high = w & 0xFFF;
                    if self.time_high >= high + 2048 {
                        if self.loops >= MAX_LOOPS {
                            err = Some(DecodeError::new(
                                2 * (word0 + i) as u64,
                                "more than 2^28 EVT 3.0 time wraps; expected a time below 142 \
                                 years",
                            ));
                            break;
                        }
                        self.loops += 1;
                    }
                    self.time_high = high;
                    self.update_time();
                    t_ns = self.t_ns;
                }
                0xA => out.triggers.push(TriggerEvent {
                    t_ns,
                    id: ((w >> 8) & 0xF) as u8,
                    polarity: w & 1 != 0,
                }),
                0x7 | 0xD | 0xE | 0xF => {}
                _ => {
                    err = Some(bad_type(word0 + i, w));
                    break;
                }
            }
        }
        // SAFETY: slots `len0..len0 + k` of each vector were written above, in order: every
        // event increments `k` only after its x, y, t and polarity slots at index `k` (and,
        // for vectors, up to `k + popcount`) were written, and `len0 + k ≤ capacity` because
        // `k ≤ slack` slots were reserved beyond `len0`.
        unsafe {
            out.x.set_len(len0 + k);
            out.y.set_len(len0 + k);
            out.t_ns.set_len(len0 + k);
            out.polarity.set_len(len0 + k);
        }
        (self.y, self.base_x, self.polarity) = (y, base_x, polarity);
        self.dropped_out_of_range += dropped;
        err.map_or(Ok(()), Err)
    }
}

#[cold]
fn out_of_range(i: usize, x: u32, y: u16, width: u16, height: u16) -> DecodeError {
    DecodeError::new(
        2 * i as u64,
        format!(
            "EVT 3.0 event at x {x}, y {y} is outside the {width}x{height} sensor (wrong geometry in \
             the header, or corrupt data)"
        ),
    )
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
    fn lenient_mode_drops_and_counts_out_of_range_events() {
        // Row 3 ok: x 5 ok, x 16 out; vector from 12: bits 0..=5 -> 12..17, 16 and 17 out.
        // Then row 20 (out): single and vector events all dropped.
        let bytes = le(&[
            0x8000, 0x0003, 0x2005, 0x2010, 0x300C, 0x403F, 0x0014, 0x2001, 0x3000, 0x4003,
        ]);
        let mut d = Evt3Decoder::new(16, 16);
        let mut out = EventChunk::default();
        assert!(d.clone().decode(&bytes, &mut out).is_err());
        out.clear();
        d.set_drop_out_of_range(true);
        d.decode(&bytes, &mut out).unwrap();
        assert_eq!(out.x, vec![5, 12, 13, 14, 15]);
        assert_eq!(d.dropped_out_of_range(), 1 + 2 + 1 + 2);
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
