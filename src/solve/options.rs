//! Solver options with their defaults and the stopping tests they control, documented as
//! Ceres documents `Solver::Options`.

use std::time::Duration;

/// How the (reduced) normal equations are factored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearSolverKind {
    /// Dense Cholesky up to [`SolverOptions::dense_threshold`] unknowns, sparse beyond.
    Auto,
    /// Always a dense Cholesky (faer `Llt`) of the reduced system.
    Dense,
    /// A dense QR factorisation of the damped, Jacobi-scaled Jacobian `[J̃; √μ D^{1/2}]` over
    /// all unknowns (no normal equations, so the condition number is not squared; Ceres'
    /// `DENSE_QR`). Ignores the elimination set. Costs `O(m n²)` memory and time for `m`
    /// residuals and `n` unknowns: for small, ill-conditioned problems such as NIST's.
    DenseQr,
    /// Always a sparse supernodal Cholesky (faer `sparse::Llt`) of the reduced system, its
    /// symbolic analysis computed once and reused across iterations.
    Sparse,
}

/// Options of [`crate::solve::solve`]. `SolverOptions::default()` gives the documented
/// defaults; the tolerances follow Ceres' definitions exactly.
#[derive(Debug, Clone)]
pub struct SolverOptions {
    /// Stop after this many iterations (accepted or rejected steps). Default `100`.
    pub max_iterations: usize,
    /// Stop when the wall time exceeds this. Default 1 hour.
    pub max_time: Duration,
    /// Stop when an accepted step changes the cost by `|Δcost| ≤ function_tolerance · cost`.
    /// Default `1e-6`.
    pub function_tolerance: f64,
    /// Stop when the largest gradient component is `max|g| ≤ gradient_tolerance` (unscaled
    /// tangent coordinates). Default `1e-10`.
    pub gradient_tolerance: f64,
    /// Stop when the step is `‖Δx‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance)`.
    /// `‖x‖` is taken over Euclidean (vector) variables; Lie-group variables add 0 to it, so
    /// for them the test is absolute. Default `1e-8`.
    pub parameter_tolerance: f64,
    /// Initial trust-region radius `1/μ`. Default `1e4`.
    pub initial_trust_region_radius: f64,
    /// Largest trust-region radius. Default `1e16`.
    pub max_trust_region_radius: f64,
    /// Stop (converged) when the radius shrinks below this. Default `1e-32`.
    pub min_trust_region_radius: f64,
    /// Accept a step when the gain ratio `ρ = Δcost / Δmodel` exceeds this. Default `1e-3`.
    pub min_relative_decrease: f64,
    /// Lower clamp of the Levenberg–Marquardt diagonal `diag(JᵀJ)`. Default `1e-6`.
    pub min_lm_diagonal: f64,
    /// Upper clamp of the Levenberg–Marquardt diagonal. Default `1e32`.
    pub max_lm_diagonal: f64,
    /// Scale the columns of `J` by `1/(1 + ‖Jⱼ‖)`, the norms taken from the Jacobian at the
    /// starting point and kept for the whole solve (Ceres' Jacobi scaling). Default `true`.
    pub jacobi_scaling: bool,
    /// Factorisation of the reduced system. Default [`LinearSolverKind::Auto`].
    pub linear_solver: LinearSolverKind,
    /// Largest reduced system factored densely under [`LinearSolverKind::Auto`]. Default `400`.
    pub dense_threshold: usize,
    /// Threads for residual and Jacobian evaluation and the Schur complement (`1`: none).
    /// Results are bit-identical for any value. Default `1`.
    pub num_threads: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            max_iterations: 100,
            max_time: Duration::from_secs(3600),
            function_tolerance: 1e-6,
            gradient_tolerance: 1e-10,
            parameter_tolerance: 1e-8,
            initial_trust_region_radius: 1e4,
            max_trust_region_radius: 1e16,
            min_trust_region_radius: 1e-32,
            min_relative_decrease: 1e-3,
            min_lm_diagonal: 1e-6,
            max_lm_diagonal: 1e32,
            jacobi_scaling: true,
            linear_solver: LinearSolverKind::Auto,
            dense_threshold: 400,
            num_threads: 1,
        }
    }
}
