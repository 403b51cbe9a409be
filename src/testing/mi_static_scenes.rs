//! Simulated static captures for L2E's mutual-information protocol: a lidar and an event camera
//! on one rig stand still at `n` places in the demo room; the lidar's laser spots make the
//! event camera fire (see [`crate::sim::event_camera`]), and the accumulated event count of each
//! capture is the camera's intensity map. Each capture becomes one [`MiScene`] with the lidar's
//! points and intensities of one revolution.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::geometry::SE3;
use crate::geometry::camera::Camera;
use crate::graph::factors::mutual_information::{MiScene, normalise_intensities};
use crate::rng::SplitMix64;
use crate::sim::{
    EventCameraConfig, EventCameraSim, EventSensorPreset, LidarConfig, LidarPreset, LidarSim,
    Scene, Trajectory,
};

/// Settings of [`static_captures`].
#[derive(Clone, Debug)]
pub struct StaticCaptureOptions {
    /// Number of static scenes. Default 30 (L2E).
    pub scenes: usize,
    /// Lidar revolutions per capture (the event counts add up over them). Default 3.
    pub sweeps: usize,
    /// The lidar model. Default Ouster OS1-64 (1024 columns).
    pub lidar: LidarPreset,
    /// The event sensor. Default DAVIS346.
    pub sensor: EventSensorPreset,
    /// Random seed of the rig placements, the lidar noise and the event noise.
    pub seed: u64,
}

impl Default for StaticCaptureOptions {
    fn default() -> Self {
        StaticCaptureOptions {
            scenes: 30,
            sweeps: 3,
            lidar: LidarPreset::ouster_os1_64(),
            sensor: EventSensorPreset::davis346(),
            seed: 1,
        }
    }
}

/// The captures with their ground truth.
#[derive(Clone, Debug)]
pub struct StaticCaptures {
    /// The event camera's model (the simulator's own intrinsics).
    pub camera: Camera,
    /// The true `T_cam_lidar`.
    pub t_cam_lidar: SE3,
    /// One scene per capture: lidar points of the first revolution (all of them, in the
    /// lidar frame), their normalised intensities, and the event-count map.
    pub scenes: Vec<MiScene>,
    /// Laser-spot events per capture.
    pub laser_events: Vec<u64>,
}

/// The rig's true `T_cam_lidar`: lidar x → camera z, y → −x, z → −y, the lidar 10 cm above
/// and 6 cm beside the camera (as in [`crate::sim::Recording::demo`]), slightly rotated so
/// that no axis is exactly aligned.
pub fn true_t_cam_lidar() -> SE3 {
    // Columns: the lidar axes in the camera frame.
    let r = nalgebra::Matrix3::from_columns(&[Vector3::z(), -Vector3::x(), -Vector3::y()]);
    let axes = SE3::from_parts(
        crate::geometry::SO3::from_matrix(&r)
            .expect("a signed permutation with determinant +1 is a rotation"),
        Vector3::new(0.06, -0.1, 0.0),
    );
    axes.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [0.7, -0.4, 1.1]))
}

fn isometry(t: &SE3) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*t.translation()),
        *t.rotation().quaternion(),
    )
}

/// Simulates the captures (deterministic in `options.seed`).
pub fn static_captures(options: &StaticCaptureOptions) -> Result<StaticCaptures, String> {
    let scene = Scene::demo_room();
    let sensor = &options.sensor;
    let [w, h] = sensor.resolution;
    let f = sensor.focal_px;
    let params = [
        f,
        f * 1.001,
        (w as f64 - 1.0) / 2.0 + 1.5,
        (h as f64 - 1.0) / 2.0 - 1.0,
        -0.08,
        0.02,
        2e-4,
        -1e-4,
        0.0,
    ];
    let rig_camera = crate::sim::RigCamera::from_kalibr("pinhole-radtan", &params, [w, h])
        .map_err(|e| e.to_string())?;
    let truth = true_t_cam_lidar();
    let duration_s = options.sweeps as f64 / options.lidar.rate_hz;
    let mut rng = SplitMix64(options.seed ^ 0x5ca1_ab1e);
    let mut scenes = Vec::with_capacity(options.scenes);
    let mut laser_events = Vec::with_capacity(options.scenes);
    for k in 0..options.scenes {
        // A place and heading in the 8 × 6 m room, looking roughly level.
        let yaw = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        let pitch = rng.uniform(-0.25, 0.15);
        let position = Vector3::new(
            rng.uniform(-2.8, 2.8),
            rng.uniform(-2.0, 2.0),
            rng.uniform(0.8, 1.7),
        );
        let forward = Vector3::new(
            yaw.cos() * pitch.cos(),
            yaw.sin() * pitch.cos(),
            pitch.sin(),
        );
        let right = forward.cross(&Vector3::z()).normalize();
        let down = forward.cross(&right);
        let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
            right, down, forward,
        ]));
        let rig = Trajectory::fixed(Isometry3::from_parts(
            Translation3::from(position),
            UnitQuaternion::from_rotation_matrix(&rot),
        ));
        let camera_sim = EventCameraSim {
            camera: &rig_camera,
            t_rig_cam: Isometry3::identity(),
            config: EventCameraConfig {
                seed: options.seed.wrapping_add(k as u64),
                ..EventCameraConfig::default()
            },
            index: k as u64,
        };
        let lidar = LidarSim {
            config: LidarConfig {
                seed: options.seed.wrapping_add(1000 + k as u64),
                ..LidarConfig::new(options.lidar.clone())
            },
            // The rig frame is the camera frame.
            t_rig_lidar: isometry(&truth),
        };
        let mut spots = Vec::new();
        let mut first = None;
        for i in 0..options.sweeps as u64 {
            let sweep = lidar.sweep(&scene, &rig, i);
            spots.extend(camera_sim.spots_in_view(&rig, &sweep.points));
            if first.is_none() {
                first = Some(sweep);
            }
        }
        let Some(first) = first else {
            return Err("at least one sweep per capture is needed".into());
        };
        let mut counts = vec![0u32; w as usize * h as usize];
        let stats = camera_sim.simulate(&scene, &rig, duration_s, &spots, &mut |chunk| {
            for (&x, &y) in chunk.x.iter().zip(&chunk.y) {
                if (x as u32) < w && (y as u32) < h {
                    counts[y as usize * w as usize + x as usize] += 1;
                }
            }
        });
        laser_events.push(stats.laser_events);
        scenes.push(MiScene {
            points: first
                .points
                .iter()
                .map(|p| p.position.coords.cast::<f64>())
                .collect(),
            intensities: normalise_intensities(
                &first
                    .points
                    .iter()
                    .map(|p| p.intensity as f64)
                    .collect::<Vec<_>>(),
            ),
            map: crate::pipeline::mi_views::count_map(&counts, w as usize, h as usize),
        });
    }
    Ok(StaticCaptures {
        camera: rig_camera.model,
        t_cam_lidar: truth,
        scenes,
        laser_events,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::factors::mutual_information::MutualInformation;

    /// The simulated event-count maps line up with the lidar at the true extrinsic: MI over
    /// two captures peaks there against ±1° about every axis and ±2 cm along every axis (a
    /// projection-convention or frame error in the simulator or the objective breaks this).
    #[test]
    fn mi_of_simulated_static_captures_peaks_at_the_truth() {
        let captures = static_captures(&StaticCaptureOptions {
            scenes: 2,
            sweeps: 2,
            lidar: LidarPreset::ouster_os1(32, 512),
            ..StaticCaptureOptions::default()
        })
        .unwrap();
        assert!(captures.laser_events.iter().all(|&n| n > 1000));
        let truth = captures.t_cam_lidar;
        let objective = MutualInformation::new(captures.camera, captures.scenes)
            .unwrap()
            .restricted_to_view(&truth, -0.15);
        let at_truth = objective.evaluate(&truth, false).unwrap().mi;
        for axis in 0..6 {
            let step = if axis < 3 { 0.02 } else { 1f64.to_radians() };
            for sign in [-1.0, 1.0] {
                let mut xi = nalgebra::Vector6::zeros();
                xi[axis] = sign * step;
                let moved = SE3::exp(&xi).compose(&truth);
                let mi = objective.evaluate(&moved, false).unwrap().mi;
                assert!(
                    mi < 0.9 * at_truth,
                    "axis {axis} {sign}: {mi} vs {at_truth} at the truth"
                );
            }
        }
    }
}
