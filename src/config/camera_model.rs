//! Camera model names (Kalibr's) and the parameters each model has, in the order the
//! `geometry` camera models store them (OpenCV order for distortion).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A camera projection and distortion model, named as in Kalibr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, JsonSchema)]
pub enum CameraModel {
    /// Pinhole with Brown–Conrady radial-tangential distortion: `fx fy cx cy k1 k2 p1 p2 k3`.
    #[serde(rename = "pinhole-radtan")]
    PinholeRadtan,
    /// Pinhole with Kannala–Brandt equidistant distortion: `fx fy cx cy k1 k2 k3 k4`.
    #[serde(rename = "pinhole-equi")]
    PinholeEqui,
    /// Pinhole without distortion: `fx fy cx cy`.
    #[serde(rename = "pinhole-none")]
    PinholeNone,
}

impl CameraModel {
    /// The model's name in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            CameraModel::PinholeRadtan => "pinhole-radtan",
            CameraModel::PinholeEqui => "pinhole-equi",
            CameraModel::PinholeNone => "pinhole-none",
        }
    }

    /// Every intrinsic parameter of the model, projection first, then distortion.
    pub fn parameters(self) -> &'static [&'static str] {
        match self {
            CameraModel::PinholeRadtan => &["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"],
            CameraModel::PinholeEqui => &["fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"],
            CameraModel::PinholeNone => &["fx", "fy", "cx", "cy"],
        }
    }

    /// Whether the model has parameter `name`.
    pub fn has_parameter(self, name: &str) -> bool {
        self.parameters().contains(&name)
    }
}

/// Models that have parameter `name`, for help messages.
pub fn models_with(name: &str) -> Vec<&'static str> {
    [
        CameraModel::PinholeRadtan,
        CameraModel::PinholeEqui,
        CameraModel::PinholeNone,
    ]
    .into_iter()
    .filter(|m| m.has_parameter(name))
    .map(CameraModel::key)
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_lists_match_the_models() {
        assert_eq!(CameraModel::PinholeRadtan.parameters().len(), 9);
        assert_eq!(CameraModel::PinholeEqui.parameters().len(), 8);
        assert!(!CameraModel::PinholeEqui.has_parameter("p1"));
        assert!(CameraModel::PinholeEqui.has_parameter("k4"));
        assert!(!CameraModel::PinholeRadtan.has_parameter("k4"));
        assert_eq!(models_with("p1"), vec!["pinhole-radtan"]);
    }
}
