//! Geometry: SO3/SE3 manifolds, Plücker lines, camera models with Jacobians.
//!
//! Everything here is small, fixed-size (nalgebra) and allocation-free in hot loops.
//! Conventions: `T_a_b` maps points from frame b into frame a; perturbations are on the right,
//! `T ⊕ ξ = T · exp(ξ)` with `ξ = [ρ; φ]` (translation first).

#![warn(missing_docs)]

pub mod camera;
pub mod lie_group;
pub mod line_image;
pub mod manifold;
pub mod plucker;
pub mod se3;
pub mod so3;
pub mod test_support;

pub use lie_group::LieGroup;
pub use manifold::Manifold;
pub use plucker::PluckerLine;
pub use se3::SE3;
pub use so3::{SO3, hat, vee};
