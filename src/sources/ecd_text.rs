//! Event Camera Dataset text: one event per line, `t x y p`, `t` in seconds.
//!
//! The format of the ECD / "IJRR dataset" (`events.txt`): whitespace-separated decimal
//! seconds, integer column and row, and polarity `0`/`1` (`-1` is read as OFF too). Blank lines
//! and lines starting with `#` are skipped. The time is converted to nanoseconds from its
//! decimal digits — no floating point — rounding half up at the 10th fractional digit, so
//! `13.595874999000001` becomes exactly 13 595 874 999 ns. The text carries no resolution.

use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::events::{EventChunk, EventFormat, EventStream, Resolution, open_with_len, read_full};
use super::seek_index::{BlockSource, IndexedStream};
use super::{DecodeError, SourceError};

/// Bytes read per block; a line may not be longer.
const BLOCK_BYTES: usize = 1 << 20;

/// One parsed line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EcdEvent {
    /// Time in ns.
    pub t_ns: i64,
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// `true` for ON.
    pub polarity: bool,
}

/// Parses decimal seconds (`12`, `12.5`, `0.000001`) into nanoseconds, rounding half up at the
/// tenth fractional digit. Returns `None` for anything else (signs, exponents, empty parts).
pub fn parse_seconds_ns(s: &[u8]) -> Option<i64> {
    let (int, frac) = match s.iter().position(|&c| c == b'.') {
        Some(p) => (&s[..p], &s[p + 1..]),
        None => (s, &s[s.len()..]),
    };
    if int.is_empty() && frac.is_empty() {
        return None;
    }
    if int.len() > 10 || !int.iter().all(u8::is_ascii_digit) || !frac.iter().all(u8::is_ascii_digit)
    {
        return None;
    }
    let mut secs: i64 = 0;
    for &c in int {
        secs = secs * 10 + (c - b'0') as i64;
    }
    let mut ns: i64 = 0;
    for k in 0..9 {
        ns = ns * 10 + frac.get(k).map_or(0, |&c| (c - b'0') as i64);
    }
    if frac.get(9).is_some_and(|&c| c >= b'5') {
        ns += 1;
    }
    secs.checked_mul(1_000_000_000)?.checked_add(ns)
}

/// Parses one `t x y p` line (without its newline). `Ok(None)` for blank and `#` lines.
pub fn parse_ecd_line(line: &[u8]) -> Result<Option<EcdEvent>, String> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let mut fields = line
        .split(|c| *c == b' ' || *c == b'\t')
        .filter(|f| !f.is_empty());
    let Some(t) = fields.next() else {
        return Ok(None);
    };
    if t.starts_with(b"#") {
        return Ok(None);
    }
    let shown = || String::from_utf8_lossy(&line[..line.len().min(80)]).into_owned();
    let (Some(x), Some(y), Some(p), None) =
        (fields.next(), fields.next(), fields.next(), fields.next())
    else {
        return Err(format!("expected 4 fields `t x y p`, found `{}`", shown()));
    };
    let t_ns = parse_seconds_ns(t).ok_or_else(|| {
        format!(
            "expected a time in decimal seconds, found `{}`",
            String::from_utf8_lossy(t)
        )
    })?;
    let coord = |f: &[u8], name: &str| -> Result<u16, String> {
        std::str::from_utf8(f)
            .ok()
            .and_then(|s| s.parse::<u16>().ok())
            .ok_or_else(|| {
                format!(
                    "expected {name} as an integer 0..65535, found `{}`",
                    String::from_utf8_lossy(f)
                )
            })
    };
    let (x, y) = (coord(x, "x")?, coord(y, "y")?);
    let polarity = match p {
        b"1" | b"+1" => true,
        b"0" | b"-1" => false,
        _ => {
            return Err(format!(
                "expected polarity 0 or 1, found `{}`",
                String::from_utf8_lossy(p)
            ));
        }
    };
    Ok(Some(EcdEvent {
        t_ns,
        x,
        y,
        polarity,
    }))
}

/// Decodes a whole in-memory ECD text buffer. Errors give the byte offset of the bad line's
/// start and its line number (from 1).
pub fn decode_ecd_text(bytes: &[u8], out: &mut EventChunk) -> Result<(), DecodeError> {
    decode_lines(bytes, 1, out)
}

fn decode_lines(bytes: &[u8], first_line: u64, out: &mut EventChunk) -> Result<(), DecodeError> {
    let mut start = 0usize;
    for (line_no, line) in (first_line..).zip(bytes.split(|&c| c == b'\n')) {
        if start >= bytes.len() && line.is_empty() {
            break;
        }
        match parse_ecd_line(line) {
            Ok(Some(e)) => out.push(e.x, e.y, e.t_ns, e.polarity),
            Ok(None) => {}
            Err(what) => {
                return Err(DecodeError::new(
                    start as u64,
                    format!("line {line_no}: {what}"),
                ));
            }
        }
        start += line.len() + 1;
    }
    Ok(())
}

/// Whether `head` (the first bytes of a file) starts with a `t x y p` line.
pub fn looks_like_ecd_text(head: &[u8]) -> bool {
    let mut lines = head.split(|&c| c == b'\n').peekable();
    while let Some(line) = lines.next() {
        // The last piece may be a cut-off line; only judge complete ones (or the only one).
        if lines.peek().is_none() && head.len() >= 4096 {
            return false;
        }
        match parse_ecd_line(line) {
            Ok(Some(_)) => return true,
            Ok(None) => continue,
            Err(_) => return false,
        }
    }
    false
}

/// Block reader over an ECD text file.
struct EcdTextSource {
    path: PathBuf,
    file: File,
    len: u64,
    position: u64,
    /// Line number (from 1) of the line at `position`.
    line: u64,
    buf: Vec<u8>,
}

impl BlockSource for EcdTextSource {
    type State = u64;

    fn format(&self) -> EventFormat {
        EventFormat::EcdText
    }

    fn resolution(&self) -> Option<Resolution> {
        None
    }

    fn position(&self) -> u64 {
        self.position
    }

    fn state(&self) -> u64 {
        self.line
    }

    fn restore(&mut self, position: u64, line: &u64) -> Result<(), SourceError> {
        self.position = position;
        self.line = *line;
        Ok(())
    }

    fn decode_block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        if self.position >= self.len {
            return Ok(false);
        }
        let want = (self.len - self.position).min(BLOCK_BYTES as u64) as usize;
        self.buf.resize(want, 0);
        self.file
            .seek(SeekFrom::Start(self.position))
            .map_err(|e| SourceError::io(&self.path, e))?;
        let n =
            read_full(&mut self.file, &mut self.buf).map_err(|e| SourceError::io(&self.path, e))?;
        let at_end = self.position + n as u64 >= self.len;
        let used = if at_end {
            n
        } else {
            match self.buf[..n].iter().rposition(|&c| c == b'\n') {
                Some(p) => p + 1,
                None => {
                    return Err(SourceError::Corrupt {
                        path: self.path.clone(),
                        offset: self.position,
                        what: format!(
                            "line {} is longer than {BLOCK_BYTES} bytes; expected `t x y p` lines",
                            self.line
                        ),
                    });
                }
            }
        };
        let block = &self.buf[..used];
        decode_lines(block, self.line, out)
            .map_err(|e| SourceError::corrupt(&self.path, self.position, e))?;
        self.line += block.iter().filter(|&&c| c == b'\n').count() as u64;
        self.position += used as u64;
        Ok(true)
    }
}

/// Streaming reader of an Event Camera Dataset `events.txt`, with seeking.
pub struct EcdTextReader {
    inner: IndexedStream<EcdTextSource>,
}

impl EcdTextReader {
    /// Opens `path`. Nothing is parsed until the first chunk is asked for.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        let (file, len) = open_with_len(&path)?;
        Ok(EcdTextReader {
            inner: IndexedStream::new(EcdTextSource {
                path,
                file,
                len,
                position: 0,
                line: 1,
                buf: Vec::new(),
            }),
        })
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.inner.source().path
    }
}

impl EventStream for EcdTextReader {
    fn format(&self) -> EventFormat {
        EventFormat::EcdText
    }

    fn resolution(&self) -> Option<Resolution> {
        None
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
    fn seconds_parse_exactly() {
        assert_eq!(
            parse_seconds_ns(b"13.595874999000001"),
            Some(13_595_874_999)
        );
        assert_eq!(parse_seconds_ns(b"2.0971340015"), Some(2_097_134_002));
        assert_eq!(parse_seconds_ns(b"0.000001"), Some(1_000));
        assert_eq!(parse_seconds_ns(b"7"), Some(7_000_000_000));
        assert_eq!(parse_seconds_ns(b".5"), Some(500_000_000));
        assert_eq!(parse_seconds_ns(b"-1.0"), None);
        assert_eq!(parse_seconds_ns(b"1e-3"), None);
        assert_eq!(parse_seconds_ns(b"."), None);
        assert_eq!(parse_seconds_ns(b"99999999999"), None);
        assert_eq!(parse_seconds_ns(b"9999999999"), None, "overflows i64 ns");
        assert_eq!(
            parse_seconds_ns(b"1700000000.5"),
            Some(1_700_000_000_500_000_000)
        );
    }

    #[test]
    fn lines_parse_and_errors_locate() {
        let mut out = EventChunk::default();
        decode_ecd_text(b"# c\n0.5 1 2 1\n\n1.25\t3 4 0\r\n", &mut out).unwrap();
        assert_eq!(out.t_ns, vec![500_000_000, 1_250_000_000]);
        assert_eq!(out.x, vec![1, 3]);
        assert_eq!(out.polarity, vec![true, false]);
        let e = decode_ecd_text(b"0.5 1 2 1\n0.6 1 2 7\n", &mut out).unwrap_err();
        assert_eq!(e.offset, 10);
        assert!(
            e.what.contains("line 2") && e.what.contains("polarity"),
            "{e}"
        );
        let e = decode_ecd_text(b"0.5 1 70000 1\n", &mut out).unwrap_err();
        assert!(e.what.contains("y as an integer"), "{e}");
        assert!(decode_ecd_text(b"0.5 1 2\n", &mut out).is_err());
    }
}
