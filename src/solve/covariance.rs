//! Covariance of chosen variables after convergence, from the information matrix `JᵀJ` of
//! the whitened, loss-corrected residuals (GTSAM's `Marginals`, Ceres' `Covariance`).
//!
//! The eliminated variables are removed by the Schur complement, so the calibration block of
//! the covariance is `S⁻¹` with `S = H_CC − H_CE H_EE⁻¹ H_EC`; for an eliminated variable `e`
//! it is `H_ee⁻¹ + H_ee⁻¹ H_eC S⁻¹ H_Ce H_ee⁻¹`. Constant variables and constant coordinates
//! have zero covariance (rows and columns of zeros in the returned blocks); with every
//! coordinate held the result is all zeros, not an error.
//!
//! Gauge freedoms must be removed by the problem (a constant pose, a prior): a
//! rank-deficient `S` — an eigenvalue of the Jacobi-normalised `S` below
//! `min_reciprocal_condition_number · λ_max` — is an error that names the parameters
//! spanning the null space, never a silently huge σ.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::linear::LinearFailure;
use super::linear::normal_equations::NormalEquations;
use super::linear::schur::{self, Reduced};
use super::program::{EvalFailure, Layout, SolveError, evaluate};
use crate::graph::{Key, Problem};

/// Options of [`covariance`].
#[derive(Debug, Clone)]
pub struct CovarianceOptions {
    /// The reduced information matrix is rank-deficient when, after Jacobi normalisation, an
    /// eigenvalue is below this times the largest (Ceres' default). Default `1e-14`.
    pub min_reciprocal_condition_number: f64,
    /// A parameter is named in a rank-deficiency error when its weight in a null-space
    /// eigenvector is at least this. Default `0.1`.
    pub min_component: f64,
}

impl Default for CovarianceOptions {
    fn default() -> Self {
        CovarianceOptions {
            min_reciprocal_condition_number: 1e-14,
            min_component: 0.1,
        }
    }
}

/// Why a covariance could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CovarianceError {
    /// The problem is not solvable as posed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A residual could not be evaluated at the current values.
    #[error("evaluation failed: {0}")]
    Evaluation(String),
    /// The information matrix is singular; these parameters span the unconstrained
    /// directions (fix one of them, add a prior, or remove the gauge freedom).
    #[error(
        "information matrix is rank-deficient (eigenvalue {eigenvalue:.3e} of the normalised matrix): unconstrained directions involve {}",
        parameters.join(", ")
    )]
    RankDeficient {
        /// The smallest normalised eigenvalue.
        eigenvalue: f64,
        /// `key.coordinate` names of the parameters involved.
        parameters: Vec<String>,
    },
    /// A requested variable is not estimated (not in the problem or used by no factor).
    #[error("variable `{0}` is not estimated by the problem")]
    NotEstimated(Key),
}

/// Covariance blocks of the requested variables, in their full tangent coordinates.
#[derive(Debug, Clone)]
pub struct Covariance {
    blocks: BTreeMap<Key, DMatrix<f64>>,
}

impl Covariance {
    /// The `d × d` covariance of `key` (tangent coordinates; zeros where held constant).
    pub fn block(&self, key: &Key) -> Option<&DMatrix<f64>> {
        self.blocks.get(key)
    }

    /// The 1-σ uncertainty of each tangent coordinate of `key`.
    pub fn sigma(&self, key: &Key) -> Option<DVector<f64>> {
        self.blocks.get(key).map(|c| {
            DVector::from_iterator(c.nrows(), (0..c.nrows()).map(|i| c[(i, i)].max(0.0).sqrt()))
        })
    }
}

/// The information matrix linearised at the problem's values, reduced to the calibration
/// variables.
pub(crate) struct ReducedInformation {
    pub layout: Layout,
    pub s: DMatrix<f64>,
    pub reduced: Reduced,
}

pub(crate) fn reduced_information(
    problem: &Problem,
) -> Result<ReducedInformation, CovarianceError> {
    let layout = Layout::new(problem)?;
    let (_, blocks) =
        evaluate(problem, &layout, problem.values(), true, None).map_err(|e| match e {
            EvalFailure::Fatal(e) => CovarianceError::Solve(e),
            EvalFailure::Numerical(why) => CovarianceError::Evaluation(why),
        })?;
    let ne = NormalEquations::assemble(&layout, &blocks);
    let zeros = vec![0.0; layout.total_dim];
    let reduced = schur::reduce(&ne, &layout, 0.0, &zeros, None).map_err(|f| match f {
        LinearFailure::EliminatedBlock(v) => {
            let var = &layout.vars[v];
            CovarianceError::RankDeficient {
                eigenvalue: 0.0,
                parameters: var
                    .free
                    .iter()
                    .map(|&c| problem.coordinate_name(&var.key, c))
                    .collect(),
            }
        }
        LinearFailure::Reduced(why) => CovarianceError::Evaluation(why),
    })?;
    let n = layout.calib_dim;
    let mut s = DMatrix::zeros(n, n);
    for (&(p, q), blk) in &reduced.s {
        let (op, oq) = (layout.vars[p].offset, layout.vars[q].offset);
        for j in 0..blk.ncols() {
            for i in 0..blk.nrows() {
                s[(op + i, oq + j)] = blk[(i, j)];
                s[(oq + j, op + i)] = blk[(i, j)];
            }
        }
    }
    Ok(ReducedInformation { layout, s, reduced })
}

/// Names of the calibration unknowns, in reduced-system order.
pub(crate) fn calibration_names(problem: &Problem, layout: &Layout) -> Vec<String> {
    layout.vars[..layout.num_calib]
        .iter()
        .flat_map(|v| v.free.iter().map(|&c| problem.coordinate_name(&v.key, c)))
        .collect()
}

/// The eigen-decomposition of a Jacobi-normalised information matrix.
pub(crate) struct NormalisedEigen {
    /// Eigenvalues (unordered, as nalgebra returns them).
    pub eigenvalues: DVector<f64>,
    /// Unit eigenvectors, one per column.
    pub eigenvectors: DMatrix<f64>,
}

/// `D^{-1/2} S D^{-1/2}` with `D = diag(S)` (coordinates with zero information keep scale 1),
/// its eigen-decomposition, and the scales. An empty `S` (every coordinate held) gives empty
/// results: nalgebra's `SymmetricEigen` panics on a `0 × 0` matrix, so it is never called
/// with one.
pub(crate) fn normalised_eigen(s: &DMatrix<f64>) -> (NormalisedEigen, DVector<f64>) {
    let n = s.nrows();
    let d = DVector::from_iterator(
        n,
        (0..n).map(|i| {
            let v = s[(i, i)];
            if v > 0.0 { 1.0 / v.sqrt() } else { 1.0 }
        }),
    );
    if n == 0 {
        let empty = NormalisedEigen {
            eigenvalues: DVector::zeros(0),
            eigenvectors: DMatrix::zeros(0, 0),
        };
        return (empty, d);
    }
    let mut sn = s.clone();
    for j in 0..n {
        for i in 0..n {
            sn[(i, j)] *= d[i] * d[j];
        }
    }
    let eig = SymmetricEigen::new(sn);
    let eig = NormalisedEigen {
        eigenvalues: eig.eigenvalues,
        eigenvectors: eig.eigenvectors,
    };
    (eig, d)
}

/// Covariance of `keys` at the problem's current values (call after [`crate::solve::solve`]).
pub fn covariance(
    problem: &Problem,
    keys: &[Key],
    options: &CovarianceOptions,
) -> Result<Covariance, CovarianceError> {
    let info = reduced_information(problem)?;
    let layout = &info.layout;
    for key in keys {
        if !layout.index.contains_key(key) && problem.values().get_dyn(key).is_none() {
            return Err(CovarianceError::NotEstimated(key.clone()));
        }
    }
    let n = layout.calib_dim;
    let (eig, d) = normalised_eigen(&info.s);
    let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    let names = calibration_names(problem, layout);
    let threshold = options.min_reciprocal_condition_number * lmax;
    let mut weakest = f64::INFINITY;
    let mut involved: Vec<String> = Vec::new();
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        weakest = weakest.min(l);
        if l <= threshold || lmax <= 0.0 {
            for (i, name) in names.iter().enumerate() {
                if eig.eigenvectors[(i, k)].abs() >= options.min_component
                    && !involved.contains(name)
                {
                    involved.push(name.clone());
                }
            }
        }
    }
    if !involved.is_empty() {
        return Err(CovarianceError::RankDeficient {
            eigenvalue: weakest,
            parameters: involved,
        });
    }
    // S⁻¹ = D V Λ⁻¹ Vᵀ D.
    let mut vl = eig.eigenvectors.clone();
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        vl.column_mut(k).iter_mut().for_each(|x| *x /= l);
    }
    let mut s_inv = vl * eig.eigenvectors.transpose();
    for j in 0..n {
        for i in 0..n {
            s_inv[(i, j)] *= d[i] * d[j];
        }
    }
    let mut blocks = BTreeMap::new();
    for key in keys {
        let dim = problem.values().get_dyn(key).map_or(0, |v| v.tangent_dim());
        let mut full = DMatrix::zeros(dim, dim);
        if let Some(&vi) = layout.index.get(key) {
            let var = &layout.vars[vi];
            let local = if vi < layout.num_calib {
                s_inv
                    .view((var.offset, var.offset), (var.size(), var.size()))
                    .into_owned()
            } else {
                let f = &info.reduced.elim[vi - layout.num_calib];
                let mut w = DMatrix::zeros(var.size(), n);
                for (c, wc) in &f.w {
                    let cv = &layout.vars[*c];
                    w.view_mut((0, cv.offset), (var.size(), cv.size()))
                        .copy_from(wc);
                }
                f.chol.inverse() + &w * &s_inv * w.transpose()
            };
            for (a, &ca) in var.free.iter().enumerate() {
                for (b, &cb) in var.free.iter().enumerate() {
                    full[(ca, cb)] = local[(a, b)];
                }
            }
        }
        blocks.insert(key.clone(), full);
    }
    Ok(Covariance { blocks })
}
