//! Outputs (`[output]`): where the calibrated rig file goes, which exports to write and
//! whether to write an HTML report.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// An export format written beside the calibrated rig file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ExportFormat {
    /// Kalibr camchain YAML.
    Kalibr,
    /// OpenCV calibration YAML per camera.
    Opencv,
    /// ROS `camera_info` YAML per camera.
    RosCameraInfo,
    /// ROS 2 static transform launch snippet.
    Ros2StaticTf,
}

impl ExportFormat {
    /// The name in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            ExportFormat::Kalibr => "kalibr",
            ExportFormat::Opencv => "opencv",
            ExportFormat::RosCameraInfo => "ros_camera_info",
            ExportFormat::Ros2StaticTf => "ros2_static_tf",
        }
    }
}

/// `[output]`. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputOptions {
    /// Path of the calibrated rig file, relative to the rig file.
    /// Default `<rig file stem>.calib.toml` beside the rig file.
    pub calib: Option<Spanned<String>>,
    /// Exports to write: any of `kalibr`, `opencv`, `ros_camera_info`, `ros2_static_tf`.
    /// Default: none.
    #[serde(default)]
    pub exports: Vec<Spanned<ExportFormat>>,
    /// Path of the HTML report `rigcal solve` writes (residual histograms, image coverage,
    /// uncertainty bars, reprojection overlays), relative to the rig file. Default: none
    /// (`rigcal solve --report FILE` writes one too).
    pub report: Option<Spanned<String>>,
}
