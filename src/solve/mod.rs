//! Levenberg–Marquardt on manifolds with a Schur complement, faer Cholesky, covariance and
//! observability. Knows factors and variables, not sensors.

pub(crate) mod linear;
pub mod lm;
pub mod options;
pub mod program;
pub mod summary;
#[doc(hidden)]
pub mod synthetic;

pub use lm::solve;
pub use options::{LinearSolverKind, SolverOptions};
pub use program::SolveError;
pub use summary::{IterationSummary, Summary, Termination};
pub mod covariance;
pub use covariance::{Covariance, CovarianceError, CovarianceOptions, covariance};
pub mod observability;
pub use observability::{Direction, Observability, ObservabilityOptions, observability};

#[cfg(test)]
mod tests;
