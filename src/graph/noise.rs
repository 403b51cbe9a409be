//! Noise models: how a factor's residual, in its physical unit, becomes a dimensionless
//! whitened residual.
//!
//! A noise model with covariance `Σ = (LᵀL)⁻¹` whitens a residual `r` and its Jacobian `J` as
//!
//! ```text
//! r̃ = L r,   J̃ = L J,   so that   ‖r̃‖² = rᵀ Σ⁻¹ r  (the squared Mahalanobis distance).
//! ```
//!
//! Noise is deliberately separate from robust losses ([`crate::graph::Loss`]): a loss acts on
//! `s = ‖r̃‖²`, so its scale parameter is in σ units whatever the factor's physical unit
//! (GTSAM's split between `noiseModel::Diagonal` and `noiseModel::mEstimator`).

use nalgebra::{DMatrix, DVector};

/// Why a noise model could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoiseError {
    /// A standard deviation is zero, negative or not finite.
    #[error("noise σ[{index}] = {value} must be finite and > 0")]
    BadSigma {
        /// Which coordinate.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// An information matrix is not square, not symmetric, or not positive definite.
    #[error("information matrix ({rows}×{cols}) must be square, symmetric and positive definite")]
    BadInformation {
        /// Rows of the matrix given.
        rows: usize,
        /// Columns of the matrix given.
        cols: usize,
    },
    /// A square-root information matrix is not square, upper triangular or has a non-positive
    /// or non-finite diagonal.
    #[error(
        "square-root information ({rows}×{cols}) must be square and finite with a positive diagonal"
    )]
    BadSqrtInformation {
        /// Rows of the matrix given.
        rows: usize,
        /// Columns of the matrix given.
        cols: usize,
    },
}

/// A Gaussian noise model, applied as whitening `r̃ = L r`.
#[derive(Debug, Clone, PartialEq)]
pub enum NoiseModel {
    /// The residual is already whitened (`L = I`); any dimension.
    Unit,
    /// The same σ on every coordinate (`L = I/σ`); any dimension.
    Isotropic(f64),
    /// One σ per coordinate (`L = diag(1/σᵢ)`).
    Diagonal(DVector<f64>),
    /// A full square-root information matrix `L` with `LᵀL = Σ⁻¹`.
    SqrtInformation(DMatrix<f64>),
}

impl NoiseModel {
    /// Isotropic noise of standard deviation `sigma` (in the residual's unit).
    pub fn isotropic(sigma: f64) -> Result<Self, NoiseError> {
        check_sigma(0, sigma)?;
        Ok(NoiseModel::Isotropic(sigma))
    }

    /// Independent noise with one standard deviation per residual coordinate.
    pub fn diagonal(sigmas: &[f64]) -> Result<Self, NoiseError> {
        for (i, &s) in sigmas.iter().enumerate() {
            check_sigma(i, s)?;
        }
        Ok(NoiseModel::Diagonal(DVector::from_column_slice(sigmas)))
    }

    /// Noise given by its information matrix `Λ = Σ⁻¹` (symmetric positive definite); stored
    /// as the upper Cholesky factor `L` with `LᵀL = Λ`.
    pub fn information(information: &DMatrix<f64>) -> Result<Self, NoiseError> {
        let (rows, cols) = information.shape();
        let bad = NoiseError::BadInformation { rows, cols };
        if rows != cols || information.iter().any(|v| !v.is_finite()) {
            return Err(bad);
        }
        let scale = information.amax().max(f64::MIN_POSITIVE);
        if (information - information.transpose()).amax() > 1e-12 * scale {
            return Err(bad);
        }
        let chol = nalgebra::Cholesky::new(information.clone()).ok_or(bad)?;
        Ok(NoiseModel::SqrtInformation(chol.l().transpose()))
    }

    /// Noise given by its covariance `Σ` (symmetric positive definite).
    pub fn covariance(covariance: &DMatrix<f64>) -> Result<Self, NoiseError> {
        let (rows, cols) = covariance.shape();
        let bad = NoiseError::BadInformation { rows, cols };
        if rows != cols {
            return Err(bad);
        }
        let inv = nalgebra::Cholesky::new(covariance.clone())
            .ok_or(bad.clone())?
            .inverse();
        Self::information(&((&inv + inv.transpose()) * 0.5))
    }

    /// Noise given directly by a square-root information matrix `L` (`LᵀL = Σ⁻¹`).
    pub fn sqrt_information(l: DMatrix<f64>) -> Result<Self, NoiseError> {
        let (rows, cols) = l.shape();
        if rows != cols || l.iter().any(|v| !v.is_finite()) || (0..rows).any(|i| l[(i, i)] <= 0.0) {
            return Err(NoiseError::BadSqrtInformation { rows, cols });
        }
        Ok(NoiseModel::SqrtInformation(l))
    }

    /// The residual dimension this model requires, or `None` when it fits any.
    pub fn dim(&self) -> Option<usize> {
        match self {
            NoiseModel::Unit | NoiseModel::Isotropic(_) => None,
            NoiseModel::Diagonal(s) => Some(s.len()),
            NoiseModel::SqrtInformation(l) => Some(l.nrows()),
        }
    }

    /// `r ← L r`.
    pub fn whiten_residual(&self, r: &mut [f64]) {
        match self {
            NoiseModel::Unit => {}
            NoiseModel::Isotropic(s) => r.iter_mut().for_each(|v| *v /= s),
            NoiseModel::Diagonal(s) => r.iter_mut().zip(s.iter()).for_each(|(v, s)| *v /= s),
            NoiseModel::SqrtInformation(l) => {
                let w = l * DVector::from_column_slice(r);
                r.copy_from_slice(w.as_slice());
            }
        }
    }

    /// `J ← L J`.
    pub fn whiten_jacobian(&self, j: &mut DMatrix<f64>) {
        match self {
            NoiseModel::Unit => {}
            NoiseModel::Isotropic(s) => *j /= *s,
            NoiseModel::Diagonal(s) => {
                for (i, si) in s.iter().enumerate() {
                    j.row_mut(i).iter_mut().for_each(|v| *v /= si);
                }
            }
            NoiseModel::SqrtInformation(l) => *j = l * &*j,
        }
    }
}

fn check_sigma(index: usize, value: f64) -> Result<(), NoiseError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(NoiseError::BadSigma { index, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whitening_gives_the_mahalanobis_distance() {
        let cov = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 2.0]);
        let noise = NoiseModel::covariance(&cov).unwrap();
        let r = [1.5, -0.5];
        let mut w = r;
        noise.whiten_residual(&mut w);
        let rv = DVector::from_column_slice(&r);
        let maha = (rv.transpose() * cov.clone().try_inverse().unwrap() * &rv)[0];
        assert!((w[0] * w[0] + w[1] * w[1] - maha).abs() < 1e-12);
        // The Jacobian is whitened by the same L.
        let mut j = DMatrix::identity(2, 2);
        noise.whiten_jacobian(&mut j);
        assert!((j[(0, 0)] * r[0] + j[(0, 1)] * r[1] - w[0]).abs() < 1e-12);
    }

    #[test]
    fn isotropic_and_diagonal_divide_by_sigma() {
        let mut r = [2.0, 3.0];
        NoiseModel::isotropic(2.0).unwrap().whiten_residual(&mut r);
        assert_eq!(r, [1.0, 1.5]);
        let mut r = [2.0, 3.0];
        NoiseModel::diagonal(&[0.5, 3.0])
            .unwrap()
            .whiten_residual(&mut r);
        assert_eq!(r, [4.0, 1.0]);
    }

    #[test]
    fn bad_noise_is_rejected_with_the_offending_value() {
        assert_eq!(
            NoiseModel::diagonal(&[1.0, -2.0]),
            Err(NoiseError::BadSigma {
                index: 1,
                value: -2.0
            })
        );
        assert!(NoiseModel::isotropic(f64::NAN).is_err());
        let not_pd = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(NoiseModel::information(&not_pd).is_err());
        let asym = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
        assert!(NoiseModel::information(&asym).is_err());
    }
}
