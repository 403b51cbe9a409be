//! The simulator: synthetic rigs with known truth, written through the `sources` writers so that
//! simulated recordings take exactly the path real ones do.
//!
//! Pieces, one per file: [`texture`] and [`material`] (piecewise-constant albedo, lidar
//! reflectivity), [`scene`] (textured rectangles, their edges, lighting, a moving target),
//! [`raycast`] (exact ray–rectangle hits), [`trajectory`] (smooth rig and target motion),
//! [`lidar`] with [`lidar_presets`] (spinning multi-beam lidars), [`camera_model`] (the
//! projection interface the cameras render through), [`event_camera`] with [`event_noise`]
//! (edge-based event rendering, sensor non-idealities), [`frame_camera`] (ray-cast grey
//! images with blur and read noise), [`seeding`] (deterministic random
//! streams), [`truth`] (the parameters a recording was made with) and [`from_rig`] (a rig
//! file's `[simulation]`, simulated sensors and target as a [`Recording`]), [`cache`] (the
//! on-the-fly cache behind `source = { simulate = … }`) and [`mcap_recording`] (a recording
//! as one MCAP bag).
//!
//! Time inside the simulator is `f64` seconds from the recording start; outputs carry `i64`
//! nanoseconds.

pub mod cache;
pub mod camera_model;
pub mod event_camera;
pub mod event_noise;
pub mod frame_camera;
pub mod from_rig;
pub mod lidar;
pub mod lidar_presets;
pub mod material;
pub mod mcap_recording;
pub mod pose_serde;
pub mod raycast;
pub mod recording;
pub mod scene;
pub mod seeding;
pub mod texture;
pub mod trajectory;
pub mod truth;

pub use camera_model::{CameraProjection, Pinhole, RigCamera};
pub use event_camera::{
    EventCameraConfig, EventCameraSim, EventSensorPreset, EventStats, LaserSpot,
};
pub use frame_camera::{FrameCameraConfig, FrameCameraSim, GrayImage};
pub use from_rig::{FromRigError, recording_from_rig};
pub use lidar::{LidarConfig, LidarPoint, LidarSim, LidarSweep};
pub use lidar_presets::LidarPreset;
pub use material::Material;
pub use raycast::Hit;
pub use recording::{
    FRAME_RATE_HZ, Recording, RecordingError, RecordingSummary, SimEventCamera, SimFrameCamera,
    SimLidar,
};
pub use scene::{Body, Lighting, PosedScene, Scene, SceneEdge, Surface};
pub use texture::{PaintedLine, Texture};
pub use trajectory::{Harmonic, Motion, Segment, Trajectory, TrajectoryError};
pub use truth::{CameraTruth, SensorKind, SensorTruth, Truth, TruthError};
