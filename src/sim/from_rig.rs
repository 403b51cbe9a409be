//! The rig file mapped onto a [`Recording`]: every sensor with `source = { simulate = … }`,
//! the `[simulation]` table's scene and motion, and the `[target]`.
//!
//! Conventions (what a rig file's simulation keys mean):
//! - **World frame** = the reference sensor's frame at `t = 0`. Scene keys
//!   (`target_xyz_m`, `target_rpy_deg`, `room_size_m`) are in that frame, and the rig
//!   trajectory is `T_world_ref(t)` with `T_world_ref(0) = I` (every motion segment starts
//!   and ends at rest at the identity).
//! - **Up**: a lidar reference has z up (x forward, y left); a camera reference has −y up
//!   (x right, y down, z forward). The room is a box of `room_size_m` (along the reference's
//!   axes) centred on the reference; its floor is the face on the down side, the light comes
//!   from above.
//! - **Target frame**: `T_world_target = (target_xyz_m, R(target_rpy_deg))` with
//!   `R = Rz(yaw)·Ry(pitch)·Rx(roll)`. A box target's frame is its centre with axes along
//!   `size_m`'s x, y, z (the frame of `lidar::target_faces::TargetShape::Box`, whose
//!   `edges()` are the 12 model lines); its six faces are uniform — x faces dark, y faces
//!   bright, z faces mid-grey, each with its own lidar reflectivity — so its edges are the
//!   only lines on it and each shows in the events. A
//!   checkerboard is a board of `(columns + 1) × (rows + 1)` squares centred on the target
//!   origin in its x–y plane (normal +z, the frame of `TargetShape::Board`), the square at its
//!   −x, −y corner dark. A planar line set is a light board spanning the lines (5 cm margin)
//!   with each line painted 1 cm wide, centred on the model line. Non-planar line sets are not
//!   simulated.
//! - **Stand**: a target above the floor stands on a 10 × 10 cm column under its centre,
//!   from the floor up to 1 mm below the target's lowest corner (so it never touches the
//!   target's faces).
//! - **Motion**: `kind = "sweep"` segments oscillate about the identity in translation (peak
//!   `amplitude_m` per axis) and rotation (peak `amplitude_deg` per axis), each axis a sum of
//!   two sinusoids with incommensurate frequencies, the slowest of period `period_s`, with
//!   1 s `sin²` ramps (C¹ at the segment ends); gaps and `static` segments hold the identity.
//! - **Sensors**: event-camera presets `evk4`, `davis346` (resolution must match), frame-camera
//!   presets `bfs-u3-16s2m`, `bfs-u3-04s2m` (resolution the preset's or 2×2 / 4×4 binned;
//!   images at `rate_hz`, default 10 Hz, from `t = 0`, rendered as `sim::frame_camera` says
//!   with its default settings), lidar presets `os1-64`, `os1-128`, `vlp-16`; true intrinsics
//!   with missing distortion coefficients = 0; `T_ref_sensor = (xyz_m, R(rpy_deg))`.
//!   `noise_scale` multiplies every noise source (event threshold mismatch σ_C, timestamp
//!   jitter, background activity and hot-pixel fraction; image read noise; lidar range noise
//!   and dropout); 0 gives noise-free data (refractory period, optical blur and laser-spot
//!   events are sensor physics, not noise, and stay). Sensor seeds are derived from `seed`:
//!   event camera `i` gets `seed + 1 + i`, lidar `j` `seed + 100 + j`, frame camera `k`
//!   `seed + 200 + k`.

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};

use super::camera_model::RigCamera;
use super::event_camera::EventCameraConfig;
use super::frame_camera::FrameCameraConfig;
use super::lidar::LidarConfig;
use super::lidar_presets::LidarPreset;
use super::material::Material;
use super::recording::{Recording, SimEventCamera, SimFrameCamera, SimLidar};
use super::scene::{Body, Scene, Surface};
use super::texture::{PaintedLine, Texture};
use super::trajectory::{Harmonic, Motion, Segment, Trajectory, TrajectoryError};
use crate::config::{
    MotionKind, MotionSegment, RigFile, SensorKind, SensorPreset, SimulatedSensor, TargetShape,
};
use crate::geometry::SE3;

/// Why a rig file cannot be simulated. Every variant names the sensor or table at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FromRigError {
    /// No `[simulation]` table.
    #[error(
        "the rig has no `[simulation]` table; add one with at least `duration_s` to simulate it"
    )]
    MissingSimulation,
    /// `simulation.duration_s` is not a positive finite number.
    #[error("simulation.duration_s must be a positive number of seconds, found {0}")]
    Duration(f64),
    /// `simulation.noise_scale` is negative or not finite.
    #[error("simulation.noise_scale must be ≥ 0, found {0}")]
    NoiseScale(f64),
    /// No reference sensor is named (and the rig has more than one sensor).
    #[error("the rig names no `reference` sensor; the simulated world is the reference's frame")]
    NoReference,
    /// The reference names no sensor.
    #[error("reference `{0}` is not a sensor of the rig")]
    UnknownReference(String),
    /// A sensor of a simulated rig has a recorded source.
    #[error("{kind} `{sensor}` has no `simulate` source; a simulated rig simulates every sensor")]
    NotSimulated {
        /// Sensor name.
        sensor: String,
        /// `event camera`, `frame camera` or `lidar`.
        kind: &'static str,
    },
    /// A preset of the wrong sensor kind (a lidar preset on a camera, an event-camera preset
    /// on a frame camera, …).
    #[error("{kind} `{sensor}`: `{preset}` is not {kind} preset; expected one of {expected}")]
    WrongPreset {
        /// Sensor name.
        sensor: String,
        /// `event camera`, `frame camera` or `lidar`.
        kind: &'static str,
        /// The preset given.
        preset: &'static str,
        /// The presets that fit.
        expected: String,
    },
    /// The camera's resolution is not one its preset has (a frame camera's may be binned).
    #[error(
        "{kind} `{sensor}`: resolution {}x{} does not match the `{preset}` preset's {}x{}{}",
        resolution[0], resolution[1], expected[0], expected[1],
        if *kind == "frame camera" { " (or its 2×2 / 4×4 binning)" } else { "" }
    )]
    ResolutionMismatch {
        /// `event camera` or `frame camera`.
        kind: &'static str,
        /// Sensor name.
        sensor: String,
        /// The preset.
        preset: &'static str,
        /// The rig file's `resolution`.
        resolution: [u32; 2],
        /// The preset's.
        expected: [u32; 2],
    },
    /// A simulated camera without `intrinsics`.
    #[error("camera `{sensor}`: a simulated camera needs its true `intrinsics`")]
    MissingIntrinsics {
        /// Sensor name.
        sensor: String,
    },
    /// A distortion coefficient the camera model does not have.
    #[error("camera `{sensor}`: simulated `{parameter}`, which `{model}` does not have")]
    ParameterNotInModel {
        /// Sensor name.
        sensor: String,
        /// The coefficient.
        parameter: &'static str,
        /// The model.
        model: &'static str,
    },
    /// The intrinsics do not make a valid camera.
    #[error("camera `{sensor}`: invalid true intrinsics: {message}")]
    Camera {
        /// Sensor name.
        sensor: String,
        /// What the camera model rejected.
        message: String,
    },
    /// A frame camera's `rate_hz` is not in `(0, max]` of its preset.
    #[error("frame camera `{sensor}`: rate_hz = {rate_hz} is outside (0, {max_hz}] of its preset")]
    FrameRate {
        /// Sensor name.
        sensor: String,
        /// The rate given.
        rate_hz: f64,
        /// The preset's maximum.
        max_hz: f64,
    },
    /// The target cannot be built.
    #[error("target: {0}")]
    Target(String),
    /// The motion segments do not make a trajectory.
    #[error("simulation.motion: {0}")]
    Motion(#[from] TrajectoryError),
    /// A `slide` segment without a usable `axis`.
    #[error(
        "simulation: the `slide` segment over [{}, {}] s needs a finite, non-zero `axis`, found {}",
        span_s[0], span_s[1],
        axis.map_or("none".to_string(), |a| format!("[{}, {}, {}]", a[0], a[1], a[2]))
    )]
    SlideAxis {
        /// The segment's span, seconds.
        span_s: [f64; 2],
        /// The axis given, if any.
        axis: Option<[f64; 3]>,
    },
}

/// Maps a (validated) rig file onto the [`Recording`] that simulates it; see the module doc
/// for the conventions. Set [`Recording::rig_file`] to record the rig file's path in the
/// truth's provenance.
pub fn recording_from_rig(rig: &RigFile) -> Result<Recording, FromRigError> {
    let sim = rig
        .simulation
        .as_ref()
        .ok_or(FromRigError::MissingSimulation)?;
    let duration_s = *sim.duration_s;
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(FromRigError::Duration(duration_s));
    }
    let noise = sim.noise_scale();
    if !(noise.is_finite() && noise >= 0.0) {
        return Err(FromRigError::NoiseScale(noise));
    }
    let reference = rig
        .reference_name()
        .ok_or(FromRigError::NoReference)?
        .to_string();
    let reference_kind = rig
        .sensor_kind(&reference)
        .ok_or_else(|| FromRigError::UnknownReference(reference.clone()))?;
    for s in rig.sensors() {
        if s.source.simulate.is_none() {
            return Err(FromRigError::NotSimulated {
                sensor: s.name.to_string(),
                kind: kind_name(s.kind),
            });
        }
    }
    let seed = sim.seed;
    let mut event_cameras = Vec::new();
    for (i, cam) in rig.event_camera.iter().enumerate() {
        let name = cam.name.to_string();
        let simulated = simulate_of(&cam.source, &name, SensorKind::EventCamera)?;
        let camera = simulated_camera(
            &name,
            SensorKind::EventCamera,
            simulated,
            *cam.model,
            *cam.resolution,
        )?;
        let mut config = EventCameraConfig {
            seed: seed.wrapping_add(1 + i as u64),
            ..EventCameraConfig::default()
        };
        config.contrast_sigma *= noise;
        config.jitter_sigma_s *= noise;
        config.background_rate_hz *= noise;
        config.hot_pixel_fraction *= noise;
        event_cameras.push(SimEventCamera {
            name,
            camera,
            t_ref_cam: pose(simulated.xyz_m(), simulated.rpy_deg()),
            config,
        });
    }
    let mut lidars = Vec::new();
    for (j, l) in rig.lidar.iter().enumerate() {
        let name = l.name.to_string();
        let simulated = simulate_of(&l.source, &name, SensorKind::Lidar)?;
        let preset = match *simulated.preset {
            SensorPreset::Os1_64 => LidarPreset::ouster_os1_64(),
            SensorPreset::Os1_128 => LidarPreset::ouster_os1_128(),
            SensorPreset::Vlp16 => LidarPreset::velodyne_vlp16(),
            p @ (SensorPreset::Evk4
            | SensorPreset::Davis346
            | SensorPreset::BlackflyS16S2M
            | SensorPreset::BlackflyS04S2M) => {
                return Err(wrong_preset(name, SensorKind::Lidar, p));
            }
        };
        let mut config = LidarConfig {
            seed: seed.wrapping_add(100 + j as u64),
            ..LidarConfig::new(preset)
        };
        config.range_noise_sigma_m *= noise;
        config.dropout_probability *= noise;
        lidars.push(SimLidar {
            name,
            config,
            t_ref_lidar: pose(simulated.xyz_m(), simulated.rpy_deg()),
        });
    }
    let mut frame_cameras = Vec::new();
    for (k, cam) in rig.frame_camera.iter().enumerate() {
        let name = cam.name.to_string();
        let simulated = simulate_of(&cam.source, &name, SensorKind::FrameCamera)?;
        let camera = simulated_camera(
            &name,
            SensorKind::FrameCamera,
            simulated,
            *cam.model,
            *cam.resolution,
        )?;
        let max_hz = simulated.preset.max_frame_rate_hz().unwrap_or(0.0);
        let rate_hz = simulated.rate_hz();
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= max_hz) {
            return Err(FromRigError::FrameRate {
                sensor: name,
                rate_hz,
                max_hz,
            });
        }
        let mut config = FrameCameraConfig {
            seed: seed.wrapping_add(200 + k as u64),
            ..FrameCameraConfig::default()
        };
        config.noise_sigma *= noise;
        frame_cameras.push(SimFrameCamera {
            name,
            camera,
            t_ref_cam: pose(simulated.xyz_m(), simulated.rpy_deg()),
            config,
            rate_hz,
        });
    }
    let up_is_z = reference_kind == SensorKind::Lidar;
    let scene = scene_from_rig(rig, up_is_z)?;
    let rig_trajectory = rig_trajectory(&sim.motion, duration_s)?;
    Ok(Recording {
        name: rig.name.to_string(),
        rig_file: String::new(),
        reference,
        scene,
        rig: rig_trajectory,
        duration_s,
        seed,
        event_cameras,
        lidars,
        frame_cameras,
    })
}

fn wrong_preset(sensor: String, kind: SensorKind, preset: SensorPreset) -> FromRigError {
    let expected: Vec<String> = SensorPreset::keys_for(kind)
        .iter()
        .map(|k| format!("`{k}`"))
        .collect();
    FromRigError::WrongPreset {
        sensor,
        kind: kind_name(kind),
        preset: preset.key(),
        expected: expected.join(", "),
    }
}

/// The camera a simulated event or frame camera is: its preset fits the kind and the
/// resolution, its true intrinsics make a valid `model`.
fn simulated_camera(
    name: &str,
    kind: SensorKind,
    simulated: &SimulatedSensor,
    model: crate::config::CameraModel,
    resolution: [u32; 2],
) -> Result<RigCamera, FromRigError> {
    let preset = *simulated.preset;
    if preset.sensor_kind() != kind {
        return Err(wrong_preset(name.to_string(), kind, preset));
    }
    let accepted = preset.accepted_resolutions();
    if !accepted.contains(&resolution) {
        return Err(FromRigError::ResolutionMismatch {
            kind: kind_name(kind),
            sensor: name.to_string(),
            preset: preset.key(),
            resolution,
            expected: accepted.first().copied().unwrap_or_default(),
        });
    }
    let params = true_intrinsics(name, model, simulated)?;
    RigCamera::from_kalibr(model.key(), &params, resolution).map_err(|e| FromRigError::Camera {
        sensor: name.to_string(),
        message: e.to_string(),
    })
}

fn kind_name(kind: SensorKind) -> &'static str {
    match kind {
        SensorKind::EventCamera => "event camera",
        SensorKind::FrameCamera => "frame camera",
        SensorKind::Lidar => "lidar",
    }
}

fn simulate_of<'a>(
    source: &'a crate::config::DataSource,
    name: &str,
    kind: SensorKind,
) -> Result<&'a SimulatedSensor, FromRigError> {
    source
        .simulate
        .as_deref()
        .ok_or_else(|| FromRigError::NotSimulated {
            sensor: name.to_string(),
            kind: kind_name(kind),
        })
}

/// `[fx, fy, cx, cy, distortion…]` in the model's order; absent coefficients are 0.
fn true_intrinsics(
    name: &str,
    model: crate::config::CameraModel,
    simulated: &SimulatedSensor,
) -> Result<Vec<f64>, FromRigError> {
    let intr = simulated
        .intrinsics
        .as_deref()
        .ok_or_else(|| FromRigError::MissingIntrinsics {
            sensor: name.to_string(),
        })?;
    let given = intr.distortion_entries();
    if let Some((p, _)) = given.iter().find(|(p, _)| !model.has_parameter(p)) {
        return Err(FromRigError::ParameterNotInModel {
            sensor: name.to_string(),
            parameter: p,
            model: model.key(),
        });
    }
    let mut params = vec![*intr.fx, *intr.fy, *intr.cx, *intr.cy];
    for p in &model.parameters()[4..] {
        params.push(
            given
                .iter()
                .find(|(g, _)| g == p)
                .map_or(0.0, |(_, v)| ***v),
        );
    }
    Ok(params)
}

/// `(xyz_m, R(rpy_deg))` with `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
fn pose(xyz_m: [f64; 3], rpy_deg: [f64; 3]) -> Isometry3<f64> {
    SE3::from_xyz_rpy_deg(xyz_m, rpy_deg).to_isometry()
}

/// `R_world_room`: the room frame (x forward, y left, z up) in the reference frame.
fn world_from_room(up_is_z: bool) -> Rotation3<f64> {
    if up_is_z {
        Rotation3::identity()
    } else {
        // Camera reference: forward = +z, left = −x, up = −y.
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::z(),
            -Vector3::x(),
            -Vector3::y(),
        ]))
    }
}

/// The room, its stand and the target (see the module doc).
fn scene_from_rig(rig: &RigFile, up_is_z: bool) -> Result<Scene, FromRigError> {
    let sim = rig
        .simulation
        .as_ref()
        .ok_or(FromRigError::MissingSimulation)?;
    let r_world_room = world_from_room(up_is_z);
    let size_ref = sim.scene.room_size_m();
    // Room extent along each room axis: the size along the reference axis it maps to.
    let mut size_room = [0.0; 3];
    for (i, s) in size_room.iter_mut().enumerate() {
        let axis = r_world_room * Vector3::ith(i, 1.0);
        let j = axis.iamax();
        *s = size_ref[j];
    }
    if size_room.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(FromRigError::Target(format!(
            "simulation.scene.room_size_m must be positive, found {size_ref:?}"
        )));
    }
    let q_world_room = UnitQuaternion::from_rotation_matrix(&r_world_room);
    // Room corner frame: the room centred on the reference.
    let half = Vector3::from(size_room) * 0.5;
    let t_world_room =
        Isometry3::from_parts(Translation3::from(-(r_world_room * half)), q_world_room);
    let mut scene = Scene::new();
    scene.lighting.towards_light =
        Unit::new_normalize(r_world_room * scene.lighting.towards_light.into_inner());
    scene.add_furnished_room(t_world_room, size_room);
    let t_world_target = pose(sim.scene.target_xyz_m(), sim.scene.target_rpy_deg());
    scene.target_motion = if sim.target_motion.is_empty() {
        Trajectory::fixed(t_world_target)
    } else {
        // the rig's motion kinds about the target's rest pose: T_world_target(t) = rest · offset
        rig_trajectory(&sim.target_motion, *sim.duration_s)?.about(t_world_target)
    };
    let Some(target) = &rig.target else {
        return Ok(scene);
    };
    let shape = target.shape().ok_or_else(|| {
        FromRigError::Target(format!(
            "a `{}` target misses the keys its kind needs",
            target.kind.key()
        ))
    })?;
    let corners = add_target(&mut scene, &shape)?;
    // The stand: a column from the floor to the target's lowest corner, under its centre.
    let room_target = t_world_room.inverse() * t_world_target;
    let lowest = corners
        .iter()
        .map(|c| (room_target * c).z)
        .fold(f64::INFINITY, f64::min);
    const STAND_SIDE_M: f64 = 0.1;
    // 1 mm below the target: never coplanar with a face.
    let top = lowest - 1e-3;
    if top > 0.02 && top < size_room[2] {
        let c = room_target.translation.vector;
        scene.add_box(
            Body::World,
            t_world_room
                * Isometry3::translation(c.x - 0.5 * STAND_SIDE_M, c.y - 0.5 * STAND_SIDE_M, 0.0),
            [STAND_SIDE_M, STAND_SIDE_M, top],
            std::array::from_fn(|_| Material::uniform(0.45).with_reflectivity(0.3)),
        );
    }
    Ok(scene)
}

/// Adds the target's surfaces (body [`Body::Target`]) and returns its corners in the target
/// frame (for the stand).
fn add_target(scene: &mut Scene, shape: &TargetShape) -> Result<Vec<Point3<f64>>, FromRigError> {
    match shape {
        TargetShape::Box { size_m } => {
            let [sx, sy, sz] = *size_m;
            if size_m.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(FromRigError::Target(format!(
                    "box size_m must be positive, found {size_m:?}"
                )));
            }
            // Faces −x, +x, −y, +y, −z, +z: uniform; the x faces dark, the y faces bright,
            // the z faces mid-grey, so every edge between two faces and every silhouette
            // against the mid-grey room has a log-contrast of at least 0.4 (several event
            // thresholds); distinct reflectivities for the lidar.
            let faces = [
                (0.1, 0.6),
                (0.1, 0.8),
                (0.9, 0.5),
                (0.9, 0.9),
                (0.45, 0.4),
                (0.5, 0.7),
            ];
            scene.add_box(
                Body::Target,
                Isometry3::translation(-0.5 * sx, -0.5 * sy, -0.5 * sz),
                *size_m,
                faces.map(|(a, r)| Material::uniform(a).with_reflectivity(r)),
            );
            let mut corners = Vec::new();
            for i in 0..8 {
                let s = |b: usize, v: f64| if i >> b & 1 == 1 { 0.5 * v } else { -0.5 * v };
                corners.push(Point3::new(s(0, sx), s(1, sy), s(2, sz)));
            }
            Ok(corners)
        }
        TargetShape::Checkerboard {
            inner_corners,
            square_m,
        } => {
            let sq = *square_m;
            if !(sq.is_finite() && sq > 0.0) || inner_corners.iter().any(|c| *c < 1) {
                return Err(FromRigError::Target(format!(
                    "checkerboard needs inner_corners ≥ 1 and square_m > 0, found {inner_corners:?}, {sq}"
                )));
            }
            let w = (inner_corners[0] + 1) as f64 * sq;
            let h = (inner_corners[1] + 1) as f64 * sq;
            let origin = Point3::new(-0.5 * w, -0.5 * h, 0.0);
            scene.add_surface(Surface {
                body: Body::Target,
                origin,
                u_axis: Vector3::x_axis(),
                v_axis: Vector3::y_axis(),
                size: [w, h],
                material: Material::textured(Texture::Checker {
                    square_m: sq,
                    dark: 0.1,
                    light: 0.9,
                })
                .with_reflectivity(0.6),
            });
            Ok(vec![
                origin,
                Point3::new(0.5 * w, -0.5 * h, 0.0),
                Point3::new(0.5 * w, 0.5 * h, 0.0),
                Point3::new(-0.5 * w, 0.5 * h, 0.0),
            ])
        }
        TargetShape::Lines { planar, lines } => {
            if !planar {
                return Err(FromRigError::Target(
                    "the simulator builds `planar_lines` targets only, not non-planar `lines`"
                        .to_string(),
                ));
            }
            planar_line_board(scene, lines)
        }
    }
}

/// A light board through the lines with each line painted on it (see the module doc).
fn planar_line_board(
    scene: &mut Scene,
    lines: &[[[f64; 3]; 2]],
) -> Result<Vec<Point3<f64>>, FromRigError> {
    let pts: Vec<Vector3<f64>> = lines
        .iter()
        .flat_map(|l| [Vector3::from(l[0]), Vector3::from(l[1])])
        .collect();
    let bad = || FromRigError::Target("planar_lines need ≥ 2 non-parallel lines".to_string());
    let p0 = *pts.first().ok_or_else(bad)?;
    let u = (pts.get(1).ok_or_else(bad)? - p0)
        .try_normalize(1e-9)
        .ok_or_else(bad)?;
    // The point farthest from the first line gives the plane.
    let off = pts
        .iter()
        .map(|p| {
            let d = p - p0;
            d - u * u.dot(&d)
        })
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .ok_or_else(bad)?;
    let v = off.try_normalize(1e-6).ok_or_else(bad)?;
    let n = u.cross(&v);
    if let Some(p) = pts.iter().find(|p| n.dot(&(*p - p0)).abs() > 1e-6) {
        return Err(FromRigError::Target(format!(
            "planar_lines: point {:?} is {:.3} m off the lines' plane",
            p.as_slice(),
            n.dot(&(p - p0))
        )));
    }
    const MARGIN_M: f64 = 0.05;
    let uv = |p: &Vector3<f64>| [u.dot(&(p - p0)), v.dot(&(p - p0))];
    let coords: Vec<[f64; 2]> = pts.iter().map(uv).collect();
    let lo = |k: usize| coords.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min) - MARGIN_M;
    let hi = |k: usize| {
        coords
            .iter()
            .map(|c| c[k])
            .fold(f64::NEG_INFINITY, f64::max)
            + MARGIN_M
    };
    let (u0, v0) = (lo(0), lo(1));
    let size = [hi(0) - u0, hi(1) - v0];
    let painted = coords
        .chunks(2)
        .map(|ab| PaintedLine {
            a: [ab[0][0] - u0, ab[0][1] - v0],
            b: [ab[1][0] - u0, ab[1][1] - v0],
            width_m: 0.01,
        })
        .collect();
    let origin = Point3::from(p0 + u * u0 + v * v0);
    scene.add_surface(Surface {
        body: Body::Target,
        origin,
        u_axis: Unit::new_normalize(u),
        v_axis: Unit::new_normalize(v),
        size,
        material: Material::textured(Texture::Lines {
            background: 0.85,
            ink: 0.1,
            lines: painted,
        })
        .with_reflectivity(0.6),
    });
    Ok(vec![
        origin,
        origin + u * size[0],
        origin + u * size[0] + v * size[1],
        origin + v * size[1],
    ])
}

/// Relative frequencies (× 1/period) and phases of the two sinusoids per axis of a sweep:
/// translation x, y, z then rotation x, y, z; incommensurate so every direction is excited.
const SWEEP_HARMONICS: [[(f64, f64); 2]; 6] = [
    [(1.0, 0.0), (2.43, 1.0)],
    [(1.33, 0.5), (3.07, 2.0)],
    [(1.17, 1.3), (2.71, 0.3)],
    [(1.51, 0.3), (3.83, 1.1)],
    [(1.09, 2.1), (2.29, 0.4)],
    [(1.23, 0.9), (2.87, 2.7)],
];

/// `T_world_ref(t)` from the motion segments: sweeps as documented, identity elsewhere.
pub fn rig_trajectory(
    motion: &[MotionSegment],
    duration_s: f64,
) -> Result<Trajectory, FromRigError> {
    let mut segs: Vec<&MotionSegment> = motion.iter().collect();
    segs.sort_by(|a, b| a.span_s[0].total_cmp(&b.span_s[0]));
    let mut out = Vec::new();
    let mut t = 0.0;
    let rest = |a: f64, b: f64| Segment {
        start_s: a,
        end_s: b,
        base: Isometry3::identity(),
        motion: Motion::Static,
    };
    for m in segs {
        let [a, b] = *m.span_s;
        let b = b.min(duration_s);
        if a >= duration_s {
            break;
        }
        if a > t {
            out.push(rest(t, a));
            t = a;
        }
        if b <= a {
            continue;
        }
        let motion = match *m.kind {
            MotionKind::Static => Motion::Static,
            MotionKind::Sweep => {
                let f0 = 1.0 / m.period_s();
                let amp = [m.amplitude_m(), m.amplitude_deg().to_radians()];
                let axis = |k: usize| -> Vec<Harmonic> {
                    let a = amp[k / 3];
                    SWEEP_HARMONICS[k]
                        .iter()
                        .zip([0.75, 0.25])
                        .map(|(&(f, phase), share)| Harmonic {
                            amplitude: a * share,
                            frequency_hz: f * f0,
                            phase_rad: phase,
                        })
                        .collect()
                };
                Motion::Oscillation {
                    translation: [axis(0), axis(1), axis(2)],
                    rotation: [axis(3), axis(4), axis(5)],
                    ramp_s: 1.0_f64.min(0.25 * (b - a)),
                }
            }
            MotionKind::Slide => {
                let given = m.axis.as_ref().map(|a| **a);
                let unit = given
                    .map(Vector3::from)
                    .filter(|v| v.iter().all(|c| c.is_finite()))
                    .and_then(|v| v.try_normalize(crate::config::SLIDE_AXIS_MIN_NORM))
                    .ok_or(FromRigError::SlideAxis {
                        span_s: [a, b],
                        axis: given,
                    })?;
                let along = |k: usize| {
                    vec![Harmonic {
                        amplitude: m.amplitude_m() * unit[k],
                        frequency_hz: 1.0 / m.period_s(),
                        phase_rad: 0.0,
                    }]
                };
                Motion::Oscillation {
                    translation: [along(0), along(1), along(2)],
                    rotation: [Vec::new(), Vec::new(), Vec::new()],
                    ramp_s: 1.0_f64.min(0.25 * (b - a)),
                }
            }
        };
        out.push(Segment {
            start_s: a,
            end_s: b,
            base: Isometry3::identity(),
            motion,
        });
        t = b;
    }
    if t < duration_s {
        out.push(rest(t, duration_s));
    }
    Ok(Trajectory::new(out)?)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use nalgebra::{Point3, Rotation3, Vector3};

    use super::*;
    use crate::config::{LoadedRig, Spanned, load_str};
    use crate::geometry::camera::CameraModel;
    use crate::lidar::target_faces::TargetShape as LidarTarget;
    use crate::sim::camera_model::CameraProjection;

    const DEMO: &str = include_str!("../../rigs/demo-stereo-evk4-os1.toml");
    const DAVIS: &str = include_str!("../../rigs/davis346-box.toml");

    fn load(text: &str) -> LoadedRig {
        load_str(Path::new("rigs/rig.toml"), text).expect("a valid rig file")
    }

    /// `Rz(yaw)·Ry(pitch)·Rx(roll)` from elementary rotations.
    fn rpy(rpy_deg: [f64; 3]) -> Rotation3<f64> {
        let r = |axis, deg: f64| Rotation3::from_axis_angle(&axis, deg.to_radians());
        r(Vector3::z_axis(), rpy_deg[2])
            * r(Vector3::y_axis(), rpy_deg[1])
            * r(Vector3::x_axis(), rpy_deg[0])
    }

    fn close(a: &Isometry3<f64>, xyz: [f64; 3], rpy_deg: [f64; 3]) -> bool {
        let dr = a.rotation.to_rotation_matrix().matrix() - rpy(rpy_deg).matrix();
        (a.translation.vector - Vector3::from(xyz)).norm() < 1e-12 && dr.norm() < 1e-12
    }

    #[test]
    fn demo_rig_maps_sensors_intrinsics_and_extrinsics() {
        let rec = recording_from_rig(&load(DEMO).rig).expect("the demo rig simulates");
        assert_eq!(rec.reference, "os1");
        assert_eq!(rec.name, "demo-stereo-evk4-os1");
        assert_eq!((rec.duration_s, rec.seed), (16.5, 7));
        let left = &rec.event_cameras[0];
        assert_eq!(left.name, "evk4_left");
        assert_eq!(left.camera.resolution(), [1280, 720]);
        assert_eq!(left.camera.model.kalibr_name(), "pinhole-radtan");
        // fx fy cx cy k1 k2 p1 p2 k3: k3 is absent in the rig file, so 0.
        let want = [
            1650.0, 1648.0, 641.5, 358.2, -0.08, 0.02, 0.0004, -0.0003, 0.0,
        ];
        assert_eq!(left.camera.model.params().as_slice(), &want);
        assert!(close(
            &left.t_ref_cam,
            [0.052, 0.061, -0.098],
            [-90.4, 0.3, -89.5]
        ));
        let right = &rec.event_cameras[1];
        let want = [1655.0, 1653.0, 638.9, 361.0, -0.07, 0.015, 0.0, 0.0, 0.0];
        assert_eq!(right.camera.model.params().as_slice(), &want);
        assert!(close(
            &right.t_ref_cam,
            [0.049, -0.058, -0.101],
            [-90.2, -0.4, -91.3]
        ));
        // The left camera looks along the lidar's +x: its optical axis in the reference frame.
        let z = left.t_ref_cam.rotation * Vector3::z();
        assert!(z.x > 0.99, "{z:?}");
        assert_eq!(rec.lidars.len(), 1);
        assert_eq!(rec.lidars[0].config.preset.beams(), 64);
        assert_eq!(rec.lidars[0].t_ref_lidar, Isometry3::identity());
        // Seeds differ per sensor and derive from the rig's seed; noise_scale = 1: defaults.
        assert_eq!(left.config.seed, 8);
        assert_eq!(right.config.seed, 9);
        assert_eq!(rec.lidars[0].config.seed, 107);
        assert_eq!(
            left.config.contrast_sigma,
            EventCameraConfig::default().contrast_sigma
        );
        // The truth carries the same numbers, relative to the rig's reference.
        let truth = rec.truth();
        assert_eq!(truth.reference, "os1");
        let t = truth.sensor("evk4_right").expect("present");
        assert_eq!(t.t_ref_sensor, right.t_ref_cam);
        assert_eq!(
            t.camera.as_ref().expect("a camera").intrinsics,
            right
                .camera
                .model
                .params()
                .iter()
                .copied()
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn box_target_is_centred_with_its_12_edges_the_model_lines() {
        let rec = recording_from_rig(&load(DEMO).rig).expect("the demo rig simulates");
        let t = rec.scene.target_motion.pose(0.0);
        assert!(close(&t, [1.4, 0.0, -0.12], [0.0, -20.0, 30.0]));
        // T_ref_target(t) from the truth: at rest at the start and end, moving in the sweep.
        let truth = rec.truth();
        assert_eq!(truth.t_ref_target(0.0), t);
        assert_eq!(truth.t_ref_target(16.0), t);
        assert!((truth.t_ref_target(7.0).translation.vector - t.translation.vector).norm() > 1e-3);
        let target_edges: Vec<_> = rec
            .scene
            .edges()
            .iter()
            .filter(|e| e.body == Body::Target)
            .collect();
        let model = LidarTarget::Box {
            size_m: [0.6, 0.4, 0.3],
        }
        .edges();
        assert_eq!(
            target_edges.len(),
            12,
            "uniform faces: only the outline edges"
        );
        for (a, b) in &model {
            let (a, b) = (Point3::from(*a), Point3::from(*b));
            assert!(
                target_edges
                    .iter()
                    .any(|e| ((e.a - a).norm() < 1e-12 && (e.b - b).norm() < 1e-12)
                        || ((e.a - b).norm() < 1e-12 && (e.b - a).norm() < 1e-12)),
                "model edge {a} – {b} is not a scene edge"
            );
        }
        // Faces look different: six distinct albedos and reflectivities.
        let mut albedo: Vec<f64> = rec
            .scene
            .surfaces()
            .iter()
            .filter(|s| s.body == Body::Target)
            .map(|s| s.material.texture.albedo(0.0, 0.0) * 10.0 + s.material.reflectivity)
            .collect();
        albedo.dedup();
        assert_eq!(albedo.len(), 6);
    }

    #[test]
    fn the_target_is_in_view_of_every_sensor_at_rest() {
        for text in [DEMO, DAVIS] {
            let rec = recording_from_rig(&load(text).rig).expect("simulates");
            let centre = rec.scene.target_motion.pose(0.0) * Point3::origin();
            for c in &rec.event_cameras {
                let p = (rec.rig.pose(0.0) * c.t_ref_cam).inverse() * centre;
                let px = c.camera.project(&p.coords).expect("in front of the camera");
                let [w, h] = c.camera.resolution();
                assert!(
                    px.x > 0.1 * w as f64
                        && px.x < 0.9 * w as f64
                        && px.y > 0.1 * h as f64
                        && px.y < 0.9 * h as f64,
                    "{}: target centre at {px:?}",
                    c.name
                );
            }
        }
        // The lidar's first revolution hits the box's faces.
        let rec = recording_from_rig(&load(DEMO).rig).expect("simulates");
        let target: Vec<u32> = rec
            .scene
            .surfaces()
            .iter()
            .enumerate()
            .filter(|(_, s)| s.body == Body::Target)
            .map(|(i, _)| i as u32)
            .collect();
        let lidar = crate::sim::LidarSim {
            config: rec.lidars[0].config.clone(),
            t_rig_lidar: rec.lidars[0].t_ref_lidar,
        };
        let sweep = lidar.sweep(&rec.scene, &rec.rig, 0);
        let on_box = sweep
            .points
            .iter()
            .filter(|p| target.contains(&p.surface))
            .count();
        assert!(
            on_box > 150,
            "{on_box} of {} points on the box",
            sweep.points.len()
        );
    }

    #[test]
    fn floor_is_below_a_lidar_reference_and_the_target_stands_on_a_column() {
        let rec = recording_from_rig(&load(DEMO).rig).expect("the demo rig simulates");
        let posed = rec.scene.at(0.0);
        // Room 8 × 6 × 3 m centred on the reference, z up: floor 1.5 m below, walls 4 m ahead.
        let down = posed
            .cast(&Point3::origin(), &-Vector3::z(), 0.0, 100.0)
            .expect("a floor");
        assert!((down.distance - 1.5).abs() < 1e-12);
        let ahead = posed
            .cast(&Point3::new(0.0, 2.0, 0.0), &Vector3::x(), 0.0, 100.0)
            .expect("a wall");
        assert!((ahead.distance - 4.0).abs() < 1e-12);
        // Straight down from the box's centre, past its bottom face (tipped 20°: 0.15 m /
        // cos 20° below the centre): the stand's top, 1 mm below the box's lowest corner.
        let t = rec.scene.target_motion.pose(0.0);
        let centre = t * Point3::origin();
        let bottom = 0.15 / 20.0_f64.to_radians().cos();
        let lowest = (0..8)
            .map(|i| {
                let s = |b: usize, v: f64| if i >> b & 1 == 1 { v } else { -v };
                centre.z - (t * Point3::new(s(0, 0.3), s(1, 0.2), s(2, 0.15))).z
            })
            .fold(0.0, f64::max);
        let hit = posed
            .cast(&centre, &-Vector3::z(), bottom + 1e-6, 100.0)
            .expect("the stand");
        assert!(
            (hit.distance - (lowest + 1e-3)).abs() < 1e-9,
            "the stand top is {} m below the box centre, expected {}",
            hit.distance,
            lowest + 1e-3
        );
        assert!(hit.point.z > -1.5 + 0.5);
        // The box is seen from the reference: its −x face at 1.4 − 0.3 m (± the yaw).
        let front = posed.cast(
            &Point3::origin(),
            &Vector3::new(1.4, 0.0, -0.12),
            0.0,
            100.0,
        );
        assert!(front.is_some_and(|h| h.distance < 1.4 && h.distance > 1.0));
    }

    #[test]
    fn camera_reference_has_minus_y_up() {
        let rec = recording_from_rig(&load(DAVIS).rig).expect("the DAVIS rig simulates");
        assert_eq!(rec.reference, "davis");
        assert_eq!(rec.event_cameras[0].camera.resolution(), [346, 260]);
        assert_eq!(rec.event_cameras[0].t_ref_cam, Isometry3::identity());
        let posed = rec.scene.at(0.0);
        // room_size_m = [5, 3, 5] along the camera's x (right), y (down), z (forward).
        let down = posed
            .cast(&Point3::new(-2.0, 0.0, 0.0), &Vector3::y(), 0.0, 100.0)
            .expect("floor");
        assert!((down.distance - 1.5).abs() < 1e-12);
        let floor_normal = rec.scene.lighting.towards_light.into_inner();
        assert!(
            floor_normal.y < -0.5,
            "light from above (−y): {floor_normal:?}"
        );
        let side = posed
            .cast(&Point3::new(0.0, -1.0, 0.0), &Vector3::x(), 0.0, 100.0)
            .expect("wall");
        assert!((side.distance - 2.5).abs() < 1e-12);
        assert!(close(
            &rec.scene.target_motion.pose(0.0),
            [0.0, 0.1, 1.2],
            [25.0, 35.0, 0.0]
        ));
    }

    #[test]
    fn sweep_excites_every_axis_within_its_amplitudes_and_rests_elsewhere() {
        let rec = recording_from_rig(&load(DEMO).rig).expect("the demo rig simulates");
        assert_eq!(rec.rig.pose(0.0), Isometry3::identity());
        for t in [15.0, 16.0, 19.9, 20.0] {
            assert_eq!(rec.rig.pose(t), Isometry3::identity(), "t = {t}");
        }
        assert!(rec.rig.is_static_over(15.0, 20.0) && !rec.rig.is_static_over(5.0, 6.0));
        let (mut tmax, mut rmax) = ([0.0_f64; 3], [0.0_f64; 3]);
        for k in 0..1500 {
            let p = rec.rig.pose(k as f64 * 0.01);
            let r = p.rotation.scaled_axis();
            for a in 0..3 {
                tmax[a] = tmax[a].max(p.translation.vector[a].abs());
                rmax[a] = rmax[a].max(r[a].abs());
            }
        }
        // amplitude_m = 0.3, amplitude_deg = 15: each axis reaches half its peak, none beyond.
        for a in 0..3 {
            assert!(tmax[a] > 0.15 && tmax[a] <= 0.3 + 1e-12, "{tmax:?}");
            assert!(
                rmax[a] > 7.5_f64.to_radians() && rmax[a] <= 15.0_f64.to_radians() * 1.05,
                "{rmax:?}"
            );
        }
    }

    #[test]
    fn noise_scale_zero_gives_noise_free_sensors() {
        let mut rig = load(DEMO).rig;
        if let Some(s) = rig.simulation.as_mut() {
            s.noise_scale = Some(Spanned::new(0..0, 0.0));
        }
        let rec = recording_from_rig(&rig).expect("simulates");
        let c = &rec.event_cameras[0].config;
        assert_eq!(
            (
                c.contrast_sigma,
                c.jitter_sigma_s,
                c.background_rate_hz,
                c.hot_pixel_fraction
            ),
            (0.0, 0.0, 0.0, 0.0)
        );
        let l = &rec.lidars[0].config;
        assert_eq!((l.range_noise_sigma_m, l.dropout_probability), (0.0, 0.0));
    }

    #[test]
    fn checkerboard_and_planar_line_targets_are_boards() {
        let board = DEMO.replace(
            "kind = \"box\"                       # its 12 edges are lines, its faces are planes\nsize_m = [0.60, 0.40, 0.30]",
            "kind = \"checkerboard\"\ninner_corners = [7, 5]\nsquare_m = 0.05",
        );
        assert_ne!(board, DEMO);
        let rec = recording_from_rig(&load(&board).rig).expect("simulates");
        let s: Vec<_> = rec
            .scene
            .surfaces()
            .iter()
            .filter(|s| s.body == Body::Target)
            .collect();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].size, [0.4, 0.30000000000000004]);
        // 8 × 6 squares: 7 + 5 interior grid lines split per square plus the outline.
        let edges = rec
            .scene
            .edges()
            .iter()
            .filter(|e| e.body == Body::Target)
            .count();
        assert_eq!(edges, 4 + 7 * 6 + 5 * 8);
        let lines = DEMO.replace(
            "kind = \"box\"                       # its 12 edges are lines, its faces are planes\nsize_m = [0.60, 0.40, 0.30]",
            "kind = \"planar_lines\"\nlines = [[[0, 0, 0], [0.4, 0, 0]], [[0, 0.1, 0], [0.4, 0.3, 0]], [[0.1, 0, 0], [0.1, 0.3, 0]], [[0.3, 0, 0], [0.2, 0.3, 0]]]",
        );
        let lines = lines.replace(
            r#"use = ["lines", "planes", "edges"]"#,
            r#"use = ["lines"]"#,
        );
        let rec = recording_from_rig(&load(&lines).rig).expect("simulates");
        let s: Vec<_> = rec
            .scene
            .surfaces()
            .iter()
            .filter(|s| s.body == Body::Target)
            .collect();
        assert_eq!(s.len(), 1);
        // The board spans the lines with a 5 cm margin; a line's centre is ink.
        assert!((s[0].size[0] - 0.5).abs() < 1e-12 && (s[0].size[1] - 0.4).abs() < 1e-12);
        let t = rec.scene.target_motion.pose(0.0);
        let p = t * Point3::new(0.1, 0.15, 0.0);
        let cam = t * Point3::new(0.1, 0.15, -1.0);
        let hit = rec
            .scene
            .at(0.0)
            .cast(&cam, &(p - cam), 0.0, 10.0)
            .expect("the board");
        assert_eq!(hit.albedo, 0.1);
    }

    #[test]
    fn rigs_that_cannot_be_simulated_name_the_sensor() {
        let rig = load(DEMO).rig;
        let mut r = rig.clone();
        r.simulation = None;
        assert_eq!(
            recording_from_rig(&r).unwrap_err(),
            FromRigError::MissingSimulation
        );

        let mut r = rig.clone();
        let src = r.lidar[0].source.clone().into_inner();
        r.lidar[0].source = Spanned::new(
            0..0,
            crate::config::DataSource {
                simulate: None,
                pcd_dir: Some(Spanned::new(0..0, "scans".into())),
                ..src
            },
        );
        let e = recording_from_rig(&r).unwrap_err();
        assert!(
            matches!(&e, FromRigError::NotSimulated { sensor, .. } if sensor == "os1"),
            "{e}"
        );
        assert!(e.to_string().contains("lidar `os1`"));

        let with_preset = |r: &mut RigFile, cam: bool, p: SensorPreset| {
            let src = if cam {
                &mut r.event_camera[1].source
            } else {
                &mut r.lidar[0].source
            };
            let mut s = src.clone().into_inner();
            let mut sim = s.simulate.take().expect("simulated").into_inner();
            sim.preset = Spanned::new(0..0, p);
            s.simulate = Some(Spanned::new(0..0, sim));
            *src = Spanned::new(0..0, s);
        };
        let mut r = rig.clone();
        with_preset(&mut r, false, SensorPreset::Evk4);
        let e = recording_from_rig(&r).unwrap_err();
        assert!(
            matches!(&e, FromRigError::WrongPreset { sensor, preset: "evk4", .. } if sensor == "os1"),
            "{e}"
        );
        let mut r = rig.clone();
        with_preset(&mut r, true, SensorPreset::Vlp16);
        let e = recording_from_rig(&r).unwrap_err();
        assert!(
            matches!(&e, FromRigError::WrongPreset { sensor, .. } if sensor == "evk4_right"),
            "{e}"
        );
        let mut r = rig.clone();
        with_preset(&mut r, true, SensorPreset::Davis346);
        let e = recording_from_rig(&r).unwrap_err();
        assert!(
            matches!(&e, FromRigError::ResolutionMismatch { sensor, expected: [346, 260], .. } if sensor == "evk4_right"),
            "{e}"
        );
        assert!(e.to_string().contains("1280x720"), "{e}");

        let mut r = rig.clone();
        r.reference = Some(Spanned::new(0..0, "nope".into()));
        assert_eq!(
            recording_from_rig(&r).unwrap_err(),
            FromRigError::UnknownReference("nope".into())
        );
    }
}
