//! Sensor pairs whose relative pose is estimated from views seen at the same time:
//! `[[stereo]]` camera pairs and `[[lidar_camera]]` pairs.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// A stereo camera pair (`[[stereo]]`): two distinct cameras, event or frame.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StereoPair {
    /// Name of the left camera.
    pub left: Spanned<String>,
    /// Name of the right camera.
    pub right: Spanned<String>,
}

/// A lidar–camera pair (`[[lidar_camera]]`). When the rig file has no `[[lidar_camera]]`
/// at all, every lidar is paired with every camera.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LidarCameraPair {
    /// Name of the lidar.
    pub lidar: Spanned<String>,
    /// Name of the camera (event or frame).
    pub camera: Spanned<String>,
}
