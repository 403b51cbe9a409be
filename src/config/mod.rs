//! The rig file: serde model of `rig.toml` (version 1), validation with source spans, and its
//! JSON Schema. This module reads the rig file and nothing else (plus, for `rigcal check`,
//! file-system metadata of the data it names: [`check_data_files`]).
//!
//! Two stages, as ripgrep does with its arguments: [`RigFile`] mirrors the file key for key
//! (every value a check may point at is a [`Spanned`]); the validated, derived form that the
//! solver needs is built by `plan`. [`load`] parses and validates and returns every problem
//! found as [`Diagnostic`]s that render rustc-style with file, line, column and a caret.
//!
//! ```no_run
//! let loaded = rigcal::config::load("rigs/demo-stereo-evk4-os1.toml")?;
//! for cam in &loaded.rig.event_camera {
//!     println!("{} {:?}", cam.name.as_str(), *cam.resolution);
//! }
//! # Ok::<(), rigcal::config::LoadError>(())
//! ```

mod camera;
mod camera_model;
mod capture;
mod data_files;
mod diagnostic;
mod guess;
mod lidar;
mod line_detection;
mod load;
mod output;
mod pair;
mod parse;
mod rig;
mod schema;
mod simulation;
mod solve;
mod source;
mod span;
mod suggest;
mod summary;
mod target;
mod unknown_keys;
mod validate;

pub use camera::{CameraConfig, CameraKind, EventCamera, FrameCamera};
pub use camera_model::CameraModel;
pub use capture::{Capture, CaptureUse};
pub use data_files::{ResolvedData, check_data_files};
pub use diagnostic::{Diagnostic, DiagnosticJson, Diagnostics, Related};
pub use guess::{CameraGuess, ExtrinsicGuess};
pub use lidar::Lidar;
pub use line_detection::{DEFAULT_SEGMENTATION_MAX_EVENTS, EventLineDetection, ImageLineDetection};
pub use load::{LoadError, LoadedRig, MAX_RIG_FILE_BYTES, load, load_str};
pub use output::{ExportFormat, OutputOptions};
pub use pair::{LidarCameraPair, StereoPair};
pub use parse::{MAX_DIAGNOSTICS, TOP_LEVEL_KEYS};
pub use rig::{RIG_FILE_VERSION, RigFile, SensorKind, SensorRef};
pub use schema::{rig_schema, rig_schema_json};
pub use simulation::{
    DEFAULT_FRAME_RATE_HZ, FRAME_BINNING, MotionKind, MotionSegment, SLIDE_AXIS_MIN_NORM, Scene,
    SensorPreset, SimulatedSensor, Simulation, TrueIntrinsics,
};
pub use solve::{LossKind, RobustLoss, SolveOptions};
pub use source::{DataSource, SourceKind, SourceKindName};
pub use span::{LineCol, SourceMap, Spanned};
pub use suggest::nearest;
pub use summary::{CaptureSummary, RigSummary, SensorSummary};
pub use target::{ONE_DIRECTION_DEG, Target, TargetKind, TargetShape};
