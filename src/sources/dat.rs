//! Prophesee / Chronocam `.dat`: `%` header lines, an event type and size byte, then records.
//!
//! After the header (`% Data file containing …`, `% Version 2`, optional `% Width` /
//! `% Height` or `% geometry`) come one byte of event type and one of event size (from
//! version 2 on; version 1 files have neither and use 8-byte CD records). Each CD record
//! (types `0x00` Event2d and `0x0C` EventCD) is `u32 t_µs` then `u32 addr` with
//! `x = addr & 0x3FFF`, `y = (addr >> 14) & 0x3FFF`, `p = addr >> 28`; larger records carry
//! extra fields after these 8 bytes, which are skipped. The 32-bit µs time wraps every 71.6
//! minutes; a drop of more than half its range counts a wrap.

use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::events::{
    EventChunk, EventFormat, EventStream, Resolution, open_with_len, read_full, read_head,
};
use super::raw_header::{MAX_HEADER_BYTES, header_len};
use super::seek_index::{BlockSource, IndexedStream};
use super::{DecodeError, SourceError};

/// Records decoded per block.
const BLOCK_RECORDS: usize = 1 << 16;

/// Decoder state between blocks: the last time and the number of 32-bit wraps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DatState {
    last_ts: u32,
    loops: i64,
}

/// Decodes whole DAT CD records (each `record_size` ≥ 8 bytes), appending to `out`.
/// `resolution`, when given, bounds `x` and `y`. Offsets in errors are relative to `bytes`.
pub fn decode_dat_records(
    bytes: &[u8],
    record_size: usize,
    resolution: Option<Resolution>,
    state: &mut DatState,
    out: &mut EventChunk,
) -> Result<(), DecodeError> {
    if record_size < 8 {
        return Err(DecodeError::new(
            0,
            format!("DAT record size {record_size} is below 8"),
        ));
    }
    if !bytes.len().is_multiple_of(record_size) {
        let whole = bytes.len() - bytes.len() % record_size;
        return Err(DecodeError::new(
            whole as u64,
            format!(
                "the file ends inside a record: {} trailing bytes, records are {record_size} bytes",
                bytes.len() - whole
            ),
        ));
    }
    let (w, h) = resolution.map_or((1 << 14, 1 << 14), |r| (r.width as u32, r.height as u32));
    out.x.reserve(bytes.len() / record_size);
    out.y.reserve(bytes.len() / record_size);
    out.t_ns.reserve(bytes.len() / record_size);
    out.polarity.reserve(bytes.len() / record_size);
    for (i, r) in bytes.chunks_exact(record_size).enumerate() {
        let ts = u32::from_le_bytes([r[0], r[1], r[2], r[3]]);
        let addr = u32::from_le_bytes([r[4], r[5], r[6], r[7]]);
        let (x, y, p) = (addr & 0x3FFF, (addr >> 14) & 0x3FFF, addr >> 28);
        if x >= w || y >= h {
            return Err(DecodeError::new(
                (i * record_size) as u64,
                format!("DAT event at x {x}, y {y} is outside the {w}x{h} sensor of the header"),
            ));
        }
        if p > 1 {
            return Err(DecodeError::new(
                (i * record_size) as u64,
                format!("DAT event polarity {p}; expected 0 or 1"),
            ));
        }
        if state.last_ts > ts && state.last_ts - ts > 1 << 31 {
            // At most one wrap per record, so ≤ 2^61 records would be needed to overflow.
            state.loops += 1;
        }
        state.last_ts = ts;
        let t_us = (state.loops << 32) | ts as i64;
        out.push(x as u16, y as u16, t_us.saturating_mul(1000), p == 1);
    }
    Ok(())
}

struct DatSource {
    path: PathBuf,
    file: File,
    resolution: Option<Resolution>,
    record_size: usize,
    len: u64,
    position: u64,
    state: DatState,
    buf: Vec<u8>,
}

impl BlockSource for DatSource {
    type State = DatState;

    fn format(&self) -> EventFormat {
        EventFormat::Dat
    }

    fn resolution(&self) -> Option<Resolution> {
        self.resolution
    }

    fn position(&self) -> u64 {
        self.position
    }

    fn state(&self) -> DatState {
        self.state
    }

    fn restore(&mut self, position: u64, state: &DatState) -> Result<(), SourceError> {
        self.position = position;
        self.state = *state;
        Ok(())
    }

    fn decode_block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        if self.position >= self.len {
            return Ok(false);
        }
        let want = (self.len - self.position).min((BLOCK_RECORDS * self.record_size) as u64);
        self.buf.resize(want as usize, 0);
        self.file
            .seek(SeekFrom::Start(self.position))
            .map_err(|e| SourceError::io(&self.path, e))?;
        let n =
            read_full(&mut self.file, &mut self.buf).map_err(|e| SourceError::io(&self.path, e))?;
        if n == 0 {
            return Ok(false);
        }
        decode_dat_records(
            &self.buf[..n],
            self.record_size,
            self.resolution,
            &mut self.state,
            out,
        )
        .map_err(|e| SourceError::corrupt(&self.path, self.position, e))?;
        self.position += n as u64;
        Ok(true)
    }
}

/// Streaming reader of a Prophesee `.dat` CD file, with seeking.
pub struct DatReader {
    inner: IndexedStream<DatSource>,
}

impl DatReader {
    /// Opens `path` and parses its header.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        let (mut file, len) = open_with_len(&path)?;
        let head = read_head(&mut file, &path, len, MAX_HEADER_BYTES + 2)?;
        let hlen = header_len(&head).map_err(|e| SourceError::corrupt(&path, 0, e))?;
        let (mut version, mut width, mut height, mut geometry) = (None, None, None, None);
        for line in head[..hlen].split(|&c| c == b'\n') {
            let text = String::from_utf8_lossy(line);
            let mut words = text.trim_start_matches('%').split_whitespace();
            match (words.next(), words.next()) {
                (Some("Version"), Some(v)) => version = v.parse::<u32>().ok(),
                (Some("Width"), Some(v)) => width = v.parse::<u16>().ok(),
                (Some("Height"), Some(v)) => height = v.parse::<u16>().ok(),
                (Some("geometry"), Some(v)) => {
                    geometry = v.split_once('x').and_then(|(w, h)| {
                        Some(Resolution {
                            width: w.parse().ok()?,
                            height: h.parse().ok()?,
                        })
                    })
                }
                _ => {}
            }
        }
        let resolution = geometry.or(match (width, height) {
            (Some(width), Some(height)) => Some(Resolution { width, height }),
            _ => None,
        });
        let (record_size, body) = if version.unwrap_or(2) >= 2 {
            let (Some(&kind), Some(&size)) = (head.get(hlen), head.get(hlen + 1)) else {
                return Err(SourceError::Corrupt {
                    path,
                    offset: hlen as u64,
                    what: "the file ends after its header; expected the event type and size bytes"
                        .into(),
                });
            };
            if kind != 0x00 && kind != 0x0C {
                return Err(SourceError::Unsupported {
                    path,
                    what: format!(
                        "DAT event type 0x{kind:02x} at byte {hlen}; rigcal reads CD events \
                         (types 0x00 and 0x0C)"
                    ),
                });
            }
            if size < 8 {
                return Err(SourceError::Corrupt {
                    path,
                    offset: hlen as u64 + 1,
                    what: format!("DAT event size {size}; expected at least 8 bytes"),
                });
            }
            (size as usize, hlen as u64 + 2)
        } else {
            (8, hlen as u64)
        };
        Ok(DatReader {
            inner: IndexedStream::new(DatSource {
                path,
                file,
                resolution,
                record_size,
                len,
                position: body,
                state: DatState::default(),
                buf: Vec::new(),
            }),
        })
    }
}

impl EventStream for DatReader {
    fn format(&self) -> EventFormat {
        EventFormat::Dat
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
