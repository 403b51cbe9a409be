//! Times the simulation of the demo-sized recording: 10 s, a stereo pair of EVK4-sized event
//! cameras (1280 × 720, 12 cm baseline) and an Ouster OS1-64 (1024 columns, 10 Hz) on a rig
//! sweeping in front of a box target in the furnished demo room (1 s static, 8 s sweep, 1 s
//! static), with default sensor noise and laser-spot events.
//!
//! Run: `cargo run --release --example simulate_demo` (optionally `-- SECONDS`).
//! It prints the time per stage and the event and point counts. Events are counted, not
//! stored (a 10 s stereo recording holds tens of millions of events).

use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rigcal::sim::{
    EventCameraConfig, EventCameraSim, EventSensorPreset, LaserSpot, LidarConfig, LidarPreset,
    LidarSim, Pinhole, Scene, Trajectory,
};

fn main() {
    let duration: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let scene = Scene::demo_room();
    // Rig frame = left camera frame (x right, y down, z forward), looking along world +x.
    let r = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    let base = Isometry3::from_parts(
        Translation3::new(-0.8, 0.0, 1.05),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    );
    let stat = 0.1 * duration;
    let rig = Trajectory::calibration_sweep(base, stat, duration - 2.0 * stat, 0.4, 0.5);

    let preset = EventSensorPreset::evk4();
    let cam = Pinhole::centred(preset.focal_px, preset.resolution);
    let cams: Vec<EventCameraSim> = (0..2)
        .map(|i| EventCameraSim {
            camera: &cam,
            t_rig_cam: Isometry3::translation(0.12 * i as f64, 0.0, 0.0),
            config: EventCameraConfig {
                seed: 42,
                ..EventCameraConfig::default()
            },
            index: i,
        })
        .collect();
    // Lidar 10 cm above the left camera: lidar x → rig z, y → −x, z → −y.
    let r_rig_lidar = Matrix3::from_columns(&[Vector3::z(), -Vector3::x(), -Vector3::y()]);
    let lidar = LidarSim {
        config: LidarConfig {
            seed: 42,
            ..LidarConfig::new(LidarPreset::ouster_os1_64())
        },
        t_rig_lidar: Isometry3::from_parts(
            Translation3::new(0.06, -0.1, 0.0),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_rig_lidar)),
        ),
    };

    println!(
        "demo: {duration} s, 2 x {}x{} event cameras, {} at {} Hz, {} rayon threads",
        preset.resolution[0],
        preset.resolution[1],
        lidar.config.preset.name,
        lidar.config.preset.rate_hz,
        rayon::current_num_threads()
    );
    let t_all = Instant::now();

    // Lidar, in batches of sweeps so the clouds are never all in memory.
    let t_lidar = Instant::now();
    let n_sweeps = (duration * lidar.config.preset.rate_hz).floor() as u64;
    let mut points = 0usize;
    let mut spots: Vec<Vec<LaserSpot>> = vec![Vec::new(); cams.len()];
    for b0 in (0..n_sweeps).step_by(10) {
        use rayon::prelude::*;
        let sweeps: Vec<_> = (b0..(b0 + 10).min(n_sweeps))
            .into_par_iter()
            .map(|i| lidar.sweep(&scene, &rig, i))
            .collect();
        for s in &sweeps {
            points += s.points.len();
            for (c, sp) in cams.iter().zip(spots.iter_mut()) {
                sp.extend(c.spots_in_view(&rig, &s.points));
            }
        }
    }
    let lidar_s = t_lidar.elapsed().as_secs_f64();
    println!(
        "lidar: {n_sweeps} sweeps, {points} points, {} / {} spots in view, {lidar_s:.2} s",
        spots[0].len(),
        spots[1].len()
    );

    // Event cameras, both at once.
    let t_ev = Instant::now();
    let (a, b) = rayon::join(
        || {
            let mut n = 0usize;
            let st = cams[0].simulate(&scene, &rig, duration, &spots[0], &mut |c| n += c.len());
            (n, st)
        },
        || {
            let mut n = 0usize;
            let st = cams[1].simulate(&scene, &rig, duration, &spots[1], &mut |c| n += c.len());
            (n, st)
        },
    );
    let ev_s = t_ev.elapsed().as_secs_f64();
    for (name, (n, st)) in [("left", a), ("right", b)] {
        println!(
            "{name}: {n} events (edges {}, laser {}, background {}, hot {}, refractory-suppressed {}), {} crossings, {} macro steps",
            st.edge_events,
            st.laser_events,
            st.background_events,
            st.hot_pixel_events,
            st.refractory_suppressed,
            st.crossings,
            st.macro_steps
        );
    }
    println!("event cameras: {ev_s:.2} s");
    println!("total: {:.2} s", t_all.elapsed().as_secs_f64());
}
