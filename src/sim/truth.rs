//! The truth of a simulated recording: every parameter the simulation used, written next to
//! the recording so a calibration result can be compared with it.
//!
//! The rig frame is the reference sensor's frame, so the rig trajectory is
//! `T_world_ref(t)` and every extrinsic is `T_ref_sensor` (DESIGN.md conventions). Cameras
//! carry their Kalibr model name and the flat intrinsic vector `[fx, fy, cx, cy, distortion…]`.
//!
//! File format (`truth.toml`, version 1): top-level `version`, `seed`, `duration_s`,
//! `reference`; one `[[sensor]]` table per sensor (`name`, `kind`, `T_ref_sensor =
//! { translation_m, rotation_wxyz }`, and `camera = { model, resolution, intrinsics }`,
//! `event = {…}` ([`EventCameraConfig`] fields), `lidar = {…}` ([`LidarConfig`] fields) or
//! `frame = {…}` ([`FrameCameraConfig`] fields) with `frame_rate_hz`);
//! `rig_trajectory` and `target_trajectory` as lists of segments. Floats are written with
//! shortest round-trip formatting, so reading the file back gives bit-identical parameters.
//! (`rigcal solve` writes its own calibrated rig file; converting the truth to that format is
//! left to the `report` room once it exists.)

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::event_camera::EventCameraConfig;
use super::frame_camera::FrameCameraConfig;
use super::lidar::LidarConfig;
use super::trajectory::Trajectory;
use crate::geometry::SE3;
use crate::report::calib_file::{
    CalibFile, CameraCalib, CameraKind, Extrinsic, INTRINSIC_NAMES, LidarCalib, Provenance,
    distortion_names,
};
use crate::report::named_values::NamedValues;

/// Version of the truth file format.
pub const TRUTH_VERSION: u32 = 1;

/// What kind of sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// An event camera.
    EventCamera,
    /// A frame (intensity) camera.
    FrameCamera,
    /// A spinning lidar.
    Lidar,
}

/// A camera's projection model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTruth {
    /// Kalibr model name (`pinhole-none`, `pinhole-radtan`, `pinhole-equi`).
    pub model: String,
    /// `[width, height]`.
    pub resolution: [u32; 2],
    /// `[fx, fy, cx, cy, distortion…]` (pixels; distortion in the model's order).
    pub intrinsics: Vec<f64>,
}

/// One sensor's true parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorTruth {
    /// Sensor name (as in the rig file).
    pub name: String,
    /// Kind.
    pub kind: SensorKind,
    /// Extrinsic `T_ref_sensor`.
    #[serde(rename = "T_ref_sensor", with = "super::pose_serde")]
    pub t_ref_sensor: Isometry3<f64>,
    /// Camera model (cameras only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraTruth>,
    /// Event-sensor settings (event cameras only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub event: Option<EventCameraConfig>,
    /// Lidar settings (lidars only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lidar: Option<LidarConfig>,
    /// Image settings (frame cameras only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<FrameCameraConfig>,
    /// Frame rate, Hz: images at `k / frame_rate_hz` from `t = 0` (frame cameras only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_rate_hz: Option<f64>,
}

/// Everything a simulated recording was made with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Truth {
    /// File format version ([`TRUTH_VERSION`]).
    pub version: u32,
    /// Master seed.
    pub seed: u64,
    /// Recording length, seconds.
    pub duration_s: f64,
    /// Name of the reference sensor (its frame is the rig frame).
    pub reference: String,
    /// Sensors.
    #[serde(rename = "sensor")]
    pub sensors: Vec<SensorTruth>,
    /// `T_world_ref(t)`.
    pub rig_trajectory: Trajectory,
    /// `T_world_target(t)`.
    pub target_trajectory: Trajectory,
}

/// Why a truth file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not a valid truth file (the message carries line and column).
    #[error("{path}: not a valid truth file: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What was wrong, with its position.
        message: String,
    },
    /// Could not be serialised.
    #[error("cannot serialise the truth: {0}")]
    Serialize(String),
    /// A name refers to no sensor.
    #[error("{path}: reference sensor `{name}` is not one of the sensors")]
    UnknownReference {
        /// The file.
        path: PathBuf,
        /// The missing name.
        name: String,
    },
    /// Unsupported version.
    #[error("{path}: truth file version {found}, expected {TRUTH_VERSION}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version found.
        found: u32,
    },
}

impl Truth {
    /// The sensor named `name`.
    pub fn sensor(&self, name: &str) -> Option<&SensorTruth> {
        self.sensors.iter().find(|s| s.name == name)
    }

    /// `T_ref_target(t) = T_world_ref(t)⁻¹ · T_world_target(t)`: the target seen from the
    /// reference sensor at `t_s` seconds.
    pub fn t_ref_target(&self, t_s: f64) -> Isometry3<f64> {
        self.rig_trajectory.pose(t_s).inverse() * self.target_trajectory.pose(t_s)
    }

    /// `T_a_b` between two sensors: `T_ref_a⁻¹ · T_ref_b`.
    pub fn t_a_b(&self, a: &str, b: &str) -> Option<Isometry3<f64>> {
        Some(self.sensor(a)?.t_ref_sensor.inverse() * self.sensor(b)?.t_ref_sensor)
    }

    /// The truth as a calibrated rig file (`report::CalibFile`, the format `rigcal solve`
    /// writes, with `provenance.truth = true` and no σ), so `rigcal diff` compares a result
    /// with its truth directly. `rig` names the rig; `rig_file` is recorded in provenance.
    pub fn to_calib_file(&self, rig: &str, rig_file: &str) -> Result<CalibFile, TruthError> {
        let mut calib = CalibFile::new(
            rig,
            &self.reference,
            Provenance {
                rigcal_version: env!("CARGO_PKG_VERSION").to_string(),
                rig_file: rig_file.to_string(),
                rig_sha256: String::new(),
                truth: true,
                inputs: Vec::new(),
                captures: Vec::new(),
            },
        );
        for s in &self.sensors {
            let extrinsic = Extrinsic::from_pose(&SE3::from_isometry(&s.t_ref_sensor), None);
            match (s.kind, &s.camera) {
                (SensorKind::EventCamera | SensorKind::FrameCamera, Some(c)) => {
                    let names = distortion_names(&c.model).ok_or_else(|| {
                        TruthError::Serialize(format!(
                            "sensor `{}`: unknown camera model `{}`",
                            s.name, c.model
                        ))
                    })?;
                    if c.intrinsics.len() != 4 + names.len() {
                        return Err(TruthError::Serialize(format!(
                            "sensor `{}`: {} needs {} intrinsics, got {}",
                            s.name,
                            c.model,
                            4 + names.len(),
                            c.intrinsics.len()
                        )));
                    }
                    calib.cameras.push(CameraCalib {
                        name: s.name.clone(),
                        kind: if s.kind == SensorKind::EventCamera {
                            CameraKind::Event
                        } else {
                            CameraKind::Frame
                        },
                        model: c.model.clone(),
                        resolution: c.resolution,
                        topic: None,
                        intrinsics: NamedValues::from_pairs(&INTRINSIC_NAMES, &c.intrinsics[..4]),
                        intrinsics_sigma: None,
                        distortion: NamedValues::from_pairs(names, &c.intrinsics[4..]),
                        distortion_sigma: None,
                        extrinsic,
                    });
                }
                (SensorKind::Lidar, _) => calib.lidars.push(LidarCalib {
                    name: s.name.clone(),
                    topic: None,
                    extrinsic,
                }),
                _ => {
                    return Err(TruthError::Serialize(format!(
                        "camera `{}` has no camera model",
                        s.name
                    )));
                }
            }
        }
        Ok(calib)
    }

    /// The TOML text.
    pub fn to_toml(&self) -> Result<String, TruthError> {
        toml::to_string(self).map_err(|e| TruthError::Serialize(e.to_string()))
    }

    /// Parses TOML text; `path` names the source in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, TruthError> {
        let t: Truth = toml::from_str(text).map_err(|e| TruthError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        if t.version != TRUTH_VERSION {
            return Err(TruthError::Version {
                path: path.to_path_buf(),
                found: t.version,
            });
        }
        if t.sensor(&t.reference).is_none() {
            return Err(TruthError::UnknownReference {
                path: path.to_path_buf(),
                name: t.reference.clone(),
            });
        }
        Ok(t)
    }

    /// Writes `truth.toml`-style text to `path`.
    pub fn write(&self, path: &Path) -> Result<(), TruthError> {
        let text = self.to_toml()?;
        std::fs::write(path, text).map_err(|source| TruthError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a truth file.
    pub fn read(path: &Path) -> Result<Self, TruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};

    use super::super::lidar_presets::LidarPreset;
    use super::*;

    pub(crate) fn sample() -> Truth {
        let base = Isometry3::from_parts(
            Translation3::new(-0.8, 0.1, 1.05),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        );
        Truth {
            version: TRUTH_VERSION,
            seed: 42,
            duration_s: 10.0,
            reference: "evk4_left".into(),
            sensors: vec![
                SensorTruth {
                    name: "evk4_left".into(),
                    kind: SensorKind::EventCamera,
                    t_ref_sensor: Isometry3::identity(),
                    camera: Some(CameraTruth {
                        model: "pinhole-none".into(),
                        resolution: [1280, 720],
                        intrinsics: vec![1646.09, 1646.09, 639.5, 359.5],
                    }),
                    event: Some(EventCameraConfig::default()),
                    lidar: None,
                    frame: None,
                    frame_rate_hz: None,
                },
                SensorTruth {
                    name: "os1".into(),
                    kind: SensorKind::Lidar,
                    t_ref_sensor: Isometry3::from_parts(
                        Translation3::new(0.06, -0.1, 0.0),
                        UnitQuaternion::from_euler_angles(
                            -std::f64::consts::FRAC_PI_2,
                            0.0,
                            -std::f64::consts::FRAC_PI_2,
                        ),
                    ),
                    camera: None,
                    event: None,
                    lidar: Some(LidarConfig::new(LidarPreset::ouster_os1_64())),
                    frame: None,
                    frame_rate_hz: None,
                },
            ],
            rig_trajectory: Trajectory::calibration_sweep(base, 1.0, 8.0, 0.4, 0.5),
            target_trajectory: Trajectory::fixed(Isometry3::identity()),
        }
    }

    #[test]
    fn truth_file_round_trips_bit_exactly() {
        let t = sample();
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = dir.path().join("truth.toml");
        t.write(&path).expect("writable");
        let back = Truth::read(&path).expect("readable");
        assert_eq!(back, t);
        // Poses the simulation evaluates are identical too.
        for k in 0..50 {
            let s = k as f64 * 0.2;
            assert_eq!(back.rig_trajectory.pose(s), t.rig_trajectory.pose(s));
        }
        let text = std::fs::read_to_string(&path).expect("readable");
        assert!(text.contains("[[sensor]]") && text.contains("T_ref_sensor"));
    }

    #[test]
    fn truth_as_calib_file_carries_the_parameters() {
        let t = sample();
        let c = t.to_calib_file("demo", "demo.toml").expect("convertible");
        assert!(c.provenance.truth);
        let text = c.to_toml_string().expect("serialisable");
        let back = CalibFile::from_toml_str(&text, "truth.calib.toml").expect("valid calib file");
        let cam = back.camera("evk4_left").expect("present");
        assert_eq!(cam.model, "pinhole-none");
        let lidar = back
            .extrinsic("os1")
            .and_then(|e| e.pose())
            .expect("lidar extrinsic");
        let want = t.sensor("os1").expect("present").t_ref_sensor;
        let d = lidar.to_isometry().inverse() * want;
        assert!(d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9);
    }

    #[test]
    fn bad_truth_files_name_the_problem() {
        let t = sample();
        let text = t.to_toml().expect("serialisable");
        let p = Path::new("x/truth.toml");
        let bad = text.replacen("reference = \"evk4_left\"", "reference = \"nope\"", 1);
        assert!(matches!(
            Truth::from_toml(&bad, p),
            Err(TruthError::UnknownReference { .. })
        ));
        let bad = text.replacen("version = 1", "version = 7", 1);
        assert!(matches!(
            Truth::from_toml(&bad, p),
            Err(TruthError::Version { found: 7, .. })
        ));
        let bad = text.replacen("seed = 42", "seed = 42\nsede = 1", 1);
        match Truth::from_toml(&bad, p) {
            Err(TruthError::Parse { message, .. }) => {
                assert!(message.contains("sede"), "{message}")
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }
}
