//! Factoring the reduced system `S δ = b` with faer: a dense Cholesky (`Llt`) when small, a
//! sparse supernodal Cholesky when large, its symbolic analysis (fill-reducing ordering and
//! elimination tree) computed once and reused while the block pattern stays the same — which
//! it does across all iterations of a solve.

use std::collections::BTreeMap;

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt as SparseLlt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use nalgebra::DMatrix;

use super::LinearFailure;
use crate::solve::program::Layout;

/// Which factorisation a [`ReducedSolver`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Factorisation {
    Dense,
    Sparse,
}

/// A cached symbolic analysis and the block pattern it was computed for.
type SymbolicCache = (Vec<(usize, usize)>, SymbolicLlt<usize>);

/// Solves the reduced system; keeps the sparse symbolic factorisation between calls.
pub(crate) struct ReducedSolver {
    pub kind: Factorisation,
    symbolic: Option<SymbolicCache>,
    /// How many symbolic analyses were computed (1 per solve when the cache works).
    pub symbolic_analyses: usize,
}

impl ReducedSolver {
    pub fn new(kind: Factorisation) -> Self {
        ReducedSolver {
            kind,
            symbolic: None,
            symbolic_analyses: 0,
        }
    }

    pub fn name(&self) -> &'static str {
        match self.kind {
            Factorisation::Dense => "dense Cholesky",
            Factorisation::Sparse => "sparse Cholesky",
        }
    }

    /// Solves `S x = rhs`, `S` given by its upper blocks `(p ≤ q)`.
    pub fn solve(
        &mut self,
        layout: &Layout,
        s: &BTreeMap<(usize, usize), DMatrix<f64>>,
        rhs: &[f64],
    ) -> Result<Vec<f64>, LinearFailure> {
        let n = layout.calib_dim;
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut b = Mat::from_fn(n, 1, |i, _| rhs[i]);
        match self.kind {
            Factorisation::Dense => {
                let m = dense_from_blocks(layout, s);
                let llt = m
                    .llt(Side::Lower)
                    .map_err(|e| LinearFailure::Reduced(format!("dense Cholesky: {e:?}")))?;
                llt.solve_in_place(b.as_mut());
            }
            Factorisation::Sparse => {
                let pattern: Vec<(usize, usize)> = s.keys().copied().collect();
                let mut triplets = Vec::new();
                for (&(p, q), blk) in s {
                    let (op, oq) = (layout.vars[p].offset, layout.vars[q].offset);
                    for j in 0..blk.ncols() {
                        for i in 0..blk.nrows() {
                            if p == q {
                                if i >= j {
                                    triplets.push(Triplet::new(op + i, op + j, blk[(i, j)]));
                                }
                            } else {
                                triplets.push(Triplet::new(oq + j, op + i, blk[(i, j)]));
                            }
                        }
                    }
                }
                let mat = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
                    .map_err(|e| LinearFailure::Reduced(format!("sparse assembly: {e:?}")))?;
                let cached = matches!(&self.symbolic, Some((p, _)) if *p == pattern);
                if !cached {
                    let sym = SymbolicLlt::try_new(mat.symbolic(), Side::Lower).map_err(|e| {
                        LinearFailure::Reduced(format!("sparse symbolic analysis: {e:?}"))
                    })?;
                    self.symbolic = Some((pattern, sym));
                    self.symbolic_analyses += 1;
                }
                let sym = &self.symbolic.as_ref().expect("symbolic set just above").1;
                let llt = SparseLlt::try_new_with_symbolic(sym.clone(), mat.as_ref(), Side::Lower)
                    .map_err(|e| LinearFailure::Reduced(format!("sparse Cholesky: {e:?}")))?;
                llt.solve_in_place(b.as_mut());
            }
        }
        let x: Vec<f64> = (0..n).map(|i| b[(i, 0)]).collect();
        if x.iter().any(|v| !v.is_finite()) {
            return Err(LinearFailure::Reduced("solution is not finite".into()));
        }
        Ok(x)
    }
}

/// The full symmetric dense matrix from upper blocks.
pub(crate) fn dense_from_blocks(
    layout: &Layout,
    s: &BTreeMap<(usize, usize), DMatrix<f64>>,
) -> Mat<f64> {
    let n = layout.calib_dim;
    let mut m = Mat::<f64>::zeros(n, n);
    for (&(p, q), blk) in s {
        let (op, oq) = (layout.vars[p].offset, layout.vars[q].offset);
        for j in 0..blk.ncols() {
            for i in 0..blk.nrows() {
                m[(op + i, oq + j)] = blk[(i, j)];
                m[(oq + j, op + i)] = blk[(i, j)];
            }
        }
    }
    m
}
