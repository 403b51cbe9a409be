//! A simulated recording as one ROS 2 MCAP bag: `event_camera_msgs/msg/EventPacket` (EVT 3.0
//! payload) on `/<camera>/events` per event camera, `sensor_msgs/msg/Image` (`mono8`, the
//! same pixels as the PNGs of [`Recording::write`]) on `/<camera>/image_raw` per frame camera
//! and `sensor_msgs/msg/PointCloud2` on `/<lidar>/points` per lidar (one message per
//! revolution, fields as in the PCD layout of [`Recording::write`]), `frame_id` = the sensor
//! name, header stamp = log time; plus `truth.toml` and `truth.calib.toml` next to it.
//!
//! Why a spool: the cameras are simulated in parallel, so their packets arrive in an order
//! that depends on thread timing. Each sensor's messages are first written to its own spool
//! file, then merged into the bag by `(log time, channel)`: the bag is bit-identical for any
//! thread count and its messages are in time order. The spool lives in a temporary directory
//! inside the output directory and is removed afterwards.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::recording::{Recording, RecordingError, RecordingSummary, sweep_cloud};
use crate::sources::SourceError;
use crate::sources::cdr::RosHeader;
use crate::sources::event_packet::{EventPacket, encode_event_packet};
use crate::sources::evt3_writer::{Evt3Encoder, WriteError};
use crate::sources::image_msg::{ImageMessage, encode_image};
use crate::sources::mcap_writer::McapBagWriter;
use crate::sources::pointcloud2::encode_pointcloud2_with_header;

/// File name of the bag inside the output directory.
pub const MCAP_FILE_NAME: &str = "recording.mcap";

/// Topic of an event camera's packets.
pub fn event_topic(camera: &str) -> String {
    format!("/{camera}/events")
}

/// Topic of a frame camera's images.
pub fn image_topic(camera: &str) -> String {
    format!("/{camera}/image_raw")
}

/// Topic of a lidar's point clouds.
pub fn points_topic(lidar: &str) -> String {
    format!("/{lidar}/points")
}

fn io(path: &Path, source: std::io::Error) -> RecordingError {
    RecordingError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One sensor's spooled messages: `(log time ns: i64 LE, length: u32 LE, CDR bytes)`.
struct Spool {
    path: PathBuf,
    out: BufWriter<File>,
    seq: u64,
}

impl Spool {
    fn create(path: PathBuf) -> Result<Self, RecordingError> {
        let f = File::create(&path).map_err(|e| io(&path, e))?;
        Ok(Spool {
            path,
            out: BufWriter::new(f),
            seq: 0,
        })
    }

    fn push(&mut self, log_time_ns: i64, cdr: &[u8]) -> Result<(), RecordingError> {
        let len = u32::try_from(cdr.len())
            .map_err(|_| io(&self.path, std::io::Error::other("a message exceeds 4 GiB")))?;
        self.out
            .write_all(&log_time_ns.to_le_bytes())
            .and_then(|_| self.out.write_all(&len.to_le_bytes()))
            .and_then(|_| self.out.write_all(cdr))
            .map_err(|e| io(&self.path, e))?;
        self.seq += 1;
        Ok(())
    }

    fn finish(mut self) -> Result<PathBuf, RecordingError> {
        self.out.flush().map_err(|e| io(&self.path, e))?;
        Ok(self.path)
    }
}

/// Reads a spool back message by message.
struct SpoolReader {
    path: PathBuf,
    input: BufReader<File>,
}

impl SpoolReader {
    fn open(path: PathBuf) -> Result<Self, RecordingError> {
        let f = File::open(&path).map_err(|e| io(&path, e))?;
        Ok(SpoolReader {
            path,
            input: BufReader::new(f),
        })
    }

    /// The next message into `buf`, with its log time; `None` at the end.
    fn next(&mut self, buf: &mut Vec<u8>) -> Result<Option<i64>, RecordingError> {
        let mut head = [0u8; 12];
        match self.input.read_exact(&mut head) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
            Err(e) => return Err(io(&self.path, e)),
        }
        let t = i64::from_le_bytes(head[..8].try_into().expect("8 bytes"));
        let len = u32::from_le_bytes(head[8..].try_into().expect("4 bytes")) as usize;
        // The spool was written by this process just before; its lengths are trusted.
        buf.resize(len, 0);
        self.input.read_exact(buf).map_err(|e| io(&self.path, e))?;
        Ok(Some(t))
    }
}

impl Recording {
    /// Simulates and writes the recording as `dir/recording.mcap` plus the truth files (see
    /// the module doc). `dir` is created if missing.
    pub fn write_mcap(&self, dir: &Path) -> Result<RecordingSummary, RecordingError> {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let spool_dir = tempfile::Builder::new()
            .prefix(".spool")
            .tempdir_in(dir)
            .map_err(|e| io(dir, e))?;
        let mut cam_spools = Vec::new();
        for (i, c) in self.event_cameras.iter().enumerate() {
            let [w, h] = c.camera.resolution;
            if w > 2048 || h > 2048 {
                return Err(RecordingError::Resolution {
                    name: c.name.clone(),
                    width: w,
                    height: h,
                });
            }
            let spool = Spool::create(spool_dir.path().join(format!("cam{i}")))?;
            cam_spools.push(Mutex::new(Some((
                spool,
                Evt3Encoder::new(w as u16, h as u16),
            ))));
        }
        let mut lidar_spools = Vec::new();
        for j in 0..self.lidars.len() {
            lidar_spools.push(Spool::create(spool_dir.path().join(format!("lidar{j}")))?);
        }
        let mut summary = RecordingSummary::default();
        let mut frame_spools = Vec::new();
        for k in 0..self.frame_cameras.len() {
            frame_spools.push(Spool::create(spool_dir.path().join(format!("frame{k}")))?);
        }
        summary.frame_cameras = self
            .frame_cameras
            .iter()
            .map(|c| (c.name.clone(), 0))
            .collect();
        self.for_each_frame(|i, _, t_ns, img| {
            let cam = &self.frame_cameras[i];
            let msg = ImageMessage {
                header: RosHeader {
                    stamp_ns: t_ns,
                    frame_id: cam.name.clone(),
                },
                height: img.height,
                width: img.width,
                encoding: "mono8",
                is_bigendian: false,
                step: img.width,
                data: &img.data,
            };
            summary.frame_cameras[i].1 += 1;
            frame_spools[i].push(t_ns, &encode_image(&msg))
        })?;
        let mut counts = vec![(0u64, 0u64); self.lidars.len()];
        let stats = self.simulate(
            |li, sweep| -> Result<(), RecordingError> {
                let header = RosHeader {
                    stamp_ns: (sweep.start_s * 1e9).round() as i64,
                    frame_id: self.lidars[li].name.clone(),
                };
                let cdr = encode_pointcloud2_with_header(&sweep_cloud(sweep), &header).map_err(
                    |what| {
                        RecordingError::Cloud(SourceError::Corrupt {
                            path: dir.join(MCAP_FILE_NAME),
                            offset: 0,
                            what: format!("simulated cloud is inconsistent: {what}"),
                        })
                    },
                )?;
                lidar_spools[li].push(header.stamp_ns, &cdr)?;
                counts[li].0 += 1;
                counts[li].1 += sweep.points.len() as u64;
                Ok(())
            },
            |i| {
                let slot = &cam_spools[i];
                let cam = &self.event_cameras[i];
                let mut words = Vec::new();
                Box::new(move |chunk| {
                    if chunk.is_empty() {
                        return Ok(());
                    }
                    let mut g = slot.lock().map_err(|_| poisoned())?;
                    let (spool, enc) = g.as_mut().ok_or_else(poisoned)?;
                    words.clear();
                    enc.encode(chunk, &mut words).map_err(|source| {
                        RecordingError::Events(WriteError::Encode {
                            path: PathBuf::from(MCAP_FILE_NAME),
                            source,
                        })
                    })?;
                    let stamp = chunk.t_ns[0];
                    let packet = EventPacket {
                        header: RosHeader {
                            stamp_ns: stamp,
                            frame_id: cam.name.clone(),
                        },
                        height: cam.camera.resolution[1],
                        width: cam.camera.resolution[0],
                        seq: spool.seq,
                        time_base: 0,
                        encoding: "evt3",
                        is_bigendian: false,
                        events: &words,
                    };
                    spool.push(stamp, &encode_event_packet(&packet))
                })
            },
        )?;
        // Merge the spools into the bag by (log time, channel).
        let bag_path = dir.join(MCAP_FILE_NAME);
        let mut bag = McapBagWriter::create(&bag_path)?;
        let mut readers = Vec::new();
        let mut channels = Vec::new();
        for (c, slot) in self.event_cameras.iter().zip(cam_spools) {
            let (spool, _) = slot
                .into_inner()
                .map_err(|_| poisoned())?
                .ok_or_else(poisoned)?;
            channels.push(bag.add_event_packet_channel(&event_topic(&c.name))?);
            readers.push(SpoolReader::open(spool.finish()?)?);
        }
        for (c, spool) in self.frame_cameras.iter().zip(frame_spools) {
            channels.push(bag.add_image_channel(&image_topic(&c.name))?);
            readers.push(SpoolReader::open(spool.finish()?)?);
        }
        for (l, spool) in self.lidars.iter().zip(lidar_spools) {
            channels.push(bag.add_pointcloud2_channel(&points_topic(&l.name))?);
            readers.push(SpoolReader::open(spool.finish()?)?);
        }
        let mut bufs: Vec<Vec<u8>> = vec![Vec::new(); readers.len()];
        let mut heads: Vec<Option<i64>> = Vec::with_capacity(readers.len());
        for (r, b) in readers.iter_mut().zip(bufs.iter_mut()) {
            heads.push(r.next(b)?);
        }
        while let Some((k, t)) = heads
            .iter()
            .enumerate()
            .filter_map(|(k, h)| h.map(|t| (k, t)))
            .min_by_key(|&(k, t)| (t, k))
        {
            bag.write_raw(channels[k], t.max(0) as u64, &bufs[k])?;
            heads[k] = readers[k].next(&mut bufs[k])?;
        }
        bag.finish()?;
        drop(readers);
        spool_dir.close().map_err(|e| io(dir, e))?;
        summary.files.push(bag_path);
        summary.lidars = self
            .lidars
            .iter()
            .zip(&counts)
            .map(|(l, c)| (l.name.clone(), c.0, c.1))
            .collect();
        summary.event_cameras = self
            .event_cameras
            .iter()
            .map(|c| c.name.clone())
            .zip(stats)
            .collect();
        self.write_truth(dir, &mut summary.files)?;
        Ok(summary)
    }
}

fn poisoned() -> RecordingError {
    RecordingError::Io {
        path: PathBuf::new(),
        source: std::io::Error::other("an event spool was poisoned by a panicking thread"),
    }
}
