//! Sensor data sources: streaming decoders and encoders for event streams (EVT3, EVT2, DAT,
//! AEDAT4, ECD text, ROS 2 EventPacket), point clouds (PCD, PLY, KITTI, PointCloud2) and
//! images (PNG, JPEG, `sensor_msgs/msg/Image`, image folders).
//! Decoders never trust their input: every length is checked before it sizes an allocation,
//! and every error names the file and the byte offset. This module knows nothing of calibration.

pub mod aedat4;
pub mod bag; // common "messages by topic" interface of ROS 2 bags, typed topic readers
pub mod bag_event_stream; // a bag event topic as an EventStream (chunks, seek)
pub mod cdr; // CDR (XCDR1) reader/writer, ROS 2 header
pub mod dat;
pub mod dvs_event_array; // dvs_msgs/msg/EventArray
pub mod ecd_text;
pub mod error;
pub mod event_packet; // event_camera_msgs/msg/EventPacket: evt3, libcaer, libcaer_cmp
pub mod event_source; // a rig file's event source as an EventStream
pub mod events;
pub mod evt2;
pub mod evt3;
pub mod evt3_writer;
pub mod image_file;
pub mod image_msg; // sensor_msgs/msg/Image encode/decode, grey conversion
pub mod image_sequence; // a frame camera's image folder: files in name order, stamps from names
pub mod kitti_bin; // KITTI Velodyne .bin scans
pub mod mcap_bag; // MCAP reader: summary + index, streaming otherwise
pub mod mcap_writer; // MCAP writer: EventPacket, PointCloud2, Image channels, zstd chunks, summary
pub mod pcd; // PCD reader: ascii, binary, binary_compressed (LZF)
pub mod pcd_writer; // PCD binary writer
pub mod ply; // PLY: ascii, binary little/big endian
pub mod pointcloud; // the one point-cloud type (struct-of-arrays, named optional fields)
pub mod pointcloud2; // sensor_msgs/msg/PointCloud2 decode/encode
pub mod raw_file;
pub mod raw_header;
pub mod rosbag2_db3; // rosbag2 sqlite3 (.db3) reader
mod seek_index;
pub mod synthetic_events;

pub use error::{DecodeError, SourceError};
pub use events::{
    EventChunk, EventFormat, EventStream, MAX_CHUNK_EVENTS, Resolution, TriggerEvent,
    open_event_file, read_all,
};
