//! Initial guesses a user may give: intrinsics by parameter name and an extrinsic relative to
//! the reference sensor. Everything is optional; `init` estimates what is not given.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// A camera's initial guess: `guess = { fx = 1650, fy = 1650, xyz_m = [0.1, 0, 0] }`.
///
/// Intrinsics are in pixels; `cx`, `cy` default to the image centre `((w-1)/2, (h-1)/2)`.
/// Distortion coefficients must belong to the camera's model and default to zero. The
/// extrinsic guess is `T_reference_camera`: translation `xyz_m` and roll–pitch–yaw `rpy_deg`
/// (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraGuess {
    /// Focal length along x, pixels.
    pub fx: Option<Spanned<f64>>,
    /// Focal length along y, pixels.
    pub fy: Option<Spanned<f64>>,
    /// Principal point x, pixels.
    pub cx: Option<Spanned<f64>>,
    /// Principal point y, pixels.
    pub cy: Option<Spanned<f64>>,
    /// Radial coefficient k1 (`pinhole-radtan`, `pinhole-equi`).
    pub k1: Option<Spanned<f64>>,
    /// Radial coefficient k2 (`pinhole-radtan`, `pinhole-equi`).
    pub k2: Option<Spanned<f64>>,
    /// Tangential coefficient p1 (`pinhole-radtan`).
    pub p1: Option<Spanned<f64>>,
    /// Tangential coefficient p2 (`pinhole-radtan`).
    pub p2: Option<Spanned<f64>>,
    /// Radial coefficient k3 (`pinhole-radtan`, `pinhole-equi`).
    pub k3: Option<Spanned<f64>>,
    /// Radial coefficient k4 (`pinhole-equi`).
    pub k4: Option<Spanned<f64>>,
    /// Translation of `T_reference_camera`, metres.
    pub xyz_m: Option<Spanned<[f64; 3]>>,
    /// Rotation of `T_reference_camera`, roll–pitch–yaw, degrees.
    pub rpy_deg: Option<Spanned<[f64; 3]>>,
}

impl CameraGuess {
    /// The intrinsic parameters present, by name, in model order.
    pub fn intrinsic_entries(&self) -> Vec<(&'static str, &Spanned<f64>)> {
        [
            ("fx", &self.fx),
            ("fy", &self.fy),
            ("cx", &self.cx),
            ("cy", &self.cy),
            ("k1", &self.k1),
            ("k2", &self.k2),
            ("p1", &self.p1),
            ("p2", &self.p2),
            ("k3", &self.k3),
            ("k4", &self.k4),
        ]
        .into_iter()
        .filter_map(|(n, v)| v.as_ref().map(|v| (n, v)))
        .collect()
    }

    /// The extrinsic part, when either key is given.
    pub fn extrinsic(&self) -> Option<ExtrinsicGuess> {
        if self.xyz_m.is_none() && self.rpy_deg.is_none() {
            return None;
        }
        Some(ExtrinsicGuess {
            xyz_m: self.xyz_m.clone(),
            rpy_deg: self.rpy_deg.clone(),
        })
    }
}

/// An extrinsic guess `T_reference_sensor`: `guess = { xyz_m = [..], rpy_deg = [..] }`.
/// A missing part defaults to zero.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ExtrinsicGuess {
    /// Translation, metres.
    pub xyz_m: Option<Spanned<[f64; 3]>>,
    /// Rotation, roll–pitch–yaw (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`), degrees.
    pub rpy_deg: Option<Spanned<[f64; 3]>>,
}
