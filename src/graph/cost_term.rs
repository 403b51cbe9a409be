//! General (non-least-squares) cost terms: a scalar `c(x₁, …, xₙ)` with its gradient and a
//! positive semi-definite Hessian approximation over the tangent spaces of its variables.
//!
//! Some objectives are not sums of squares — mutual information is the one that matters here
//! — but still come with a good curvature model. Levenberg–Marquardt minimises
//!
//! ```text
//! F(x) = ½ Σᵢ ρᵢ(‖Lᵢ rᵢ(x)‖²) + Σₖ cₖ(x)
//! ```
//!
//! by adding each term's gradient `gₖ = ∂cₖ/∂δ` to `Jᵀr` and its Hessian approximation `Hₖ`
//! to `JᵀJ`, so the damped step solves `(JᵀJ + ΣHₖ + μD) δ = −(Jᵀr + Σgₖ)` and the gain
//! ratio compares the actual change of `F` with the change of the quadratic model
//! `gᵀδ + ½ δᵀ(JᵀJ + ΣHₖ)δ`. `Hₖ` must be PSD (a Gauss–Newton / Fisher form), which keeps the
//! damped system positive definite. Derivatives are with respect to `δ` in `x ⊕ δ`, as for
//! [`Factor`](super::Factor)s.
//!
//! Cost terms may only touch calibration variables (not variables eliminated by the Schur
//! complement): the solver reports [`SolveError::CostTermOnEliminated`](
//! crate::solve::SolveError::CostTermOnEliminated) otherwise.

use nalgebra::{DMatrix, DVector};

use super::{FactorError, Key, Values};

/// A cost term's value and derivatives at one point.
#[derive(Clone, Debug, PartialEq)]
pub struct CostEvaluation {
    /// `c(x)`.
    pub value: f64,
    /// `∂c/∂δ` over the concatenated tangent coordinates of the term's keys, in key order
    /// (empty when derivatives were not asked for).
    pub gradient: DVector<f64>,
    /// A PSD approximation of `∂²c/∂δ²`, square of the gradient's length (empty when
    /// derivatives were not asked for).
    pub hessian: DMatrix<f64>,
}

impl CostEvaluation {
    /// A value without derivatives.
    pub fn value_only(value: f64) -> Self {
        CostEvaluation {
            value,
            gradient: DVector::zeros(0),
            hessian: DMatrix::zeros(0, 0),
        }
    }
}

/// A general cost term `c(x₁, …, xₙ)` (see the module documentation).
pub trait CostTerm: Send + Sync {
    /// The variables, in the order of the gradient's blocks.
    fn keys(&self) -> &[Key];

    /// `c(x)`, and with `derivatives` its gradient and PSD Hessian approximation over the
    /// concatenated tangent spaces of [`CostTerm::keys`]. [`FactorError::Undefined`] when the
    /// term cannot be evaluated here (the solver rejects the step).
    fn evaluate(&self, values: &Values, derivatives: bool) -> Result<CostEvaluation, FactorError>;

    /// A short name for reports ("mutual information").
    fn kind(&self) -> &'static str;
}
