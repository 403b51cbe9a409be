//! Errors of the data sources. Every error names the file and where in it (byte offset,
//! message index, line) the problem is, and what was expected.

use std::path::PathBuf;

/// A decoding problem inside a byte buffer, before the file it came from is known.
///
/// Decoders of in-memory buffers (an EVT3 payload inside a ROS message, a PCD body) return this;
/// file readers wrap it into [`SourceError::Corrupt`] with the path and absolute offset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("at byte {offset}: {what}")]
pub struct DecodeError {
    /// Byte offset of the problem, relative to the start of the buffer given to the decoder.
    pub offset: u64,
    /// What was found and what was expected.
    pub what: String,
}

impl DecodeError {
    /// A decode error at `offset`.
    pub fn new(offset: u64, what: impl Into<String>) -> Self {
        DecodeError {
            offset,
            what: what.into(),
        }
    }
}

/// An error reading a recording.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SourceError {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes at `offset` are not what the format allows.
    #[error("{}: at byte {offset}: {what}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Absolute byte offset in the file.
        offset: u64,
        /// What was found and what was expected.
        what: String,
    },
    /// A message inside a bag could not be decoded.
    #[error("{}: message {index} on topic `{topic}`: {what}", path.display())]
    Message {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Index of the message within the topic, from 0.
        index: u64,
        /// What was found and what was expected.
        what: String,
    },
    /// The wanted topic is not in the bag.
    #[error("{}: no topic `{topic}`; topics in this file: {}", path.display(), available.join(", "))]
    TopicNotFound {
        /// The bag.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// Topics present, with their message types (`/ouster/points (sensor_msgs/msg/PointCloud2)`).
        available: Vec<String>,
    },
    /// The file is valid but uses something rigcal does not read (an encoding, a format
    /// version).
    #[error("{}: unsupported {what}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is unsupported, and what is supported instead.
        what: String,
    },
}

impl SourceError {
    /// Wraps a buffer-level [`DecodeError`] found at `base_offset` in `path`.
    pub fn corrupt(path: impl Into<PathBuf>, base_offset: u64, e: DecodeError) -> Self {
        SourceError::Corrupt {
            path: path.into(),
            offset: base_offset + e.offset,
            what: e.what,
        }
    }

    /// Wraps an I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SourceError::Io {
            path: path.into(),
            source,
        }
    }
}
