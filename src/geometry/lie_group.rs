//! The matrix Lie group interface shared by [`SO3`](super::SO3) and [`SE3`](super::SE3).
//!
//! [`Manifold`] is what the solver needs (a retraction and its inverse); `LieGroup` adds what
//! geometry code and the axiom tests need: the group operations, `exp`/`log`, the adjoint and
//! the right Jacobian. Everything is fixed-size (`D` is the tangent dimension), so none of it
//! allocates.
//!
//! Perturbations are on the **right**, as everywhere in rigcal:
//!
//! $$ x \oplus \delta = x \cdot \exp(\delta), \qquad y \ominus x = \log(x^{-1} y). $$
//!
//! A Jacobian "with respect to x" of a group-valued function `f` is the `D×D` matrix `J` with
//! `f(x ⊕ δ) = f(x) ⊕ (J δ + O(‖δ‖²))`.

use nalgebra::{SMatrix, SVector};

use super::Manifold;

/// A Lie group with tangent dimension `D`, perturbed on the right.
///
/// Implementations must satisfy (checked by `manifold_tests!`):
/// - group axioms: `x·e = x`, `x·x⁻¹ = e`, `(a·b)·c = a·(b·c)`;
/// - `exp(log(x)) = x`, and `log(exp(ξ)) = ξ` for `‖φ‖ < π`;
/// - `exp(ξ + δ) = exp(ξ)·exp(J_r(ξ) δ)` to first order;
/// - `x·exp(ξ) = exp(Ad(x) ξ)·x`.
pub trait LieGroup<const D: usize>: Manifold + Sized {
    /// The identity element `e`.
    fn identity() -> Self;

    /// The exponential map `exp: ℝᴰ → G`.
    fn exp(xi: &SVector<f64, D>) -> Self;

    /// The logarithm `log: G → ℝᴰ`, the inverse of [`LieGroup::exp`] on its principal branch
    /// (rotation angle in `[0, π]`).
    fn log(&self) -> SVector<f64, D>;

    /// The group product `self · other`.
    fn compose(&self, other: &Self) -> Self;

    /// The group inverse `self⁻¹`.
    fn inverse(&self) -> Self;

    /// The adjoint `Ad(x)`: `x · exp(ξ) · x⁻¹ = exp(Ad(x) ξ)`.
    fn adjoint(&self) -> SMatrix<f64, D, D>;

    /// The right Jacobian `J_r(ξ)`: `exp(ξ + δ) ≈ exp(ξ) · exp(J_r(ξ) δ)`.
    fn right_jacobian(xi: &SVector<f64, D>) -> SMatrix<f64, D, D>;

    /// `J_r(ξ)⁻¹`, also the Jacobian of `log` under right perturbation:
    /// `log(exp(ξ) · exp(δ)) ≈ ξ + J_r(ξ)⁻¹ δ`.
    fn right_jacobian_inverse(xi: &SVector<f64, D>) -> SMatrix<f64, D, D>;

    /// The left Jacobian `J_l(ξ) = J_r(−ξ)`: `exp(ξ + δ) ≈ exp(J_l(ξ) δ) · exp(ξ)`.
    fn left_jacobian(xi: &SVector<f64, D>) -> SMatrix<f64, D, D> {
        Self::right_jacobian(&(-xi))
    }

    /// `J_l(ξ)⁻¹ = J_r(−ξ)⁻¹`.
    fn left_jacobian_inverse(xi: &SVector<f64, D>) -> SMatrix<f64, D, D> {
        Self::right_jacobian_inverse(&(-xi))
    }

    /// `self ⊕ δ = self · exp(δ)` with a fixed-size tangent vector.
    fn plus(&self, delta: &SVector<f64, D>) -> Self {
        self.compose(&Self::exp(delta))
    }

    /// `other ⊖ self = log(self⁻¹ · other)` as a fixed-size tangent vector.
    fn minus(&self, other: &Self) -> SVector<f64, D> {
        self.inverse().compose(other).log()
    }

    /// Jacobians of `c = a · b` under right perturbation: `(∂c/∂a, ∂c/∂b) = (Ad(b⁻¹), I)`.
    fn compose_jacobians(&self, other: &Self) -> (SMatrix<f64, D, D>, SMatrix<f64, D, D>) {
        (other.inverse().adjoint(), SMatrix::identity())
    }

    /// Jacobian of `x⁻¹` under right perturbation: `−Ad(x)`.
    fn inverse_jacobian(&self) -> SMatrix<f64, D, D> {
        -self.adjoint()
    }

    /// Jacobian of `log(x)` with respect to a right perturbation of `x`: `J_r(log x)⁻¹`.
    fn log_jacobian(&self) -> SMatrix<f64, D, D> {
        Self::right_jacobian_inverse(&self.log())
    }
}
