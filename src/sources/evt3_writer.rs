//! EVT 3.0 encoder and Prophesee `.raw` writer.
//!
//! The encoder writes the words a Prophesee sensor would: TIME_HIGH / TIME_LOW when the time
//! changes, EVT_ADDR_Y when the row changes, and for each run of events with the same time,
//! row and polarity and increasing `x`, a VECT_BASE_X followed by VECT_12 / VECT_8 masks (an
//! isolated event becomes one EVT_ADDR_X). The 24-bit time wraps are written so that
//! [`Evt3Decoder`](super::evt3::Evt3Decoder) — and OpenEB, whose wrap rule it shares — counts
//! them: a TIME_HIGH that falls by at least 2048 steps is a wrap, so a gap that crosses a wrap
//! gets intermediate TIME_HIGH words (two per 16.78 s wrap at most). Every TIME_HIGH is
//! followed by a TIME_LOW, so decoders that reset the low bits on a new TIME_HIGH (OpenEB)
//! read the same times.
//!
//! Times are whole microseconds: `t_ns` is floored to µs (EVT 3.0 has no finer unit), so
//! events with `t_ns % 1000 == 0` survive encode → decode unchanged.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::events::{EventChunk, EventFormat, Resolution, TriggerEvent};
use super::raw_header::write_raw_header;

/// Largest time the encoder accepts: 2²⁸ wraps of 2²⁴ µs, the decoder's bound.
const MAX_T_US: i64 = (1i64 << 52) - 1;

/// An event the encoder cannot write.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("event {index} of the chunk: {what}")]
pub struct EncodeError {
    /// Index of the event (or, for triggers, `trigger N`) in the chunk given to `encode`.
    pub index: String,
    /// What is wrong and what is allowed.
    pub what: String,
}

/// Streaming EVT 3.0 encoder; state carries over between [`encode`](Self::encode) calls.
#[derive(Clone, Debug)]
pub struct Evt3Encoder {
    width: u16,
    height: u16,
    /// Absolute time-high index (`t_µs >> 12`) the decoder holds, once one was written.
    high: Option<i64>,
    low: u16,
    y: Option<u16>,
    /// Last time written, in µs (to check ordering across calls).
    last_us: i64,
}

#[inline]
fn word(out: &mut Vec<u8>, w: u16) {
    out.extend_from_slice(&w.to_le_bytes());
}

impl Evt3Encoder {
    /// An encoder for a `width` × `height` sensor (at most 2048 × 2048, the EVT 3.0 limit).
    pub fn new(width: u16, height: u16) -> Self {
        Evt3Encoder {
            width: width.min(2048),
            height: height.min(2048),
            high: None,
            low: 0,
            y: None,
            last_us: 0,
        }
    }

    /// Writes the TIME_HIGH / TIME_LOW words that bring the decoder to `us`.
    fn set_time(&mut self, us: i64, out: &mut Vec<u8>) {
        let target = us >> 12;
        let low = (us & 0xFFF) as u16;
        let mut changed = false;
        let mut cur = match self.high {
            Some(h) => h,
            None => {
                // The first TIME_HIGH starts the decoder at loop 0.
                let first = if target >> 12 == 0 { target } else { 0 };
                word(out, 0x8000 | first as u16);
                changed = true;
                first
            }
        };
        while cur != target {
            let (cur_loop, target_loop) = (cur >> 12, target >> 12);
            let next = if cur_loop == target_loop {
                target
            } else if cur & 0xFFF >= 2048 {
                // Falling from ≥ 2048 to 0 is read as a wrap.
                (cur_loop + 1) << 12
            } else {
                (cur_loop << 12) | 0xFFF
            };
            word(out, 0x8000 | (next & 0xFFF) as u16);
            cur = next;
            changed = true;
        }
        self.high = Some(cur);
        if changed || low != self.low {
            word(out, 0x6000 | low);
            self.low = low;
        }
    }

    fn check_time(&self, t_ns: i64, index: impl Fn() -> String) -> Result<i64, EncodeError> {
        let us = t_ns.div_euclid(1000);
        if !(0..=MAX_T_US).contains(&us) {
            return Err(EncodeError {
                index: index(),
                what: format!("time {t_ns} ns is outside 0..2^52 µs, the EVT 3.0 range"),
            });
        }
        if us < self.last_us {
            return Err(EncodeError {
                index: index(),
                what: format!(
                    "time {t_ns} ns is before the previous event ({} µs); events must be sorted \
                     by time",
                    self.last_us
                ),
            });
        }
        Ok(us)
    }

    /// Appends the EVT 3.0 words for `chunk` to `out`. Events must be sorted by time (also
    /// across calls); triggers are merged in by time. Nothing is written for a chunk that
    /// fails (the error names the first bad event).
    pub fn encode(&mut self, chunk: &EventChunk, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        let n = chunk.len();
        if chunk.x.len() != n || chunk.y.len() != n || chunk.polarity.len() != n {
            return Err(EncodeError {
                index: "all".into(),
                what: "x, y, t_ns and polarity differ in length".into(),
            });
        }
        // Validate first so that a failing chunk writes nothing.
        let mut check = self.clone();
        let mut ti = 0;
        let mut last_checked = None;
        for i in 0..n {
            while ti < chunk.triggers.len() && chunk.triggers[ti].t_ns <= chunk.t_ns[i] {
                check.check_trigger(&chunk.triggers[ti], ti)?;
                last_checked = None;
                ti += 1;
            }
            if last_checked != Some(chunk.t_ns[i]) {
                check.last_us = check.check_time(chunk.t_ns[i], || i.to_string())?;
                last_checked = Some(chunk.t_ns[i]);
            }
            if chunk.x[i] >= self.width || chunk.y[i] >= self.height {
                return Err(EncodeError {
                    index: i.to_string(),
                    what: format!(
                        "x {}, y {} is outside the {}x{} sensor",
                        chunk.x[i], chunk.y[i], self.width, self.height
                    ),
                });
            }
        }
        for (k, tr) in chunk.triggers.iter().enumerate().skip(ti) {
            check.check_trigger(tr, k)?;
        }

        out.reserve(n + 16);
        let mut ti = 0;
        let mut i = 0;
        while i < n {
            while ti < chunk.triggers.len() && chunk.triggers[ti].t_ns <= chunk.t_ns[i] {
                self.trigger(&chunk.triggers[ti], out);
                ti += 1;
            }
            let us = chunk.t_ns[i].div_euclid(1000);
            self.set_time(us, out);
            self.last_us = us;
            let (y, p) = (chunk.y[i], chunk.polarity[i]);
            if self.y != Some(y) {
                word(out, y);
                self.y = Some(y);
            }
            // The run: same µs, row and polarity, strictly increasing x (times are sorted, so
            // "same µs" is "before the next µs").
            let next_us_ns = (us + 1) * 1000;
            let mut j = i + 1;
            while j < n
                && chunk.y[j] == y
                && chunk.polarity[j] == p
                && chunk.t_ns[j] < next_us_ns
                && chunk.x[j] > chunk.x[j - 1]
                && chunk
                    .triggers
                    .get(ti)
                    .is_none_or(|t| t.t_ns > chunk.t_ns[j])
            {
                j += 1;
            }
            let pol = (p as u16) << 11;
            if j == i + 1 {
                word(out, 0x2000 | pol | chunk.x[i]);
            } else {
                let xs = &chunk.x[i..j];
                let mut k = 0;
                let mut base = xs[0];
                word(out, 0x3000 | pol | base);
                while k < xs.len() {
                    if xs[k] >= base + 12 {
                        base = xs[k];
                        word(out, 0x3000 | pol | base);
                    }
                    let mut mask = 0u16;
                    let mut m = k;
                    while m < xs.len() && xs[m] < base + 12 {
                        mask |= 1 << (xs[m] - base);
                        m += 1;
                    }
                    // A mask that fits in 8 bits, at the end of the run, goes in a VECT_8.
                    if m == xs.len() && mask < 0x100 {
                        word(out, 0x5000 | mask);
                        base += 8;
                    } else {
                        word(out, 0x4000 | mask);
                        base += 12;
                    }
                    k = m;
                }
            }
            i = j;
        }
        for tr in &chunk.triggers[ti..] {
            self.trigger(tr, out);
        }
        Ok(())
    }

    fn check_trigger(&mut self, tr: &TriggerEvent, k: usize) -> Result<(), EncodeError> {
        self.last_us = self.check_time(tr.t_ns, || format!("trigger {k}"))?;
        if tr.id > 15 {
            return Err(EncodeError {
                index: format!("trigger {k}"),
                what: format!("trigger id {} does not fit EVT 3.0's 4 bits", tr.id),
            });
        }
        Ok(())
    }

    fn trigger(&mut self, tr: &TriggerEvent, out: &mut Vec<u8>) {
        let us = tr.t_ns.div_euclid(1000);
        self.set_time(us, out);
        self.last_us = us;
        word(out, 0xA000 | ((tr.id as u16) << 8) | tr.polarity as u16);
    }
}

/// Encodes one chunk from a fresh encoder.
pub fn encode_evt3(chunk: &EventChunk, resolution: Resolution) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::new();
    Evt3Encoder::new(resolution.width, resolution.height).encode(chunk, &mut out)?;
    Ok(out)
}

/// An error writing a `.raw` file.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// An event cannot be encoded.
    #[error("{}: {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The event and the problem.
        #[source]
        source: EncodeError,
    },
}

/// Writes a Prophesee EVT 3.0 `.raw` file: a header Metavision reads (`% evt 3.0`,
/// `% format EVT3;height=…;width=…`, `% geometry`, `% end`), then the encoded chunks.
pub struct RawFileWriter {
    path: PathBuf,
    out: BufWriter<File>,
    encoder: Evt3Encoder,
    buf: Vec<u8>,
}

impl RawFileWriter {
    /// Creates (or truncates) `path` and writes the header.
    pub fn create(path: impl AsRef<Path>, resolution: Resolution) -> Result<Self, WriteError> {
        let path = path.as_ref().to_path_buf();
        let io = |e| WriteError::Io {
            path: path.clone(),
            source: e,
        };
        let file = File::create(&path).map_err(io)?;
        let mut out = BufWriter::with_capacity(1 << 20, file);
        out.write_all(write_raw_header(EventFormat::Evt3, resolution).as_bytes())
            .map_err(io)?;
        Ok(RawFileWriter {
            encoder: Evt3Encoder::new(resolution.width, resolution.height),
            path,
            out,
            buf: Vec::new(),
        })
    }

    /// Encodes and writes `chunk` (time-sorted, continuing the previous chunks).
    pub fn write_chunk(&mut self, chunk: &EventChunk) -> Result<(), WriteError> {
        self.buf.clear();
        self.encoder
            .encode(chunk, &mut self.buf)
            .map_err(|e| WriteError::Encode {
                path: self.path.clone(),
                source: e,
            })?;
        self.out.write_all(&self.buf).map_err(|e| WriteError::Io {
            path: self.path.clone(),
            source: e,
        })
    }

    /// Flushes and closes the file.
    pub fn finish(mut self) -> Result<(), WriteError> {
        self.out.flush().map_err(|e| WriteError::Io {
            path: self.path.clone(),
            source: e,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::evt3::Evt3Decoder;
    use super::*;

    const R: Resolution = Resolution {
        width: 1280,
        height: 720,
    };

    fn round_trip(c: &EventChunk) -> (EventChunk, usize) {
        let bytes = encode_evt3(c, R).unwrap();
        let mut out = EventChunk::default();
        Evt3Decoder::new(R.width, R.height)
            .decode(&bytes, &mut out)
            .unwrap();
        (out, bytes.len() / 2)
    }

    #[test]
    fn runs_become_vectors() {
        let mut c = EventChunk::default();
        for x in [100, 101, 103, 111, 112, 140, 141, 147] {
            c.push(x, 5, 7_000, true);
        }
        let (out, words) = round_trip(&c);
        assert_eq!(out, c);
        // TIME_HIGH, TIME_LOW, ADDR_Y, BASE 100, VECT_12 (100..111), VECT_12 (112),
        // BASE 140, VECT_8 (140..147).
        assert_eq!(words, 8);
    }

    #[test]
    fn long_gaps_cross_wraps() {
        let mut c = EventChunk::default();
        let wrap_us = 1i64 << 24;
        for (k, t_us) in [
            0,
            5,
            wrap_us - 1,
            wrap_us,
            3 * wrap_us + 17,
            40 * wrap_us + 2048 * 4096,
        ]
        .into_iter()
        .enumerate()
        {
            c.push(k as u16, 0, t_us * 1000, false);
        }
        c.triggers.push(TriggerEvent {
            t_ns: 3 * wrap_us * 1000,
            id: 15,
            polarity: true,
        });
        let (out, _) = round_trip(&c);
        assert_eq!(out, c);
    }

    /// A burst: events with one time, row and polarity at increasing columns (a vector run),
    /// after a time step; optionally a trigger after it.
    type Burst = (
        i64,
        u16,
        bool,
        std::collections::BTreeSet<u16>,
        Option<(u8, bool)>,
    );

    fn bursts() -> impl proptest::strategy::Strategy<Value = Vec<Burst>> {
        use proptest::prelude::*;
        let dt = prop_oneof![
            4 => Just(0i64),
            4 => 0i64..16,
            2 => 0i64..20_000,
            1 => (1i64 << 23)..(1i64 << 26), // crosses 24-bit wraps
        ];
        let xs = proptest::collection::btree_set(0u16..1280, 1..30);
        let trig = proptest::option::weighted(0.1, (0u8..16, any::<bool>()));
        proptest::collection::vec((dt, 0u16..720, any::<bool>(), xs, trig), 0..60)
    }

    fn chunk_of(bursts: &[Burst]) -> EventChunk {
        let mut c = EventChunk::default();
        let mut t = 0i64;
        for (dt, y, p, xs, trig) in bursts {
            t += dt;
            for &x in xs {
                c.push(x, *y, t * 1000, *p);
            }
            if let Some((id, pol)) = trig {
                c.triggers.push(TriggerEvent {
                    t_ns: t * 1000,
                    id: *id,
                    polarity: *pol,
                });
            }
        }
        c
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]

        /// Encode → decode gives back every event and trigger, also when the encoded bytes
        /// are decoded in two pieces and the events were encoded in two calls.
        #[test]
        fn encode_decode_round_trips(b in bursts(), split_frac in 0.0f64..1.0) {
            let c = chunk_of(&b);
            let bytes = encode_evt3(&c, R).unwrap();
            let mut out = EventChunk::default();
            let mut d = Evt3Decoder::new(R.width, R.height);
            let split = ((bytes.len() / 2) as f64 * split_frac) as usize * 2;
            d.decode(&bytes[..split], &mut out).unwrap();
            d.decode(&bytes[split..], &mut out).unwrap();
            proptest::prop_assert_eq!(&out, &c);

            // Two encode calls continue one stream.
            let k = (c.len() as f64 * split_frac) as usize;
            let first = EventChunk {
                x: c.x[..k].to_vec(),
                y: c.y[..k].to_vec(),
                t_ns: c.t_ns[..k].to_vec(),
                polarity: c.polarity[..k].to_vec(),
                triggers: Vec::new(),
            };
            let second = EventChunk {
                x: c.x[k..].to_vec(),
                y: c.y[k..].to_vec(),
                t_ns: c.t_ns[k..].to_vec(),
                polarity: c.polarity[k..].to_vec(),
                triggers: Vec::new(),
            };
            let mut enc = Evt3Encoder::new(R.width, R.height);
            let mut bytes2 = Vec::new();
            enc.encode(&first, &mut bytes2).unwrap();
            enc.encode(&second, &mut bytes2).unwrap();
            let mut out2 = EventChunk::default();
            Evt3Decoder::new(R.width, R.height).decode(&bytes2, &mut out2).unwrap();
            proptest::prop_assert_eq!(&out2.t_ns, &c.t_ns);
            proptest::prop_assert_eq!(&out2.x, &c.x);
        }
    }

    #[test]
    fn synthetic_edge_vectorises() {
        let c = super::super::synthetic_events::moving_edge(R, 200_000, 7);
        let (out, words) = round_trip(&c);
        assert_eq!(out, c);
        let per_word = c.len() as f64 / words as f64;
        assert!(per_word > 2.5, "{per_word} events per word");
    }

    #[test]
    fn rejects_unsorted_and_out_of_range() {
        let mut c = EventChunk::default();
        c.push(1, 1, 2000, true);
        c.push(1, 1, 1000, true);
        let e = encode_evt3(&c, R).unwrap_err();
        assert_eq!(e.index, "1");
        let mut c = EventChunk::default();
        c.push(1280, 1, 0, true);
        assert!(encode_evt3(&c, R).is_err());
        let mut c = EventChunk::default();
        c.push(0, 0, -1, true);
        assert!(encode_evt3(&c, R).is_err());
    }
}
