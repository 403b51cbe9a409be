//! MCAP writer for ROS 2 recordings (`ros2` profile, CDR messages, `ros2msg` schemas) with
//! `event_camera_msgs/msg/EventPacket`, `sensor_msgs/msg/PointCloud2` and
//! `sensor_msgs/msg/Image` channels, zstd
//! chunks and a full summary section (statistics, chunk and message indexes), through the
//! `mcap` crate's `Writer`. The simulator writes its recordings with it; `rigcal inspect` and
//! the bag readers read them back like any ROS 2 bag.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use super::cdr::RosHeader;
use super::error::SourceError;
use super::event_packet::{
    EVENT_PACKET_MSG_DEFINITION, EVENT_PACKET_TYPE, EventPacket, encode_event_packet,
};
use super::image_msg::{IMAGE_MSG_DEFINITION, IMAGE_TYPE, ImageMessage, encode_image};
use super::pointcloud::PointCloud;
use super::pointcloud2::{
    POINTCLOUD2_MSG_DEFINITION, POINTCLOUD2_TYPE, encode_pointcloud2_with_header,
};

/// Chunk size before compression (the `mcap` crate's default is 768 KiB; 4 MiB compresses
/// event payloads better and keeps the chunk index small).
pub const CHUNK_SIZE: u64 = 4 * 1024 * 1024;

/// A channel of an [`McapBagWriter`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ChannelId(u16);

/// Writes a ROS 2 MCAP bag.
pub struct McapBagWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    path: PathBuf,
    sequence: BTreeMap<ChannelId, u32>,
    event_schema: Option<u16>,
    cloud_schema: Option<u16>,
    image_schema: Option<u16>,
}

impl McapBagWriter<BufWriter<File>> {
    /// Creates (or truncates) the file at `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref();
        let f = File::create(path).map_err(|e| SourceError::io(path, e))?;
        Self::with_path(BufWriter::new(f), path.to_path_buf())
    }
}

fn mcap_err(path: &Path, e: mcap::McapError) -> SourceError {
    SourceError::io(path, std::io::Error::other(e))
}

impl<W: Write + Seek> McapBagWriter<W> {
    /// Writes into `w` (e.g. a `Cursor<Vec<u8>>`); errors name the file as `<memory>`.
    pub fn new(w: W) -> Result<Self, SourceError> {
        Self::with_path(w, PathBuf::from("<memory>"))
    }

    fn with_path(w: W, path: PathBuf) -> Result<Self, SourceError> {
        let inner = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("rigcal ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .create(w)
            .map_err(|e| mcap_err(&path, e))?;
        Ok(McapBagWriter {
            inner,
            path,
            sequence: BTreeMap::new(),
            event_schema: None,
            cloud_schema: None,
            image_schema: None,
        })
    }

    fn channel(&mut self, topic: &str, schema: u16) -> Result<ChannelId, SourceError> {
        let id = self
            .inner
            .add_channel(schema, topic, "cdr", &BTreeMap::new())
            .map_err(|e| mcap_err(&self.path, e))?;
        Ok(ChannelId(id))
    }

    /// Adds an `event_camera_msgs/msg/EventPacket` channel on `topic`.
    pub fn add_event_packet_channel(&mut self, topic: &str) -> Result<ChannelId, SourceError> {
        let schema = match self.event_schema {
            Some(s) => s,
            None => {
                let s = self
                    .inner
                    .add_schema(
                        EVENT_PACKET_TYPE,
                        "ros2msg",
                        EVENT_PACKET_MSG_DEFINITION.as_bytes(),
                    )
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.event_schema = Some(s);
                s
            }
        };
        self.channel(topic, schema)
    }

    /// Adds a `sensor_msgs/msg/PointCloud2` channel on `topic`.
    pub fn add_pointcloud2_channel(&mut self, topic: &str) -> Result<ChannelId, SourceError> {
        let schema = match self.cloud_schema {
            Some(s) => s,
            None => {
                let s = self
                    .inner
                    .add_schema(
                        POINTCLOUD2_TYPE,
                        "ros2msg",
                        POINTCLOUD2_MSG_DEFINITION.as_bytes(),
                    )
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.cloud_schema = Some(s);
                s
            }
        };
        self.channel(topic, schema)
    }

    /// Adds a `sensor_msgs/msg/Image` channel on `topic`.
    pub fn add_image_channel(&mut self, topic: &str) -> Result<ChannelId, SourceError> {
        let schema = match self.image_schema {
            Some(s) => s,
            None => {
                let s = self
                    .inner
                    .add_schema(IMAGE_TYPE, "ros2msg", IMAGE_MSG_DEFINITION.as_bytes())
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.image_schema = Some(s);
                s
            }
        };
        self.channel(topic, schema)
    }

    /// Writes an image. Its `header.stamp_ns` is used as the log time.
    pub fn write_image(
        &mut self,
        channel: ChannelId,
        image: &ImageMessage<'_>,
    ) -> Result<(), SourceError> {
        let log = image.header.stamp_ns.max(0) as u64;
        self.write_raw(channel, log, &encode_image(image))
    }

    /// Writes one already-serialised CDR message. `log_time_ns` is the recording time (what
    /// rosbag2 stores); `publish_time` is set equal to it.
    pub fn write_raw(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), SourceError> {
        let seq = self.sequence.entry(channel).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id: channel.0,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        *seq = seq.wrapping_add(1);
        self.inner
            .write_to_known_channel(&header, cdr)
            .map_err(|e| mcap_err(&self.path, e))
    }

    /// Writes an EventPacket. Its `header.stamp_ns` is used as the log time.
    pub fn write_event_packet(
        &mut self,
        channel: ChannelId,
        packet: &EventPacket<'_>,
    ) -> Result<(), SourceError> {
        let log = packet.header.stamp_ns.max(0) as u64;
        let bytes = encode_event_packet(packet);
        self.write_raw(channel, log, &bytes)
    }

    /// Writes a point cloud as PointCloud2 with header `stamp_ns` / `frame_id` (overriding the
    /// cloud's own); the stamp is also the log time.
    pub fn write_pointcloud(
        &mut self,
        channel: ChannelId,
        header: &RosHeader,
        cloud: &PointCloud,
    ) -> Result<(), SourceError> {
        let bytes =
            encode_pointcloud2_with_header(cloud, header).map_err(|what| SourceError::Corrupt {
                path: self.path.clone(),
                offset: 0,
                what: format!("point cloud to write is inconsistent: {what}"),
            })?;
        self.write_raw(channel, header.stamp_ns.max(0) as u64, &bytes)
    }

    /// Writes the summary section and footer and returns the underlying writer.
    pub fn finish(mut self) -> Result<W, SourceError> {
        self.inner.finish().map_err(|e| mcap_err(&self.path, e))?;
        Ok(self.inner.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sources::bag::{Bag, BagMessage};
    use crate::sources::event_packet::decode_event_packet;
    use crate::sources::mcap_bag::McapBag;
    use std::ops::ControlFlow;

    #[test]
    fn event_packets_round_trip_with_zstd_chunks_and_summary() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("ev.mcap");
        let mut w = McapBagWriter::create(&path).expect("create");
        let ch = w.add_event_packet_channel("/evk4/events").expect("channel");
        let payloads: Vec<Vec<u8>> = (0..5u8).map(|k| vec![k; 100 + k as usize]).collect();
        for (k, p) in payloads.iter().enumerate() {
            let pkt = EventPacket {
                header: RosHeader {
                    stamp_ns: 10 + k as i64,
                    frame_id: "evk4".into(),
                },
                height: 720,
                width: 1280,
                seq: k as u64,
                time_base: 0,
                encoding: "evt3",
                is_bigendian: false,
                events: p,
            };
            w.write_event_packet(ch, &pkt).expect("write");
        }
        w.finish().expect("finish");
        let mut bag = McapBag::open(&path).expect("open");
        assert!(bag.has_summary());
        assert_eq!(bag.compressions(), ["zstd"]);
        assert_eq!(bag.topics()[0].message_count, Some(5));
        assert_eq!(bag.time_span_ns(), Some((10, 14)));
        let mut got = Vec::new();
        bag.for_each_message("/evk4/events", &mut |m: BagMessage<'_>| {
            let p = decode_event_packet(m.data).expect("own message");
            assert_eq!(p.seq, m.index);
            assert_eq!(p.encoding, "evt3");
            got.push(p.events.to_vec());
            Ok(ControlFlow::Continue(()))
        })
        .expect("read");
        assert_eq!(got, payloads);
    }

    #[test]
    fn images_round_trip_next_to_other_channels() {
        use crate::sources::bag::for_each_image;
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("img.mcap");
        let mut w = McapBagWriter::create(&path).expect("create");
        let cam = w.add_image_channel("/cam/image").expect("channel");
        let other = w.add_image_channel("/other/image").expect("channel");
        let frames: Vec<Vec<u8>> = (0..3u8)
            .map(|k| (0..6u8).map(|v| v * 40 + k).collect())
            .collect();
        for (k, px) in frames.iter().enumerate() {
            for ch in [cam, other] {
                let img = ImageMessage {
                    header: RosHeader {
                        stamp_ns: 100_000_000 * k as i64,
                        frame_id: "cam".into(),
                    },
                    height: 2,
                    width: 3,
                    encoding: "mono8",
                    is_bigendian: false,
                    step: 3,
                    data: px,
                };
                w.write_image(ch, &img).expect("write");
            }
        }
        w.finish().expect("finish");
        let mut bag = crate::sources::bag::open_bag(&path).expect("open");
        assert_eq!(bag.topics()[0].message_type, "sensor_msgs/msg/Image");
        let mut got = Vec::new();
        for_each_image(bag.as_mut(), "/cam/image", &mut |i, m| {
            got.push((i, m.header.stamp_ns, m.data.to_vec()));
            Ok(ControlFlow::Continue(()))
        })
        .expect("read");
        let want: Vec<_> = frames
            .iter()
            .enumerate()
            .map(|(k, px)| (k as u64, 100_000_000 * k as i64, px.clone()))
            .collect();
        assert_eq!(got, want);
        let e = for_each_image(bag.as_mut(), "/nope", &mut |_, _| {
            Ok(ControlFlow::Continue(()))
        })
        .expect_err("no such topic");
        assert!(e.to_string().contains("/cam/image"), "{e}");
    }
}
