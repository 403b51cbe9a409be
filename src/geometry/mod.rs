//! Geometry: SO3/SE3 manifolds, Plücker lines, camera models with Jacobians.
//!
//! Everything here is small, fixed-size (nalgebra) and allocation-free in hot loops.

pub mod camera;
pub mod manifold;

pub use manifold::Manifold;
