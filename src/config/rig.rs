//! The rig file as written: [`RigFile`] mirrors `rig.toml` version 1 key for key (ripgrep's
//! first stage). It holds spans for every value a check may point at; the validated,
//! derived form is `plan`'s job.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::camera::{CameraConfig, EventCamera, FrameCamera};
use super::capture::Capture;
use super::lidar::Lidar;
use super::output::OutputOptions;
use super::pair::{LidarCameraPair, StereoPair};
use super::simulation::Simulation;
use super::solve::SolveOptions;
use super::source::DataSource;
use super::span::Spanned;
use super::target::Target;

/// The only rig file version this build reads.
pub const RIG_FILE_VERSION: i64 = 1;

/// A rig file, version 1: the sensors, how they pair up, the target, the captures and the
/// solver and output options.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "rigcal rig file, version 1")]
pub struct RigFile {
    /// Rig file format version; must be 1.
    pub version: Spanned<i64>,
    /// Name of the rig (free text, e.g. `car-07`).
    pub name: Spanned<String>,
    /// The sensor every extrinsic is expressed relative to (`T_<reference>_<sensor>`).
    /// Optional when the rig has a single sensor.
    pub reference: Option<Spanned<String>>,
    /// A calib file (`rigcal solve`'s output, e.g. `car-07.calib.toml`; relative to this rig
    /// file) whose estimates are the initial guesses of this solve: for every sensor it
    /// contains, its intrinsics, distortion and extrinsic replace the sensor's own `guess`;
    /// sensors it does not contain keep theirs. Its `reference` must be this rig's, and every
    /// sensor it names must be in this rig with the same model and resolution. This is how a
    /// fleet's calib files evolve in git: each solve starts from the last one.
    pub guess_from: Option<Spanned<String>>,
    /// Event cameras.
    #[serde(default)]
    pub event_camera: Vec<EventCamera>,
    /// Frame (RGB or grey) cameras.
    #[serde(default)]
    pub frame_camera: Vec<FrameCamera>,
    /// Lidars.
    #[serde(default)]
    pub lidar: Vec<Lidar>,
    /// Stereo camera pairs.
    #[serde(default)]
    pub stereo: Vec<StereoPair>,
    /// Lidar–camera pairs. Absent: every lidar with every camera.
    pub lidar_camera: Option<Vec<LidarCameraPair>>,
    /// The calibration target.
    pub target: Option<Target>,
    /// Time segments of the recording and what each is for. Default: none (the whole
    /// recording, for every use the sensors allow).
    #[serde(default)]
    pub capture: Vec<Capture>,
    /// Solver options.
    #[serde(default)]
    pub solve: SolveOptions,
    /// Output options.
    #[serde(default)]
    pub output: OutputOptions,
    /// Simulator settings, needed when any sensor has `source = { simulate = … }`.
    pub simulation: Option<Simulation>,
}

/// What kind of sensor a name refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// `[[event_camera]]`
    EventCamera,
    /// `[[frame_camera]]`
    FrameCamera,
    /// `[[lidar]]`
    Lidar,
}

impl SensorKind {
    /// The table name in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            SensorKind::EventCamera => "event_camera",
            SensorKind::FrameCamera => "frame_camera",
            SensorKind::Lidar => "lidar",
        }
    }

    /// Whether it is a camera.
    pub fn is_camera(self) -> bool {
        !matches!(self, SensorKind::Lidar)
    }
}

/// A borrowed view of any sensor.
#[derive(Debug, Clone, Copy)]
pub struct SensorRef<'a> {
    /// Its kind.
    pub kind: SensorKind,
    /// Its name.
    pub name: &'a Spanned<String>,
    /// Its source.
    pub source: &'a Spanned<DataSource>,
}

impl RigFile {
    /// Every sensor in file-table order: event cameras, frame cameras, lidars.
    pub fn sensors(&self) -> Vec<SensorRef<'_>> {
        let mut out = Vec::new();
        for c in &self.event_camera {
            out.push(SensorRef {
                kind: SensorKind::EventCamera,
                name: &c.name,
                source: &c.source,
            });
        }
        for c in &self.frame_camera {
            out.push(SensorRef {
                kind: SensorKind::FrameCamera,
                name: &c.name,
                source: &c.source,
            });
        }
        for l in &self.lidar {
            out.push(SensorRef {
                kind: SensorKind::Lidar,
                name: &l.name,
                source: &l.source,
            });
        }
        out
    }

    /// Every camera, event cameras first.
    pub fn cameras(&self) -> Vec<&dyn CameraConfig> {
        let mut out: Vec<&dyn CameraConfig> = Vec::new();
        out.extend(self.event_camera.iter().map(|c| c as &dyn CameraConfig));
        out.extend(self.frame_camera.iter().map(|c| c as &dyn CameraConfig));
        out
    }

    /// The kind of the sensor called `name`, if there is one (the first, if duplicated).
    pub fn sensor_kind(&self, name: &str) -> Option<SensorKind> {
        self.sensors()
            .into_iter()
            .find(|s| s.name.as_str() == name)
            .map(|s| s.kind)
    }

    /// The reference sensor's name: `reference`, or the only sensor of a one-sensor rig.
    pub fn reference_name(&self) -> Option<&str> {
        match &self.reference {
            Some(r) => Some(r.as_str()),
            None => {
                let sensors = self.sensors();
                if sensors.len() == 1 {
                    Some(sensors[0].name.as_str())
                } else {
                    None
                }
            }
        }
    }

    /// The lidar–camera pairs in effect: as listed, or every lidar with every camera when
    /// `[[lidar_camera]]` is absent. Pairs are `(lidar, camera)`.
    pub fn lidar_camera_pairs(&self) -> Vec<(&str, &str)> {
        match &self.lidar_camera {
            Some(pairs) => pairs
                .iter()
                .map(|p| (p.lidar.as_str(), p.camera.as_str()))
                .collect(),
            None => {
                let mut out = Vec::new();
                for l in &self.lidar {
                    for c in self.cameras() {
                        out.push((l.name.as_str(), c.name().as_str()));
                    }
                }
                out
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::config::{LossKind, SourceKind, SourceKindName, TargetShape, load_str};

    const RIG: &str = r#"
version = 1
name = "t"
reference = "os1"

[[event_camera]]
name = "left"
resolution = [1280, 720]
model = "pinhole-radtan"
source = { mcap = "d.mcap", topic = "/left" }

[[frame_camera]]
name = "rgb"
resolution = [1920, 1200]
model = "pinhole-none"
source = { images = "rgb/*.png" }

[[lidar]]
name = "os1"
source = { pcd_dir = "scans" }

[target]
kind = "checkerboard"
inner_corners = [8, 6]
square_m = 0.05
"#;

    #[test]
    fn lidar_camera_pairs_default_to_every_lidar_with_every_camera() {
        let loaded = load_str(Path::new("dir/rig.toml"), RIG).expect("valid rig");
        let rig = &loaded.rig;
        assert_eq!(
            rig.lidar_camera_pairs(),
            vec![("os1", "left"), ("os1", "rgb")]
        );
        let explicit = format!("{RIG}\n[[lidar_camera]]\nlidar = \"os1\"\ncamera = \"rgb\"\n");
        let loaded = load_str(Path::new("rig.toml"), &explicit).expect("valid rig");
        assert_eq!(loaded.rig.lidar_camera_pairs(), vec![("os1", "rgb")]);
        // `lidar_camera = []` (before the first table) means: no lidar–camera pairs.
        let empty = RIG.replace(
            "reference = \"os1\"",
            "reference = \"os1\"\nlidar_camera = []",
        );
        let loaded = load_str(Path::new("rig.toml"), &empty).expect("valid rig");
        assert!(loaded.rig.lidar_camera_pairs().is_empty());
    }

    #[test]
    fn typed_views_and_defaults() {
        let loaded = load_str(Path::new("dir/rig.toml"), RIG).expect("valid rig");
        let rig = &loaded.rig;
        assert_eq!(loaded.base_dir, Path::new("dir"));
        assert_eq!(loaded.resolve("scans"), Path::new("dir/scans"));
        assert_eq!(rig.reference_name(), Some("os1"));
        assert_eq!(
            rig.target.as_ref().and_then(|t| t.shape()),
            Some(TargetShape::Checkerboard {
                inner_corners: [8, 6],
                square_m: 0.05
            })
        );
        match rig.event_camera[0].source.kind() {
            Some(SourceKind::Path { kind, path, topic }) => {
                assert_eq!(kind, SourceKindName::Mcap);
                assert_eq!(path.as_str(), "d.mcap");
                assert_eq!(topic.map(|t| t.as_str()), Some("/left"));
            }
            other => panic!("{other:?}"),
        }
        // Documented defaults.
        assert_eq!(rig.solve.loss_kind(), LossKind::Huber);
        assert_eq!(rig.solve.loss_scale(), 1.0);
        assert_eq!(rig.solve.function_tolerance(), 1e-6);
        assert_eq!(rig.solve.max_iterations(), 50);
        assert_eq!(rig.lidar[0].min_range_m(), 0.5);
        assert_eq!(rig.lidar[0].intensity_field(), "intensity");
        assert_eq!(rig.event_camera[0].line_detection.window_ms(), 50.0);
        assert_eq!(rig.event_camera[0].line_detection.c_z_px_per_s(), None);
        // Spans point at the value's text.
        let name = &rig.event_camera[0].name;
        assert_eq!(&RIG[name.span()], "\"left\"");
    }

    #[test]
    fn a_single_sensor_is_its_own_reference() {
        let one = "version = 1\nname = \"one\"\n[[lidar]]\nname = \"l\"\nsource = { kitti_dir = \"v\" }\n";
        let loaded = load_str(Path::new("r.toml"), one).expect("valid rig");
        assert_eq!(loaded.rig.reference_name(), Some("l"));
    }
}
