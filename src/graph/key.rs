//! Typed variable keys: a pose key cannot be mistaken for a calibration key, and every key
//! prints as a path a user can read (`evk4_left/intrinsics`, `view/12/target_pose`).

use std::fmt;
use std::sync::Arc;

/// Identifies one variable of a factor graph.
///
/// Keys order deterministically (derive `Ord`), which fixes the column order of the normal
/// equations and so makes solves bit-reproducible.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Key {
    /// Intrinsics and distortion of the named camera: `[fx, fy, cx, cy, distortion…]`.
    Intrinsics(Arc<str>),
    /// Pose of the named sensor in the rig: `T_reference_sensor`.
    Extrinsic(Arc<str>),
    /// Pose of the target at a view (one instant): `T_rig_target(view)`.
    TargetPose(u32),
    /// A line landmark (when the model line is itself estimated).
    Line(u32),
    /// Any other named parameter (tests, regression problems).
    Param(Arc<str>),
}

impl Key {
    /// `Key::Intrinsics` for a camera name.
    pub fn intrinsics(camera: &str) -> Self {
        Key::Intrinsics(Arc::from(camera))
    }

    /// `Key::Extrinsic` for a sensor name.
    pub fn extrinsic(sensor: &str) -> Self {
        Key::Extrinsic(Arc::from(sensor))
    }

    /// `Key::Param` for a parameter name.
    pub fn param(name: &str) -> Self {
        Key::Param(Arc::from(name))
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Key::Intrinsics(cam) => write!(f, "{cam}/intrinsics"),
            Key::Extrinsic(sensor) => write!(f, "{sensor}/extrinsic"),
            Key::TargetPose(view) => write!(f, "view/{view}/target_pose"),
            Key::Line(id) => write!(f, "line/{id}"),
            Key::Param(name) => write!(f, "param/{name}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_print_as_readable_paths() {
        assert_eq!(
            Key::intrinsics("evk4_left").to_string(),
            "evk4_left/intrinsics"
        );
        assert_eq!(
            Key::extrinsic("lidar_top").to_string(),
            "lidar_top/extrinsic"
        );
        assert_eq!(Key::TargetPose(12).to_string(), "view/12/target_pose");
        assert_eq!(Key::Line(3).to_string(), "line/3");
        assert_eq!(Key::param("b1").to_string(), "param/b1");
    }

    #[test]
    fn keys_order_by_kind_then_name() {
        let mut keys = vec![
            Key::TargetPose(2),
            Key::intrinsics("b"),
            Key::TargetPose(1),
            Key::intrinsics("a"),
        ];
        keys.sort();
        assert_eq!(
            keys,
            vec![
                Key::intrinsics("a"),
                Key::intrinsics("b"),
                Key::TargetPose(1),
                Key::TargetPose(2)
            ]
        );
    }
}
