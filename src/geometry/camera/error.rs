//! Errors of camera construction and unprojection.

/// Why a camera could not be built or a pixel not unprojected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// The model name is not one of the Kalibr names rigcal knows.
    #[error(
        "unknown camera model `{found}`; expected one of pinhole-radtan, pinhole-equi, pinhole-none{}",
        .suggestion.map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default()
    )]
    UnknownModel {
        /// The name given.
        found: String,
        /// The closest known name, when one is close.
        suggestion: Option<&'static str>,
    },
    /// The parameter vector has the wrong length.
    #[error("{model} needs {} parameters [{}], got {got}", .names.len(), .names.join(", "))]
    WrongParameterCount {
        /// Kalibr model name.
        model: &'static str,
        /// The expected parameter names, in order.
        names: &'static [&'static str],
        /// The number of parameters given.
        got: usize,
    },
    /// A parameter has an impossible value.
    #[error("{model} parameter {name} = {value} is invalid: expected {expected}")]
    InvalidParameter {
        /// Kalibr model name.
        model: &'static str,
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What a valid value is.
        expected: &'static str,
    },
    /// The iterative undistortion did not reach its tolerance.
    #[error(
        "{model}: undistortion of {} did not converge after {iterations} iterations (residual {residual:.3e} in normalized units)",
        describe_point(.normalized, .pixel)
    )]
    UndistortionDidNotConverge {
        /// Kalibr model name.
        model: &'static str,
        /// The distorted normalized point.
        normalized: [f64; 2],
        /// The pixel, when the undistortion came from `unproject`.
        pixel: Option<[f64; 2]>,
        /// Iterations spent.
        iterations: usize,
        /// `‖distort(x) − x_d‖` at the last iterate.
        residual: f64,
    },
    /// The point lies past the fold of the distortion (where `det ∂x_d/∂x_n ≤ 0`), outside
    /// the region where the model can be inverted.
    #[error(
        "{model}: {} lies outside the region where the distortion is invertible",
        describe_point(.normalized, .pixel)
    )]
    NotInvertible {
        /// Kalibr model name.
        model: &'static str,
        /// The distorted normalized point.
        normalized: [f64; 2],
        /// The pixel, when the undistortion came from `unproject`.
        pixel: Option<[f64; 2]>,
    },
}

fn describe_point(normalized: &[f64; 2], pixel: &Option<[f64; 2]>) -> String {
    match pixel {
        Some([u, v]) => format!("pixel ({u}, {v})"),
        None => format!("normalized point ({}, {})", normalized[0], normalized[1]),
    }
}

impl CameraError {
    /// Attaches the pixel to an undistortion error (used by `unproject`).
    pub(crate) fn at_pixel(self, px: [f64; 2]) -> Self {
        match self {
            CameraError::UndistortionDidNotConverge {
                model,
                normalized,
                iterations,
                residual,
                ..
            } => CameraError::UndistortionDidNotConverge {
                model,
                normalized,
                pixel: Some(px),
                iterations,
                residual,
            },
            CameraError::NotInvertible {
                model, normalized, ..
            } => CameraError::NotInvertible {
                model,
                normalized,
                pixel: Some(px),
            },
            other => other,
        }
    }
}
