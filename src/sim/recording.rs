//! A whole simulated recording: a rig (event cameras, frame cameras and lidars with their
//! extrinsics), a scene and a trajectory, simulated and written through the `sources` writers.
//!
//! Output directory layout ([`Recording::write`]):
//! - `<camera>.raw`: Prophesee EVT 3.0 events, one file per event camera, timestamps in µs
//!   from the recording start (the EVT3 resolution);
//! - `<lidar>/sweep_NNNNNN.pcd`: one binary PCD per revolution with `x y z intensity
//!   reflectivity ring t` (`t` in ns from the recording start; points in the lidar frame at
//!   their firing time);
//! - `<frame camera>/<t_ns>.png`: 8-bit grayscale images at the camera's rate (default
//!   10 Hz from t = 0), `t_ns` zero-padded to 19 digits so names sort by time;
//! - `truth.toml`: the [`Truth`] (every parameter the simulation used);
//! - `truth.calib.toml`: the truth as a calibrated rig file (`report::CalibFile`,
//!   `provenance.truth = true`), for `rigcal diff result.calib.toml truth.calib.toml`.
//!
//! The lidars run first (in parallel over revolutions, in batches so clouds never all sit in
//! memory); the laser spots each camera can see are kept and fed to the event cameras, which
//! then run in parallel. Output is deterministic for a given seed and any thread count.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::camera_model::RigCamera;
use super::event_camera::{
    EventCameraConfig, EventCameraSim, EventSensorPreset, EventStats, LaserSpot,
};
use super::event_noise::to_ns;
use super::frame_camera::{FrameCameraConfig, FrameCameraSim, GrayImage};
use super::lidar::{LidarConfig, LidarSim, LidarSweep};
use super::lidar_presets::LidarPreset;
use super::scene::Scene;
use super::trajectory::Trajectory;
use super::truth::{CameraTruth, SensorKind, SensorTruth, TRUTH_VERSION, Truth};
use crate::geometry::camera::CameraModel;
use crate::sources::SourceError;
use crate::sources::events::Resolution;
use crate::sources::evt3_writer::{RawFileWriter, WriteError};
use crate::sources::pcd_writer::write_pcd;
use crate::sources::pointcloud::PointCloud;

/// An event camera of the simulated rig.
#[derive(Clone, Debug)]
pub struct SimEventCamera {
    /// Sensor name (file stem of its `.raw`).
    pub name: String,
    /// Projection model and resolution.
    pub camera: RigCamera,
    /// `T_ref_cam`.
    pub t_ref_cam: Isometry3<f64>,
    /// Sensor settings.
    pub config: EventCameraConfig,
}

/// A frame camera of the simulated rig: grayscale images at `rate_hz` from `t = 0`.
#[derive(Clone, Debug)]
pub struct SimFrameCamera {
    /// Sensor name (directory of its PNGs).
    pub name: String,
    /// Projection model and resolution.
    pub camera: RigCamera,
    /// `T_ref_cam`.
    pub t_ref_cam: Isometry3<f64>,
    /// Image settings.
    pub config: FrameCameraConfig,
    /// Frame rate, Hz (default [`FRAME_RATE_HZ`]).
    pub rate_hz: f64,
}

/// Default frame rate of simulated frame cameras, Hz (the rig file's `simulate.rate_hz`
/// default).
pub const FRAME_RATE_HZ: f64 = crate::config::DEFAULT_FRAME_RATE_HZ;

impl SimFrameCamera {
    /// The frame times in seconds: `k / rate_hz` for every `k ≥ 0` before `duration_s`.
    pub fn frame_times(&self, duration_s: f64) -> Vec<f64> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Vec::new();
        }
        let n = (duration_s * self.rate_hz).ceil().max(0.0) as u64;
        (0..n)
            .map(|k| k as f64 / self.rate_hz)
            .filter(|t| *t < duration_s)
            .collect()
    }
}

/// A lidar of the simulated rig.
#[derive(Clone, Debug)]
pub struct SimLidar {
    /// Sensor name (directory of its PCDs).
    pub name: String,
    /// Settings.
    pub config: LidarConfig,
    /// `T_ref_lidar`.
    pub t_ref_lidar: Isometry3<f64>,
}

/// Everything needed to simulate a recording.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Name of the rig (recorded in `truth.calib.toml`).
    pub name: String,
    /// The rig file it was made from, as recorded in `truth.calib.toml`'s provenance (empty
    /// for built-in rigs).
    pub rig_file: String,
    /// Name of the reference sensor (its frame is the rig frame).
    pub reference: String,
    /// The world.
    pub scene: Scene,
    /// `T_world_ref(t)`.
    pub rig: Trajectory,
    /// Length, seconds.
    pub duration_s: f64,
    /// Master seed (sensor seeds are derived from it).
    pub seed: u64,
    /// Event cameras.
    pub event_cameras: Vec<SimEventCamera>,
    /// Lidars.
    pub lidars: Vec<SimLidar>,
    /// Frame cameras.
    pub frame_cameras: Vec<SimFrameCamera>,
}

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// Creating the output directory failed.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing events failed.
    #[error(transparent)]
    Events(#[from] WriteError),
    /// Writing a point cloud failed.
    #[error(transparent)]
    Cloud(#[from] SourceError),
    /// Writing the truth failed.
    #[error(transparent)]
    Truth(#[from] super::truth::TruthError),
    /// A camera's resolution does not fit the EVT3 format.
    #[error("event camera `{name}`: resolution {width}x{height} exceeds EVT3's 2048x2048")]
    Resolution {
        /// Camera name.
        name: String,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
}

fn poisoned() -> RecordingError {
    RecordingError::Io {
        path: PathBuf::new(),
        source: std::io::Error::other("an event writer was poisoned by a panicking thread"),
    }
}

/// What was produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordingSummary {
    /// Per event camera: name and statistics.
    pub event_cameras: Vec<(String, EventStats)>,
    /// Per lidar: name, revolutions and points.
    pub lidars: Vec<(String, u64, u64)>,
    /// Per frame camera: name and images.
    pub frame_cameras: Vec<(String, u64)>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// A consumer of one camera's event chunks (in time order).
pub type EventSink<'a, E> =
    Box<dyn FnMut(&crate::sources::EventChunk) -> Result<(), E> + Send + 'a>;

/// Rotation whose columns are the images of the frame's x, y, z axes.
fn rotation_from_columns(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(
        &[x, y, z],
    )))
}

impl Recording {
    /// The demo rig: a stereo pair of EVK4-sized event cameras (`evk4_left` is the reference,
    /// `evk4_right` 12 cm to its right, both `pinhole-radtan` with mild barrel distortion) and
    /// an Ouster OS1-64 10 cm above, sweeping in front of the box target of
    /// [`Scene::demo_room`]: 10 % of `duration_s` static, 80 % sweep, 10 % static.
    pub fn demo(duration_s: f64, seed: u64) -> Self {
        // Reference (camera) frame looking along world +x: x → −y, y → −z, z → +x.
        let base = Isometry3::from_parts(
            Translation3::new(-0.8, 0.0, 1.05),
            rotation_from_columns(-Vector3::y(), -Vector3::z(), Vector3::x()),
        );
        let stat = 0.1 * duration_s;
        let rig = Trajectory::calibration_sweep(base, stat, duration_s - 2.0 * stat, 0.4, 0.5);
        let p = EventSensorPreset::evk4();
        let [w, h] = p.resolution;
        let intr = |fx: f64, cx: f64, k1: f64| {
            [
                fx,
                fx * 1.001,
                cx,
                (h as f64 - 1.0) / 2.0 + 1.5,
                k1,
                0.02,
                2e-4,
                -1e-4,
                0.0,
            ]
        };
        let cam = |name: &str, i: u64, params: [f64; 9], t: Isometry3<f64>| SimEventCamera {
            name: name.to_string(),
            camera: RigCamera::from_kalibr("pinhole-radtan", &params, p.resolution)
                .expect("the demo's intrinsics are valid pinhole-radtan parameters"),
            t_ref_cam: t,
            config: EventCameraConfig {
                seed: seed.wrapping_add(i),
                ..EventCameraConfig::default()
            },
        };
        let left = cam(
            "evk4_left",
            1,
            intr(p.focal_px, (w as f64 - 1.0) / 2.0 - 2.0, -0.08),
            Isometry3::identity(),
        );
        let right = cam(
            "evk4_right",
            2,
            intr(p.focal_px * 0.998, (w as f64 - 1.0) / 2.0 + 3.0, -0.07),
            Isometry3::from_parts(
                Translation3::new(0.12, 0.001, -0.002),
                UnitQuaternion::from_euler_angles(0.002, -0.003, 0.001),
            ),
        );
        let lidar = SimLidar {
            name: "os1".to_string(),
            config: LidarConfig {
                seed: seed.wrapping_add(100),
                ..LidarConfig::new(LidarPreset::ouster_os1_64())
            },
            // Lidar x → ref z, y → −x, z → −y; 10 cm above (ref −y).
            t_ref_lidar: Isometry3::from_parts(
                Translation3::new(0.06, -0.1, 0.0),
                rotation_from_columns(Vector3::z(), -Vector3::x(), -Vector3::y()),
            ),
        };
        Recording {
            name: "simulated".to_string(),
            rig_file: String::new(),
            reference: "evk4_left".to_string(),
            scene: Scene::demo_room(),
            rig,
            duration_s,
            seed,
            event_cameras: vec![left, right],
            lidars: vec![lidar],
            frame_cameras: Vec::new(),
        }
    }

    /// The truth of this recording.
    pub fn truth(&self) -> Truth {
        let mut sensors = Vec::new();
        for c in &self.event_cameras {
            sensors.push(SensorTruth {
                name: c.name.clone(),
                kind: SensorKind::EventCamera,
                t_ref_sensor: c.t_ref_cam,
                camera: Some(CameraTruth {
                    model: c.camera.model.kalibr_name().to_string(),
                    resolution: c.camera.resolution,
                    intrinsics: c.camera.model.params().iter().copied().collect(),
                }),
                event: Some(c.config.clone()),
                lidar: None,
                frame: None,
                frame_rate_hz: None,
            });
        }
        for l in &self.lidars {
            sensors.push(SensorTruth {
                name: l.name.clone(),
                kind: SensorKind::Lidar,
                t_ref_sensor: l.t_ref_lidar,
                camera: None,
                event: None,
                lidar: Some(l.config.clone()),
                frame: None,
                frame_rate_hz: None,
            });
        }
        for c in &self.frame_cameras {
            sensors.push(SensorTruth {
                name: c.name.clone(),
                kind: SensorKind::FrameCamera,
                t_ref_sensor: c.t_ref_cam,
                camera: Some(CameraTruth {
                    model: c.camera.model.kalibr_name().to_string(),
                    resolution: c.camera.resolution,
                    intrinsics: c.camera.model.params().iter().copied().collect(),
                }),
                event: None,
                lidar: None,
                frame: Some(c.config.clone()),
                frame_rate_hz: Some(c.rate_hz),
            });
        }
        Truth {
            version: TRUTH_VERSION,
            seed: self.seed,
            duration_s: self.duration_s,
            reference: self.reference.clone(),
            sensors,
            rig_trajectory: self.rig.clone(),
            target_trajectory: self.scene.target_motion.clone(),
        }
    }

    fn lidar_sims(&self) -> Vec<LidarSim> {
        self.lidars
            .iter()
            .map(|l| LidarSim {
                config: l.config.clone(),
                t_rig_lidar: l.t_ref_lidar,
            })
            .collect()
    }

    /// Simulates everything. `on_sweep(lidar index, sweep)` receives every revolution in
    /// order; `event_sink(camera index)` makes the sink for each camera's event chunks. Both
    /// may fail; the first error stops the work and is returned.
    pub fn simulate<'a, E: Send>(
        &self,
        mut on_sweep: impl FnMut(usize, &LidarSweep) -> Result<(), E>,
        event_sink: impl Fn(usize) -> EventSink<'a, E> + Sync,
    ) -> Result<Vec<EventStats>, E> {
        let cams: Vec<EventCameraSim> = self
            .event_cameras
            .iter()
            .enumerate()
            .map(|(i, c)| EventCameraSim {
                camera: &c.camera,
                t_rig_cam: c.t_ref_cam,
                config: c.config.clone(),
                index: i as u64,
            })
            .collect();
        let mut spots: Vec<Vec<LaserSpot>> = vec![Vec::new(); cams.len()];
        for (li, lidar) in self.lidar_sims().iter().enumerate() {
            let n = (self.duration_s * lidar.config.preset.rate_hz)
                .floor()
                .max(0.0) as u64;
            for b0 in (0..n).step_by(8) {
                // each revolution with the laser spots every camera sees of it
                let sweeps: Vec<(LidarSweep, Vec<Vec<LaserSpot>>)> = (b0..(b0 + 8).min(n))
                    .into_par_iter()
                    .map(|i| {
                        let s = lidar.sweep(&self.scene, &self.rig, i);
                        let seen = cams
                            .iter()
                            .map(|c| c.spots_in_view(&self.rig, &s.points))
                            .collect();
                        (s, seen)
                    })
                    .collect();
                for (s, seen) in sweeps {
                    on_sweep(li, &s)?;
                    for (sp, seen) in spots.iter_mut().zip(seen) {
                        sp.extend(seen);
                    }
                }
            }
        }
        cams.par_iter()
            .enumerate()
            .map(|(i, c)| {
                let mut sink = event_sink(i);
                let mut err = None;
                let stats = c.simulate(
                    &self.scene,
                    &self.rig,
                    self.duration_s,
                    &spots[i],
                    &mut |chunk| {
                        if err.is_none()
                            && let Err(e) = sink(chunk)
                        {
                            err = Some(e);
                        }
                    },
                );
                match err {
                    Some(e) => Err(e),
                    None => Ok(stats),
                }
            })
            .collect()
    }

    /// Simulates and writes the recording into `dir` (created if missing); see the module
    /// doc for the layout.
    pub fn write(&self, dir: &Path) -> Result<RecordingSummary, RecordingError> {
        let mkdir = |p: &Path| {
            std::fs::create_dir_all(p).map_err(|source| RecordingError::Io {
                path: p.to_path_buf(),
                source,
            })
        };
        mkdir(dir)?;
        let mut summary = RecordingSummary::default();
        let mut writers = Vec::new();
        for c in &self.event_cameras {
            let [w, h] = c.camera.resolution;
            if w > 2048 || h > 2048 {
                return Err(RecordingError::Resolution {
                    name: c.name.clone(),
                    width: w,
                    height: h,
                });
            }
            let path = dir.join(format!("{}.raw", c.name));
            let res = Resolution {
                width: w as u16,
                height: h as u16,
            };
            writers.push(std::sync::Mutex::new(Some(RawFileWriter::create(
                &path, res,
            )?)));
            summary.files.push(path);
        }
        for l in &self.lidars {
            mkdir(&dir.join(&l.name))?;
            summary.lidars.push((l.name.clone(), 0, 0));
        }
        let lidar_names: Vec<String> = self.lidars.iter().map(|l| l.name.clone()).collect();
        let mut files = Vec::new();
        let mut counts = vec![(0u64, 0u64); self.lidars.len()];
        let stats = self.simulate(
            |li, sweep| -> Result<(), RecordingError> {
                let path = dir
                    .join(&lidar_names[li])
                    .join(format!("sweep_{:06}.pcd", sweep.index));
                write_pcd(&path, &sweep_cloud(sweep))?;
                counts[li].0 += 1;
                counts[li].1 += sweep.points.len() as u64;
                files.push(path);
                Ok(())
            },
            |i| {
                let w = &writers[i];
                Box::new(move |chunk| {
                    let mut g = w.lock().map_err(|_| poisoned())?;
                    match g.as_mut() {
                        Some(w) => w.write_chunk(chunk).map_err(RecordingError::from),
                        None => Err(poisoned()),
                    }
                })
            },
        )?;
        for w in writers {
            if let Some(w) = w.into_inner().map_err(|_| poisoned())? {
                w.finish()?;
            }
        }
        for (l, c) in summary.lidars.iter_mut().zip(&counts) {
            l.1 = c.0;
            l.2 = c.1;
        }
        summary.files.extend(files);
        let frames = self.write_frames(dir, &mut summary)?;
        summary.files.extend(frames);
        summary.event_cameras = self
            .event_cameras
            .iter()
            .map(|c| c.name.clone())
            .zip(stats)
            .collect();
        self.write_truth(dir, &mut summary.files)?;
        Ok(summary)
    }

    /// Renders every frame camera's images in order (camera by camera, frame by frame):
    /// `f(camera index, frame index, stamp ns, image)`. The first error stops the work.
    pub fn for_each_frame<E>(
        &self,
        mut f: impl FnMut(usize, u64, i64, &GrayImage) -> Result<(), E>,
    ) -> Result<(), E> {
        for (i, c) in self.frame_cameras.iter().enumerate() {
            let sim = FrameCameraSim {
                camera: &c.camera,
                t_rig_cam: c.t_ref_cam,
                config: c.config.clone(),
                index: i as u64,
            };
            for (k, t) in c.frame_times(self.duration_s).into_iter().enumerate() {
                let img = sim.render(&self.scene, &self.rig, t, k as u64);
                f(i, k as u64, to_ns(t), &img)?;
            }
        }
        Ok(())
    }

    /// Renders every frame camera's images into `dir/<camera>/<t_ns>.png` (`t_ns` zero-padded
    /// to 19 digits, so names sort by time), counts them into `summary` and returns their
    /// paths.
    pub(crate) fn write_frames(
        &self,
        dir: &Path,
        summary: &mut RecordingSummary,
    ) -> Result<Vec<PathBuf>, RecordingError> {
        for c in &self.frame_cameras {
            let sub = dir.join(&c.name);
            std::fs::create_dir_all(&sub).map_err(|source| RecordingError::Io {
                path: sub.clone(),
                source,
            })?;
        }
        summary.frame_cameras = self
            .frame_cameras
            .iter()
            .map(|c| (c.name.clone(), 0))
            .collect();
        let mut files = Vec::new();
        self.for_each_frame(|i, _, t_ns, img| -> Result<(), RecordingError> {
            let path = dir
                .join(&self.frame_cameras[i].name)
                .join(format!("{t_ns:019}.png"));
            img.write_png(&path).map_err(|source| RecordingError::Io {
                path: path.clone(),
                source,
            })?;
            summary.frame_cameras[i].1 += 1;
            files.push(path);
            Ok(())
        })?;
        Ok(files)
    }

    /// Writes `truth.toml` and `truth.calib.toml` into `dir` and appends their paths.
    pub(crate) fn write_truth(
        &self,
        dir: &Path,
        files: &mut Vec<PathBuf>,
    ) -> Result<(), RecordingError> {
        let truth = self.truth();
        let truth_path = dir.join("truth.toml");
        truth.write(&truth_path)?;
        files.push(truth_path);
        let calib = truth.to_calib_file(&self.name, &self.rig_file)?;
        let calib_path = dir.join("truth.calib.toml");
        let text = calib
            .to_toml_string()
            .map_err(|e| super::truth::TruthError::Serialize(e.to_string()))?;
        std::fs::write(&calib_path, text).map_err(|source| RecordingError::Io {
            path: calib_path.clone(),
            source,
        })?;
        files.push(calib_path);
        Ok(())
    }
}

/// One revolution as a `sources` point cloud (x, y, z, intensity, reflectivity, ring, t ns).
pub fn sweep_cloud(sweep: &LidarSweep) -> PointCloud {
    let n = sweep.points.len();
    let mut c = PointCloud::with_capacity(n);
    let mut intensity = Vec::with_capacity(n);
    let mut reflectivity = Vec::with_capacity(n);
    let mut ring = Vec::with_capacity(n);
    let mut t = Vec::with_capacity(n);
    for p in &sweep.points {
        c.x.push(p.position.x as f64);
        c.y.push(p.position.y as f64);
        c.z.push(p.position.z as f64);
        intensity.push(p.intensity);
        reflectivity.push(p.reflectivity);
        ring.push(p.ring);
        t.push((p.t_s * 1e9).round() as i64);
    }
    c.width = n as u32;
    c.intensity = Some(intensity);
    c.reflectivity = Some(reflectivity);
    c.ring = Some(ring);
    c.t_ns = Some(t);
    c.time_field = Some("t".to_string());
    c
}
