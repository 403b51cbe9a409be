//! Where a sensor's data comes from: exactly one source kind per sensor, written as a small
//! table whose first key names the kind, e.g. `{ mcap = "drive.mcap", topic = "/ouster/points" }`
//! or `{ raw = "left.raw" }`.
//!
//! The serde struct mirrors the file (every kind is an optional key); [`DataSource::kind`] gives
//! the typed view once validation has checked that exactly one kind is present and that the
//! topic is given exactly for the bag formats. Paths are relative to the rig file's folder.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::simulation::SimulatedSensor;
use super::span::Spanned;

/// A sensor's data source. Exactly one of the kind keys (`mcap`, `rosbag2`, `raw`, `dat`,
/// `aedat4`, `text`, `images`, `pcd_dir`, `kitti_dir`, `simulate`) must be present; `topic` goes
/// with `mcap` and `rosbag2` only.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [
    { "required": ["mcap", "topic"] },
    { "required": ["rosbag2", "topic"] },
    { "required": ["raw"] },
    { "required": ["dat"] },
    { "required": ["aedat4"] },
    { "required": ["text"] },
    { "required": ["images"] },
    { "required": ["pcd_dir"] },
    { "required": ["kitti_dir"] },
    { "required": ["simulate"] }
]))]
pub struct DataSource {
    /// An MCAP recording (ROS 2 CDR messages); needs `topic`.
    pub mcap: Option<Spanned<String>>,
    /// A ROS 2 sqlite3 bag (`.db3` file); needs `topic`.
    pub rosbag2: Option<Spanned<String>>,
    /// A Prophesee `.raw` file (EVT2 or EVT3, read from its header).
    pub raw: Option<Spanned<String>>,
    /// A Prophesee `.dat` file.
    pub dat: Option<Spanned<String>>,
    /// An iniVation AEDAT4 file.
    pub aedat4: Option<Spanned<String>>,
    /// An Event Camera Dataset text file (`t x y p` per line, `t` in seconds).
    pub text: Option<Spanned<String>>,
    /// Images for a frame camera: a folder (every `.png`/`.jpg` in it, sorted by name) or a
    /// glob such as `"rgb/*.png"`.
    pub images: Option<Spanned<String>>,
    /// A folder of `.pcd` point clouds, one scan per file, sorted by name.
    pub pcd_dir: Option<Spanned<String>>,
    /// A KITTI-style folder of `.bin` scans (x y z intensity as f32), sorted by name.
    pub kitti_dir: Option<Spanned<String>>,
    /// Let the simulator produce this sensor's recording (needs a top-level `[simulation]`).
    pub simulate: Option<Spanned<SimulatedSensor>>,
    /// The topic inside an `mcap` or `rosbag2` recording.
    pub topic: Option<Spanned<String>>,
}

/// The kind of a data source, without its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKindName {
    /// `mcap`
    Mcap,
    /// `rosbag2`
    Rosbag2,
    /// `raw`
    Raw,
    /// `dat`
    Dat,
    /// `aedat4`
    Aedat4,
    /// `text`
    Text,
    /// `images`
    Images,
    /// `pcd_dir`
    PcdDir,
    /// `kitti_dir`
    KittiDir,
    /// `simulate`
    Simulate,
}

impl SourceKindName {
    /// The key that selects this kind in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            SourceKindName::Mcap => "mcap",
            SourceKindName::Rosbag2 => "rosbag2",
            SourceKindName::Raw => "raw",
            SourceKindName::Dat => "dat",
            SourceKindName::Aedat4 => "aedat4",
            SourceKindName::Text => "text",
            SourceKindName::Images => "images",
            SourceKindName::PcdDir => "pcd_dir",
            SourceKindName::KittiDir => "kitti_dir",
            SourceKindName::Simulate => "simulate",
        }
    }

    /// Whether the kind reads a recording with several topics (and so needs `topic`).
    pub fn needs_topic(self) -> bool {
        matches!(self, SourceKindName::Mcap | SourceKindName::Rosbag2)
    }
}

/// The typed view of a validated [`DataSource`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourceKind<'a> {
    /// A file path (relative to the rig file) of `kind`, with the topic for bag formats.
    Path {
        /// Which format.
        kind: SourceKindName,
        /// The path as written.
        path: &'a Spanned<String>,
        /// The topic (`mcap`, `rosbag2`).
        topic: Option<&'a Spanned<String>>,
    },
    /// Produced by the simulator.
    Simulate(&'a Spanned<SimulatedSensor>),
}

impl<'a> SourceKind<'a> {
    /// The kind's name.
    pub fn name(&self) -> SourceKindName {
        match self {
            SourceKind::Path { kind, .. } => *kind,
            SourceKind::Simulate(_) => SourceKindName::Simulate,
        }
    }
}

impl DataSource {
    /// Every kind key present, in the order of [`SourceKindName`].
    pub fn kinds(&self) -> Vec<SourceKind<'_>> {
        let topic = self.topic.as_ref();
        let paths = [
            (SourceKindName::Mcap, &self.mcap),
            (SourceKindName::Rosbag2, &self.rosbag2),
            (SourceKindName::Raw, &self.raw),
            (SourceKindName::Dat, &self.dat),
            (SourceKindName::Aedat4, &self.aedat4),
            (SourceKindName::Text, &self.text),
            (SourceKindName::Images, &self.images),
            (SourceKindName::PcdDir, &self.pcd_dir),
            (SourceKindName::KittiDir, &self.kitti_dir),
        ];
        let mut out: Vec<SourceKind<'_>> = paths
            .into_iter()
            .filter_map(|(kind, p)| {
                p.as_ref().map(|path| SourceKind::Path {
                    kind,
                    path,
                    topic: if kind.needs_topic() { topic } else { None },
                })
            })
            .collect();
        if let Some(sim) = &self.simulate {
            out.push(SourceKind::Simulate(sim));
        }
        out
    }

    /// The one source kind, when exactly one is present (always so after validation).
    pub fn kind(&self) -> Option<SourceKind<'_>> {
        let kinds = self.kinds();
        if kinds.len() == 1 {
            Some(kinds[0])
        } else {
            None
        }
    }
}
