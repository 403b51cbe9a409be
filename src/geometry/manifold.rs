//! The manifold trait every estimated quantity implements.
//!
//! The solver only ever sees a variable through this trait: a tangent dimension, a retraction
//! `x ⊕ δ` and its inverse `y ⊖ x`. Lie groups (SO3, SE3) perturb on the **right**:
//! `T ⊕ ξ = T · exp(ξ)`, with `ξ = [ρ; φ]` (translation first) for SE3.

use nalgebra::DVector;

/// A smooth manifold with a retraction, as a solver needs it.
///
/// Laws (checked by the manifold test macro for every implementation):
/// - `x.retract(&vec![0; d]) == x`,
/// - `x.local(&x.retract(δ)) == δ` for small δ,
/// - `x.retract(&x.local(y)) == y`.
pub trait Manifold: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// Dimension of the tangent space (the number of columns of a Jacobian block).
    fn tangent_dim(&self) -> usize;

    /// `self ⊕ delta`; `delta.len() == self.tangent_dim()`.
    fn retract(&self, delta: &[f64]) -> Self;

    /// `other ⊖ self`: the tangent vector `δ` with `self ⊕ δ = other`.
    fn local(&self, other: &Self) -> DVector<f64>;
}

/// Euclidean vectors: `x ⊕ δ = x + δ`.
impl Manifold for DVector<f64> {
    fn tangent_dim(&self) -> usize {
        self.len()
    }

    fn retract(&self, delta: &[f64]) -> Self {
        debug_assert_eq!(delta.len(), self.len());
        DVector::from_iterator(self.len(), self.iter().zip(delta).map(|(a, d)| a + d))
    }

    fn local(&self, other: &Self) -> DVector<f64> {
        other - self
    }
}
