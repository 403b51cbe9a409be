//! Levenberg–Marquardt on manifolds with a Schur complement, faer Cholesky, covariance and
//! observability. Knows factors and variables, not sensors.
