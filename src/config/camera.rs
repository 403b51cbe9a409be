//! Cameras of the rig: `[[event_camera]]` and `[[frame_camera]]`. Both share the intrinsic part
//! (resolution, model, guess, fixed parameters, source), exposed through [`CameraConfig`] so
//! checks and later stages treat them alike.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::camera_model::CameraModel;
use super::guess::CameraGuess;
use super::line_detection::{EventLineDetection, ImageLineDetection};
use super::source::DataSource;
use super::span::Spanned;

/// An event camera (`[[event_camera]]`), e.g. a Prophesee EVK4 or a DAVIS346.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EventCamera {
    /// Unique sensor name, used by `reference`, pairs and outputs (`T_<reference>_<name>`).
    pub name: Spanned<String>,
    /// Sensor size `[width, height]` in pixels.
    pub resolution: Spanned<[u32; 2]>,
    /// Projection and distortion model.
    pub model: Spanned<CameraModel>,
    /// Optional initial guess of intrinsics and extrinsic.
    pub guess: Option<Spanned<CameraGuess>>,
    /// Intrinsic parameters held at their guess, e.g. `["cx", "cy", "k3"]`; names must belong
    /// to the model. Default: none.
    #[serde(default)]
    pub fixed: Vec<Spanned<String>>,
    /// Where the events come from: `mcap`/`rosbag2` (+ `topic`), `raw`, `dat`, `aedat4`,
    /// `text` or `simulate`.
    pub source: Spanned<DataSource>,
    /// Line-detection options; all optional.
    #[serde(default)]
    pub line_detection: EventLineDetection,
}

/// A frame (RGB or grey) camera (`[[frame_camera]]`); lines are detected on its images.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FrameCamera {
    /// Unique sensor name.
    pub name: Spanned<String>,
    /// Image size `[width, height]` in pixels.
    pub resolution: Spanned<[u32; 2]>,
    /// Projection and distortion model.
    pub model: Spanned<CameraModel>,
    /// Optional initial guess of intrinsics and extrinsic.
    pub guess: Option<Spanned<CameraGuess>>,
    /// Intrinsic parameters held at their guess; names must belong to the model.
    #[serde(default)]
    pub fixed: Vec<Spanned<String>>,
    /// Where the images come from: `images` (folder or glob; stamps from the file names),
    /// `mcap`/`rosbag2` + `topic` (`sensor_msgs/msg/Image`), or `simulate`.
    pub source: Spanned<DataSource>,
    /// Line-detection options; all optional.
    #[serde(default)]
    pub line_detection: ImageLineDetection,
}

/// Whether a camera sees events or frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraKind {
    /// `[[event_camera]]`
    Event,
    /// `[[frame_camera]]`
    Frame,
}

/// The intrinsic part shared by event and frame cameras.
pub trait CameraConfig {
    /// Event or frame camera.
    fn kind(&self) -> CameraKind;
    /// Sensor name.
    fn name(&self) -> &Spanned<String>;
    /// `[width, height]`, pixels.
    fn resolution(&self) -> &Spanned<[u32; 2]>;
    /// Camera model.
    fn model(&self) -> &Spanned<CameraModel>;
    /// Initial guess, if any.
    fn guess(&self) -> Option<&Spanned<CameraGuess>>;
    /// Parameters held fixed.
    fn fixed(&self) -> &[Spanned<String>];
    /// Data source.
    fn source(&self) -> &Spanned<DataSource>;
}

macro_rules! impl_camera_config {
    ($t:ty, $kind:expr) => {
        impl CameraConfig for $t {
            fn kind(&self) -> CameraKind {
                $kind
            }
            fn name(&self) -> &Spanned<String> {
                &self.name
            }
            fn resolution(&self) -> &Spanned<[u32; 2]> {
                &self.resolution
            }
            fn model(&self) -> &Spanned<CameraModel> {
                &self.model
            }
            fn guess(&self) -> Option<&Spanned<CameraGuess>> {
                self.guess.as_ref()
            }
            fn fixed(&self) -> &[Spanned<String>] {
                &self.fixed
            }
            fn source(&self) -> &Spanned<DataSource> {
                &self.source
            }
        }
    };
}

impl_camera_config!(EventCamera, CameraKind::Event);
impl_camera_config!(FrameCamera, CameraKind::Frame);
