//! Prophesee `.raw` files: the `%` header, then an EVT 3.0 or EVT 2.0 body, read in blocks.
//!
//! The reader never holds more than one block of the body (64 KiB of EVT 3.0, at most
//! 393 216 events even if every word were a full VECT_12; 1 MiB of EVT 2.0) plus the chunk
//! decoded from it. Seeking goes through an indexed stream (`seek_index.rs`): the decoder state is saved at
//! every block boundary, so returning to a time already read costs one block.
//!
//! The header is checked against the body: coordinates beyond the stated geometry, or words
//! of the other encoding, are errors with the absolute byte offset of the offending word.

use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::SourceError;
use super::events::{
    EventChunk, EventFormat, EventStream, Resolution, open_with_len, read_full, read_head,
};
use super::evt2::Evt2Decoder;
use super::evt3::Evt3Decoder;
use super::raw_header::{MAX_HEADER_BYTES, RawHeader, parse_raw_header};
use super::seek_index::{BlockSource, IndexedStream};

/// EVT 3.0 bytes per block: 32 768 words, ≤ 12 events each (≤ 393 216, under
/// [`MAX_CHUNK_EVENTS`](super::events::MAX_CHUNK_EVENTS)); about 100 k events of a busy
/// scene, whose 1.3 MB of output stays in a core's L2 cache for the consumer.
const EVT3_BLOCK_BYTES: usize = 64 << 10;
/// EVT 2.0 bytes per block (262 144 words).
const EVT2_BLOCK_BYTES: usize = 1 << 20;

/// The body decoder of either encoding.
#[derive(Clone, Debug)]
enum BodyDecoder {
    Evt3(Evt3Decoder),
    Evt2(Evt2Decoder),
}

struct RawSource {
    path: PathBuf,
    file: File,
    header: RawHeader,
    len: u64,
    position: u64,
    decoder: BodyDecoder,
    buf: Vec<u8>,
}

impl BlockSource for RawSource {
    type State = BodyDecoder;

    fn format(&self) -> EventFormat {
        self.header.format
    }

    fn resolution(&self) -> Option<Resolution> {
        Some(self.header.resolution)
    }

    fn position(&self) -> u64 {
        self.position
    }

    fn state(&self) -> BodyDecoder {
        self.decoder.clone()
    }

    fn restore(&mut self, position: u64, state: &BodyDecoder) -> Result<(), SourceError> {
        self.position = position;
        self.decoder = state.clone();
        Ok(())
    }

    fn decode_block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        if self.position >= self.len {
            return Ok(false);
        }
        let block = match self.decoder {
            BodyDecoder::Evt3(_) => EVT3_BLOCK_BYTES,
            BodyDecoder::Evt2(_) => EVT2_BLOCK_BYTES,
        };
        let want = (self.len - self.position).min(block as u64) as usize;
        self.buf.resize(want, 0);
        self.file
            .seek(SeekFrom::Start(self.position))
            .map_err(|e| SourceError::io(&self.path, e))?;
        let n =
            read_full(&mut self.file, &mut self.buf).map_err(|e| SourceError::io(&self.path, e))?;
        if n == 0 {
            return Ok(false);
        }
        let bytes = &self.buf[..n];
        let r = match &mut self.decoder {
            BodyDecoder::Evt3(d) => d.decode(bytes, out),
            BodyDecoder::Evt2(d) => d.decode(bytes, out),
        };
        r.map_err(|e| SourceError::corrupt(&self.path, self.position, e))?;
        self.position += n as u64;
        Ok(true)
    }
}

/// Streaming reader of a Prophesee `.raw` file (EVT 3.0 or EVT 2.0), with seeking.
pub struct RawFileReader {
    inner: IndexedStream<RawSource>,
}

impl RawFileReader {
    /// Opens `path` and parses its header; the body is decoded chunk by chunk.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        let (mut file, len) = open_with_len(&path)?;
        let head = read_head(&mut file, &path, len, MAX_HEADER_BYTES + 1)?;
        let header = parse_raw_header(&head).map_err(|e| SourceError::corrupt(&path, 0, e))?;
        let Resolution { width, height } = header.resolution;
        let decoder = match header.format {
            EventFormat::Evt2 => BodyDecoder::Evt2(Evt2Decoder::new(width, height)),
            _ => BodyDecoder::Evt3(Evt3Decoder::new(width, height)),
        };
        Ok(RawFileReader {
            inner: IndexedStream::new(RawSource {
                path,
                file,
                position: header.body_offset,
                header,
                len,
                decoder,
                buf: Vec::new(),
            }),
        })
    }

    /// The parsed header.
    pub fn header(&self) -> &RawHeader {
        &self.inner.source().header
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.inner.source().path
    }
}

impl EventStream for RawFileReader {
    fn format(&self) -> EventFormat {
        self.inner.format()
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
    use crate::sources::TriggerEvent;
    use crate::sources::evt3_writer::RawFileWriter;
    use crate::sources::synthetic_events::MovingEdge;

    fn drain(s: &mut dyn EventStream) -> EventChunk {
        let mut all = EventChunk::default();
        while let Some(c) = s.next_chunk().unwrap() {
            all.x.extend_from_slice(&c.x);
            all.t_ns.extend_from_slice(&c.t_ns);
        }
        all
    }

    #[test]
    fn written_file_reads_back_across_blocks_and_seeks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("edge.raw");
        let r = Resolution {
            width: 640,
            height: 480,
        };
        let mut w = RawFileWriter::create(&path, r).unwrap();
        let mut edge = MovingEdge::new(r, 16_700_000, 3); // starts just before a 24-bit wrap
        let mut expected = EventChunk::default();
        for _ in 0..6 {
            let mut c = EventChunk::default();
            edge.fill(250_000, &mut c);
            w.write_chunk(&c).unwrap();
            expected.x.extend_from_slice(&c.x);
            expected.t_ns.extend_from_slice(&c.t_ns);
        }
        w.finish().unwrap();
        let mut s = RawFileReader::open(&path).unwrap();
        assert_eq!(s.resolution(), Some(r));
        assert_eq!(s.format(), EventFormat::Evt3);
        let all = drain(&mut s);
        assert!(std::fs::metadata(&path).unwrap().len() > 4 * EVT3_BLOCK_BYTES as u64);
        assert_eq!(all.t_ns, expected.t_ns);
        assert_eq!(all.x, expected.x);
        let (t0, t1) = (all.t_ns[0], *all.t_ns.last().unwrap());
        for frac in [0.9, 0.1, 0.55, 0.0, 1.0, 0.3] {
            let t = t0 + ((t1 - t0) as f64 * frac) as i64;
            s.seek(t).unwrap();
            let tail = drain(&mut s);
            let k = all.t_ns.partition_point(|&ti| ti < t);
            assert_eq!(tail.t_ns[..], all.t_ns[k..], "frac {frac}");
            assert_eq!(tail.x[..], all.x[k..], "frac {frac}");
        }
        // A fresh reader seeking straight to the middle (index built on the way).
        let mut s = RawFileReader::open(&path).unwrap();
        let t = (t0 + t1) / 2;
        s.seek(t).unwrap();
        let first = s.next_chunk().unwrap().unwrap();
        assert_eq!(
            first.t_ns[0],
            all.t_ns[all.t_ns.partition_point(|&ti| ti < t)]
        );
    }

    #[test]
    fn header_disagreeing_with_body_is_an_error_with_offset() {
        let dir = tempfile::tempdir().unwrap();
        let Some(src) = crate::testing::data_file("expelliarmus_evt/evt2_sample.raw") else {
            return;
        };
        let evt2 = std::fs::read(src).unwrap();
        let body = parse_raw_header(&evt2).unwrap().body_offset as usize;
        // EVT 2.0 words under an EVT 3.0 header.
        let header = "% evt 3.0\n% geometry 640x480\n% end\n";
        let path = dir.path().join("lying.raw");
        std::fs::write(&path, [header.as_bytes(), &evt2[body..]].concat()).unwrap();
        let mut s = RawFileReader::open(&path).unwrap();
        let e = loop {
            match s.next_chunk() {
                Ok(Some(_)) => {}
                Ok(None) => panic!("EVT 2.0 body decoded as EVT 3.0 without error"),
                Err(e) => break e,
            }
        };
        let msg = e.to_string();
        assert!(
            msg.contains("lying.raw") && msg.contains("at byte"),
            "{msg}"
        );
        match e {
            SourceError::Corrupt { offset, .. } => assert!(offset >= header.len() as u64),
            other => panic!("{other}"),
        }
        // A geometry smaller than the events.
        let header = "% evt 2.0\n% geometry 320x240\n% end\n";
        std::fs::write(&path, [header.as_bytes(), &evt2[body..]].concat()).unwrap();
        let mut s = RawFileReader::open(&path).unwrap();
        let e = std::iter::from_fn(|| Some(s.next_chunk()))
            .find_map(|r| r.err())
            .unwrap();
        assert!(e.to_string().contains("outside the 320x240 sensor"), "{e}");
    }

    #[test]
    fn seek_keeps_later_triggers() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trig.raw");
        let r = Resolution {
            width: 64,
            height: 64,
        };
        let mut c = EventChunk::default();
        for t_us in 1..=1000i64 {
            c.push((t_us % 64) as u16, 3, t_us * 1000, t_us % 2 == 0);
        }
        let trig = |t_us: i64| TriggerEvent {
            t_ns: t_us * 1000,
            id: 1,
            polarity: true,
        };
        c.triggers = vec![trig(500), trig(2000)];
        let mut w = RawFileWriter::create(&path, r).unwrap();
        w.write_chunk(&c).unwrap();
        w.finish().unwrap();
        let mut s = RawFileReader::open(&path).unwrap();
        s.seek(1_500_000).unwrap();
        let only = s.next_chunk().unwrap().unwrap();
        assert!(only.is_empty());
        assert_eq!(only.triggers, vec![trig(2000)]);
        assert!(s.next_chunk().unwrap().is_none());
        s.seek(600_000).unwrap();
        let tail = s.next_chunk().unwrap().unwrap();
        assert_eq!(tail.t_ns[0], 600_000);
        assert_eq!(tail.len(), 401);
        assert_eq!(tail.triggers, vec![trig(2000)]);
    }
}
