//! Seeking for block-wise event readers: an index of decoder states taken at block boundaries.
//!
//! Every file reader decodes its file in blocks (a slice of `.raw` words, a run of `.dat`
//! records, an AEDAT4 packet, a run of text lines). Event formats are stateful — EVT 3.0 keeps
//! the time base, row and vector base between words — so a block can only be decoded from the
//! state left by the block before it. [`IndexedStream`] records `(byte offset, decoder state,
//! largest event time before the block)` at every block boundary it crosses, and seeks by binary
//! search over that index. Seeking past the indexed part decodes forward from the last entry; it
//! never starts over from the beginning of the file.
//!
//! The "largest time before" key makes the seek exact even for streams whose timestamps are not
//! monotone: the chosen block is the last one such that every event before it is earlier than
//! the target, so the first event with `t ≥ target` (in file order) is in it or after it.

use super::SourceError;
use super::events::{EventChunk, EventFormat, EventStream, Resolution};

/// A reader that decodes a file one block at a time and can resume from a saved state.
pub(crate) trait BlockSource: Send {
    /// Decoder state at a block boundary (small; cloned into the index).
    type State: Clone + Send;

    /// The file format.
    fn format(&self) -> EventFormat;

    /// The sensor resolution, when known.
    fn resolution(&self) -> Option<Resolution>;

    /// Byte offset of the next block.
    fn position(&self) -> u64;

    /// The decoder state before the next block.
    fn state(&self) -> Self::State;

    /// Moves to `position` with decoder `state` (both taken from `position()` / `state()`).
    fn restore(&mut self, position: u64, state: &Self::State) -> Result<(), SourceError>;

    /// Decodes the next block, appending to `out` (at most
    /// [`MAX_CHUNK_EVENTS`](super::events::MAX_CHUNK_EVENTS) events). Returns `false`, leaving
    /// `out` untouched, at the end of the file.
    fn decode_block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError>;
}

/// One index entry: where a block starts and what the decoder knew there.
struct Entry<S> {
    position: u64,
    state: S,
    /// Largest event (or trigger) time in all blocks before this one; `i64::MIN` for none.
    max_t_before: i64,
}

/// An [`EventStream`] over a [`BlockSource`], with an index for seeking.
pub(crate) struct IndexedStream<B: BlockSource> {
    source: B,
    index: Vec<Entry<B::State>>,
    /// The index covers the file up to its end.
    complete: bool,
    /// Largest event time decoded since the last index entry the reader resumed from.
    max_t: i64,
    /// After a seek: drop events earlier than this until the first one at or after it.
    drop_before: Option<i64>,
}

impl<B: BlockSource> IndexedStream<B> {
    /// Wraps `source`, positioned at its first block.
    pub(crate) fn new(source: B) -> Self {
        IndexedStream {
            source,
            index: Vec::new(),
            complete: false,
            max_t: i64::MIN,
            drop_before: None,
        }
    }

    /// The wrapped reader.
    pub(crate) fn source(&self) -> &B {
        &self.source
    }

    /// Records an entry for the next block if it lies beyond the indexed part.
    fn record(&mut self) {
        let position = self.source.position();
        if self.index.last().is_none_or(|e| position > e.position) {
            self.index.push(Entry {
                position,
                state: self.source.state(),
                max_t_before: self.max_t,
            });
        }
    }

    /// Decodes one block into `out` (cleared first), indexing as it goes.
    fn block(&mut self, out: &mut EventChunk) -> Result<bool, SourceError> {
        out.clear();
        self.record();
        if !self.source.decode_block(out)? {
            self.complete = true;
            return Ok(false);
        }
        let m = out
            .t_ns
            .iter()
            .copied()
            .chain(out.triggers.iter().map(|t| t.t_ns))
            .max();
        if let Some(m) = m {
            self.max_t = self.max_t.max(m);
        }
        Ok(true)
    }

    fn restore_entry(&mut self, i: usize) -> Result<(), SourceError> {
        let e = &self.index[i];
        let (position, state, max_t) = (e.position, e.state.clone(), e.max_t_before);
        self.source.restore(position, &state)?;
        self.max_t = max_t;
        Ok(())
    }
}

/// Removes from `chunk` every event before index `k` and every trigger earlier than `t`.
fn drop_front(chunk: &mut EventChunk, k: usize, t: i64) {
    chunk.x.drain(..k);
    chunk.y.drain(..k);
    chunk.t_ns.drain(..k);
    chunk.polarity.drain(..k);
    chunk.triggers.retain(|tr| tr.t_ns >= t);
}

impl<B: BlockSource> EventStream for IndexedStream<B> {
    fn format(&self) -> EventFormat {
        self.source.format()
    }

    fn resolution(&self) -> Option<Resolution> {
        self.source.resolution()
    }

    fn next_chunk(&mut self) -> Result<Option<EventChunk>, SourceError> {
        let mut chunk = EventChunk::default();
        Ok(self.read_chunk(&mut chunk)?.then_some(chunk))
    }

    fn read_chunk(&mut self, chunk: &mut EventChunk) -> Result<bool, SourceError> {
        loop {
            if !self.block(chunk)? {
                return Ok(false);
            }
            if let Some(t) = self.drop_before {
                match chunk.t_ns.iter().position(|&ti| ti >= t) {
                    Some(k) => {
                        drop_front(chunk, k, t);
                        self.drop_before = None;
                    }
                    // No event at or after the target yet: keep only the later triggers.
                    None => drop_front(chunk, chunk.len(), t),
                }
            }
            if !chunk.is_empty() || !chunk.triggers.is_empty() {
                return Ok(true);
            }
        }
    }

    fn seek(&mut self, t_ns: i64) -> Result<(), SourceError> {
        // Extend the index until an entry is known to lie at or after the target.
        if !self.complete && self.index.last().is_none_or(|e| e.max_t_before < t_ns) {
            if let Some(last) = self.index.len().checked_sub(1) {
                self.restore_entry(last)?;
            }
            let mut scratch = EventChunk::default();
            while self.block(&mut scratch)? {
                if self.max_t >= t_ns {
                    // The next block's entry has max_t_before ≥ t_ns; record it.
                    self.record();
                    break;
                }
            }
        }
        let i = self
            .index
            .partition_point(|e| e.max_t_before < t_ns)
            .saturating_sub(1);
        if self.index.is_empty() {
            return Ok(());
        }
        self.restore_entry(i)?;
        self.drop_before = Some(t_ns);
        Ok(())
    }
}
