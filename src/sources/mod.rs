//! Sensor data sources: streaming decoders and encoders for event streams (EVT3, EVT2, DAT,
//! AEDAT4, ECD text, ROS 2 EventPacket) and point clouds (PCD, PLY, KITTI, PointCloud2).
//! Decoders never trust their input: every length is checked before it sizes an allocation,
//! and every error names the file and the byte offset. This module knows nothing of calibration.

pub mod aedat4;
pub mod dat;
pub mod ecd_text;
pub mod error;
pub mod events;
pub mod evt2;
pub mod evt3;
pub mod evt3_writer;
pub mod pcd; // PCD reader: ascii, binary, binary_compressed (LZF)
pub mod pcd_writer; // PCD binary writer
pub mod pointcloud; // the one point-cloud type (struct-of-arrays, named optional fields)
pub mod raw_file;
pub mod raw_header;
mod seek_index;
pub mod synthetic_events;

pub use error::{DecodeError, SourceError};
pub use events::{
    EventChunk, EventFormat, EventStream, MAX_CHUNK_EVENTS, Resolution, TriggerEvent,
    open_event_file, read_all,
};
