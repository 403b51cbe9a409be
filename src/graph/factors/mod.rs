//! Factors: one residual type per file, each with its measurement, its residual formula, its
//! analytic Jacobians and a finite-difference test.

#![warn(missing_docs)]

pub mod line_reprojection;

pub use line_reprojection::{LineFactorError, LineReprojectionFactor};
