//! The linear algebra of one Levenberg–Marquardt step: block-sparse normal equations, the
//! Schur complement that eliminates per-view blocks, and the Cholesky factorisation (faer,
//! dense or sparse) of the reduced system over the calibration parameters.

pub(crate) mod cholesky;
pub(crate) mod normal_equations;
pub(crate) mod schur;

/// Why a linear solve failed; the solver raises the damping and tries again.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum LinearFailure {
    /// An eliminated block `H_ee + μD` is not positive definite.
    EliminatedBlock(usize),
    /// The reduced system is not positive definite or its solution is not finite.
    Reduced(String),
}
