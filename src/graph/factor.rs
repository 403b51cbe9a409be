//! The factor trait: a residual over a few variables, with its Jacobians.
//!
//! A factor computes its residual in its physical unit (pixels, metres) and the Jacobian of
//! that residual with respect to the **tangent space** of each variable it touches, i.e. with
//! respect to `δ` in `x ⊕ δ`. Noise models (whitening) and robust losses are applied by the
//! graph, not by the factor, so the same factor serves with any noise and loss.

use nalgebra::DMatrix;

use super::{Key, Values, ValuesError};

/// Why a factor could not be evaluated at the current values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FactorError {
    /// A variable is missing or of the wrong type.
    #[error(transparent)]
    Values(#[from] ValuesError),
    /// The residual is undefined here (a point behind the camera, a degenerate line). The
    /// solver treats this as a failed step, not as a fatal error.
    #[error("residual undefined: {0}")]
    Undefined(String),
}

/// A residual block `r(x_1, …, x_n)`.
pub trait Factor: Send + Sync {
    /// The variables, in the order of the Jacobian blocks.
    fn keys(&self) -> &[Key];

    /// Length of the residual vector.
    fn residual_dim(&self) -> usize;

    /// Writes the residual into `residual` (length [`Factor::residual_dim`]) and, when
    /// `jacobians` is given, `jacobians[i]` = ∂r/∂δᵢ, a `residual_dim × tangent_dim(keys[i])`
    /// matrix (already sized by the caller).
    fn evaluate(
        &self,
        values: &Values,
        residual: &mut [f64],
        jacobians: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError>;

    /// A short name for reports ("line reprojection", "point-to-plane").
    fn kind(&self) -> &'static str;
}
