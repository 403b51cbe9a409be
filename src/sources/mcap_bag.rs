//! MCAP bag reader (via the `mcap` crate).
//!
//! Opening reads only the summary section (seek to the footer, then the summary: channels,
//! schemas, statistics, chunk indexes), so topics, types, counts and the time span of a
//! multi-GB file are known in milliseconds. Files without a summary (a recorder that was
//! killed) are scanned once, streaming, to build the same table.
//!
//! Messages of a topic are read through the chunk index when there is one: only the chunks
//! that hold the topic are read and decompressed, messages come in log-time order (as rosbag2
//! plays them) and are borrowed from the decompressed chunk. Without an index they stream in
//! file order from a buffered reader. Memory is bounded by the largest chunk, and every record
//! and chunk length is capped at [`MAX_RECORD_BYTES`] before anything is allocated for it.

use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use mcap::sans_io::{
    LinearReaderOptions,
    indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder},
    summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions},
};

use super::bag::{Bag, BagMessage, MessageVisitor, TopicInfo};
use super::error::SourceError;

/// Largest record (or decompressed chunk) accepted: 256 MiB. Real chunks are a few MiB.
pub const MAX_RECORD_BYTES: usize = 256 * 1024 * 1024;

/// An open MCAP bag.
#[derive(Debug)]
pub struct McapBag {
    path: PathBuf,
    file_len: u64,
    topics: Vec<TopicInfo>,
    span: Option<(i64, i64)>,
    has_summary: bool,
    chunk_count: Option<u32>,
    compression: Vec<String>,
    summary: Option<mcap::Summary>,
}

/// The mcap crate's errors carry no offset, so the offset reported is where the reader was:
/// the end of the bytes read so far (streaming), the last seek target (summary), or the chunk
/// being decoded (indexed).
fn corrupt(path: &Path, offset: u64, what: impl std::fmt::Display) -> SourceError {
    SourceError::Corrupt {
        path: path.to_path_buf(),
        offset,
        what: format!("invalid MCAP (found by the reader at this position): {what}"),
    }
}

/// A reader that counts the bytes it has handed out, so streaming errors can name a place.
struct CountingReader<R> {
    inner: R,
    count: std::rc::Rc<std::cell::Cell<u64>>,
}

impl<R: Read> Read for CountingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.set(self.count.get() + n as u64);
        Ok(n)
    }
}

impl McapBag {
    /// Opens `path` and reads its summary (or scans it when it has none).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        let mut f = File::open(&path).map_err(|e| SourceError::io(&path, e))?;
        let file_len = f.metadata().map_err(|e| SourceError::io(&path, e))?.len();
        let mut magic = [0u8; 8];
        let n = f.read(&mut magic).map_err(|e| SourceError::io(&path, e))?;
        if n < 8 || &magic != b"\x89MCAP0\r\n" {
            return Err(SourceError::Corrupt {
                path,
                offset: 0,
                what: "not an MCAP file: expected the magic 89 4D 43 41 50 30 0D 0A".into(),
            });
        }
        let summary = read_summary(&mut f, file_len, &path)?;
        let mut bag = McapBag {
            path,
            file_len,
            topics: Vec::new(),
            span: None,
            has_summary: summary.is_some(),
            chunk_count: None,
            compression: Vec::new(),
            summary: None,
        };
        match summary {
            Some(s) => {
                let mut chans: Vec<_> = s.channels.values().collect();
                chans.sort_by_key(|c| c.id);
                for c in chans {
                    let count = s
                        .stats
                        .as_ref()
                        .map(|st| st.channel_message_counts.get(&c.id).copied().unwrap_or(0));
                    bag.topics.push(TopicInfo {
                        name: c.topic.clone(),
                        message_type: c
                            .schema
                            .as_ref()
                            .map(|s| s.name.clone())
                            .unwrap_or_default(),
                        serialization: c.message_encoding.clone(),
                        message_count: count,
                    });
                }
                if let Some(st) = &s.stats {
                    if st.message_count > 0 {
                        bag.span = Some((st.message_start_time as i64, st.message_end_time as i64));
                    }
                    bag.chunk_count = Some(st.chunk_count);
                }
                let mut comp: Vec<String> = s
                    .chunk_indexes
                    .iter()
                    .map(|c| c.compression.clone())
                    .collect();
                comp.sort();
                comp.dedup();
                bag.compression = comp;
                if s.stats.is_none() {
                    bag.scan()?;
                }
                bag.summary = Some(s);
            }
            None => bag.scan()?,
        }
        Ok(bag)
    }

    /// Whether the file has a summary section (else it was scanned at open).
    pub fn has_summary(&self) -> bool {
        self.has_summary
    }

    /// Number of chunks, from the statistics.
    pub fn chunk_count(&self) -> Option<u32> {
        self.chunk_count
    }

    /// Chunk compressions used (`""` is uncompressed), from the chunk index.
    pub fn compressions(&self) -> &[String] {
        &self.compression
    }

    /// A streaming reader in file order, and the counter of bytes it has consumed.
    #[allow(clippy::type_complexity)]
    fn reader(
        &self,
    ) -> Result<
        (
            mcap::io::MessageReader<CountingReader<BufReader<File>>>,
            std::rc::Rc<std::cell::Cell<u64>>,
        ),
        SourceError,
    > {
        let f = File::open(&self.path).map_err(|e| SourceError::io(&self.path, e))?;
        let opts = LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES);
        let count = std::rc::Rc::new(std::cell::Cell::new(0));
        let src = CountingReader {
            inner: BufReader::with_capacity(1 << 20, f),
            count: count.clone(),
        };
        Ok((mcap::io::MessageReader::new_with_options(src, opts), count))
    }

    /// Builds the topic table by streaming every message once (files without statistics).
    fn scan(&mut self) -> Result<(), SourceError> {
        let mut topics: Vec<TopicInfo> = Vec::new();
        let mut span: Option<(i64, i64)> = None;
        let (reader, pos) = self.reader()?;
        for m in reader {
            let m = m.map_err(|e| corrupt(&self.path, pos.get(), e))?;
            let t = m.log_time as i64;
            span = Some(span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            match topics.iter_mut().find(|x| x.name == m.channel.topic) {
                Some(x) => *x.message_count.get_or_insert(0) += 1,
                None => topics.push(TopicInfo {
                    name: m.channel.topic.clone(),
                    message_type: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    serialization: m.channel.message_encoding.clone(),
                    message_count: Some(1),
                }),
            }
        }
        // Channels with no messages still count as topics when the summary listed them.
        for t in topics {
            match self.topics.iter_mut().find(|x| x.name == t.name) {
                Some(x) => x.message_count = t.message_count,
                None => self.topics.push(t),
            }
        }
        for t in &mut self.topics {
            t.message_count.get_or_insert(0);
        }
        self.span = span;
        Ok(())
    }

    /// File size in bytes.
    pub fn file_len(&self) -> u64 {
        self.file_len
    }
}

fn read_summary<R: Read + Seek>(
    f: &mut R,
    file_len: u64,
    path: &Path,
) -> Result<Option<mcap::Summary>, SourceError> {
    let mut opts = SummaryReaderOptions::default().with_file_size(file_len);
    opts.record_length_limit = Some(MAX_RECORD_BYTES);
    let mut r = SummaryReader::new_with_options(opts);
    let mut at = 0u64;
    while let Some(ev) = r.next_event() {
        match ev.map_err(|e| corrupt(path, at, format!("summary section: {e}")))? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = f.read(r.insert(n)).map_err(|e| SourceError::io(path, e))?;
                r.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = f.seek(to).map_err(|e| SourceError::io(path, e))?;
                at = pos;
                r.notify_seeked(pos);
            }
        }
    }
    Ok(r.finish())
}

impl McapBag {
    /// Streams `topic` through the chunk index: only chunks holding the topic are read and
    /// decompressed, messages come in log-time order and are borrowed from the decompressed
    /// chunk (no copy).
    fn indexed(
        &self,
        summary: &mcap::Summary,
        topic: &str,
        f: &mut MessageVisitor<'_>,
    ) -> Result<(), SourceError> {
        let opts = IndexedReaderOptions::new()
            .with_order(ReadOrder::LogTime)
            .include_topics([topic])
            .with_record_length_limit(MAX_RECORD_BYTES);
        let bad_index = |e: mcap::McapError| SourceError::Message {
            path: self.path.clone(),
            topic: topic.to_string(),
            index: 0,
            what: format!("invalid MCAP chunk index in the summary section: {e}"),
        };
        let mut reader = IndexedReader::new_with_options(summary, opts).map_err(bad_index)?;
        let mut file = File::open(&self.path).map_err(|e| SourceError::io(&self.path, e))?;
        let mut buf = Vec::new();
        let mut index = 0u64;
        let mut chunk_at = 0u64;
        while let Some(ev) = reader.next_event() {
            let ev = ev.map_err(|e| SourceError::Message {
                path: self.path.clone(),
                topic: topic.to_string(),
                index,
                what: format!("invalid MCAP chunk (last chunk read at byte {chunk_at}): {e}"),
            })?;
            match ev {
                IndexedReadEvent::ReadChunkRequest { offset, length } => {
                    chunk_at = offset;
                    if offset.saturating_add(length as u64) > self.file_len {
                        return Err(SourceError::Corrupt {
                            path: self.path.clone(),
                            offset,
                            what: format!(
                                "chunk index points {length} bytes at offset {offset}, past the end of the {}-byte file",
                                self.file_len
                            ),
                        });
                    }
                    buf.resize(length, 0);
                    file.seek(std::io::SeekFrom::Start(offset))
                        .and_then(|_| file.read_exact(&mut buf))
                        .map_err(|e| SourceError::io(&self.path, e))?;
                    reader.insert_chunk_record_data(offset, &buf).map_err(|e| {
                        SourceError::Corrupt {
                            path: self.path.clone(),
                            offset,
                            what: format!("invalid MCAP chunk: {e}"),
                        }
                    })?;
                }
                IndexedReadEvent::Message { header, data } => {
                    let flow = f(BagMessage {
                        index,
                        log_time_ns: header.log_time as i64,
                        data,
                    })?;
                    index += 1;
                    if let ControlFlow::Break(()) = flow {
                        break;
                    }
                }
            }
        }
        Ok(())
    }
}

impl Bag for McapBag {
    fn path(&self) -> &Path {
        &self.path
    }

    fn format(&self) -> &'static str {
        "mcap"
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn time_span_ns(&self) -> Option<(i64, i64)> {
        self.span
    }

    fn for_each_message(
        &mut self,
        topic: &str,
        f: &mut MessageVisitor<'_>,
    ) -> Result<(), SourceError> {
        self.topic(topic)?;
        if let Some(s) = &self.summary
            && !s.chunk_indexes.is_empty()
        {
            return self.indexed(s, topic, f);
        }
        let mut index = 0u64;
        let (reader, pos) = self.reader()?;
        for m in reader {
            let m = m.map_err(|e| SourceError::Message {
                path: self.path.clone(),
                topic: topic.to_string(),
                index,
                what: format!(
                    "invalid MCAP record before this message (within the first {} bytes): {e}",
                    pos.get()
                ),
            })?;
            if m.channel.topic != topic {
                continue;
            }
            let flow = f(BagMessage {
                index,
                log_time_ns: m.log_time as i64,
                data: &m.data,
            })?;
            index += 1;
            if let ControlFlow::Break(()) = flow {
                break;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// A file without summary or indexes (a recorder that was killed before finishing would
    /// look the same up to the footer): topics come from a scan, messages from the linear
    /// reader, in file order.
    #[test]
    fn reads_files_without_summary_by_scanning() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("nosummary.mcap");
        {
            let f = std::io::BufWriter::new(File::create(&path).expect("create"));
            let mut w = mcap::WriteOptions::new()
                .profile("ros2")
                .emit_summary_records(false)
                .emit_summary_offsets(false)
                .emit_statistics(false)
                .emit_chunk_indexes(false)
                .emit_message_indexes(false)
                .create(f)
                .expect("writer");
            let schema = w
                .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
                .expect("schema");
            let a = w
                .add_channel(schema, "/a", "cdr", &BTreeMap::new())
                .expect("channel");
            let b = w
                .add_channel(schema, "/b", "cdr", &BTreeMap::new())
                .expect("channel");
            for k in 0..5u64 {
                let ch = if k % 2 == 0 { a } else { b };
                let h = mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: k as u32,
                    log_time: 100 - k,
                    publish_time: 0,
                };
                w.write_to_known_channel(&h, &[k as u8; 3]).expect("write");
            }
            w.finish().expect("finish");
        }
        let mut bag = McapBag::open(&path).expect("open");
        assert!(
            bag.summary
                .as_ref()
                .is_none_or(|s| s.chunk_indexes.is_empty())
        );
        let counts: Vec<_> = bag
            .topics()
            .iter()
            .map(|t| (t.name.clone(), t.message_count))
            .collect();
        assert_eq!(
            counts,
            [("/a".to_string(), Some(3)), ("/b".to_string(), Some(2))]
        );
        assert_eq!(bag.time_span_ns(), Some((96, 100)));
        let mut got = Vec::new();
        bag.for_each_message("/a", &mut |m: BagMessage<'_>| {
            got.push((m.index, m.log_time_ns, m.data[0]));
            Ok(ControlFlow::Continue(()))
        })
        .expect("read");
        assert_eq!(got, [(0, 100, 0), (1, 98, 2), (2, 96, 4)]);
    }
}
