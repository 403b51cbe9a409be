//! Block-sparse normal equations `H = J̃ᵀJ̃`, `g = J̃ᵀr̂` assembled from evaluated residual
//! blocks, in Jacobi-scaled coordinates.
//!
//! Storage follows the elimination split: calibration–calibration blocks in an ordered map
//! (upper triangle, `i ≤ j`), and per eliminated variable `e` its diagonal block `H_ee` and
//! its couplings `H_ec` to calibration variables. Eliminated–eliminated couplings cannot occur
//! (the layout rejects them), so `H_EE` is block-diagonal.

use std::collections::BTreeMap;

use nalgebra::DMatrix;

use crate::solve::program::{EvaluatedBlock, EvaluatedCostTerm, Layout};

/// The rows of `H` of one eliminated variable.
#[derive(Debug, Clone)]
pub(crate) struct EliminatedRow {
    pub hee: DMatrix<f64>,
    pub hec: BTreeMap<usize, DMatrix<f64>>,
}

/// `H` and `g` in block form.
#[derive(Debug, Clone)]
pub(crate) struct NormalEquations {
    pub calib: BTreeMap<(usize, usize), DMatrix<f64>>,
    pub elim: Vec<EliminatedRow>,
    pub g: Vec<f64>,
    pub diag: Vec<f64>,
}

/// Column scaling `sⱼ = 1/(1 + √Hⱼⱼ)` with `H = JᵀJ + Σ Hₖ` (Ceres' Jacobi scaling,
/// `√Hⱼⱼ = ‖J_{·j}‖` without general cost terms), or ones.
pub(crate) fn jacobi_scale(
    layout: &Layout,
    blocks: &[EvaluatedBlock],
    cost_terms: &[EvaluatedCostTerm],
    enabled: bool,
) -> Vec<f64> {
    let mut sq = vec![0.0; layout.total_dim];
    if !enabled {
        return vec![1.0; layout.total_dim];
    }
    for b in blocks {
        for (v, j) in &b.jacobians {
            let off = layout.vars[*v].offset;
            for c in 0..j.ncols() {
                sq[off + c] += j.column(c).norm_squared();
            }
        }
    }
    for t in cost_terms {
        for (i, &c) in t.columns.iter().enumerate() {
            sq[c] += t.hessian[(i, i)].max(0.0);
        }
    }
    sq.iter().map(|s| 1.0 / (1.0 + s.sqrt())).collect()
}

/// Multiplies every Jacobian column by its scale.
pub(crate) fn apply_scale(layout: &Layout, blocks: &mut [EvaluatedBlock], scale: &[f64]) {
    for b in blocks {
        for (v, j) in &mut b.jacobians {
            let off = layout.vars[*v].offset;
            for c in 0..j.ncols() {
                let s = scale[off + c];
                j.column_mut(c).iter_mut().for_each(|x| *x *= s);
            }
        }
    }
}

impl NormalEquations {
    /// Assembles `H = JᵀJ`, `g = Jᵀr` from (already scaled) blocks, in block order.
    pub fn assemble(layout: &Layout, blocks: &[EvaluatedBlock]) -> Self {
        let mut calib: BTreeMap<(usize, usize), DMatrix<f64>> = BTreeMap::new();
        let mut elim: Vec<EliminatedRow> = layout.vars[layout.num_calib..]
            .iter()
            .map(|v| EliminatedRow {
                hee: DMatrix::zeros(v.size(), v.size()),
                hec: BTreeMap::new(),
            })
            .collect();
        let mut g = vec![0.0; layout.total_dim];
        let mut diag = vec![0.0; layout.total_dim];
        let nc = layout.num_calib;
        for b in blocks {
            let r = nalgebra::DVectorView::from_slice(&b.residual, b.residual.len());
            for (a, (va, ja)) in b.jacobians.iter().enumerate() {
                let off = layout.vars[*va].offset;
                let ga = ja.tr_mul(&r);
                for (i, x) in ga.iter().enumerate() {
                    g[off + i] += x;
                }
                for c in 0..ja.ncols() {
                    diag[off + c] += ja.column(c).norm_squared();
                }
                for (vb, jb) in &b.jacobians[a..] {
                    let (p, jp, q, jq) = if va <= vb {
                        (*va, ja, *vb, jb)
                    } else {
                        (*vb, jb, *va, ja)
                    };
                    if q < nc {
                        calib
                            .entry((p, q))
                            .or_insert_with(|| DMatrix::zeros(jp.ncols(), jq.ncols()))
                            .gemm_tr(1.0, jp, jq, 1.0);
                    } else if p == q {
                        elim[q - nc].hee.gemm_tr(1.0, jp, jq, 1.0);
                    } else {
                        // p calibration, q eliminated: H_qp = J_qᵀ J_p.
                        elim[q - nc]
                            .hec
                            .entry(p)
                            .or_insert_with(|| DMatrix::zeros(jq.ncols(), jp.ncols()))
                            .gemm_tr(1.0, jq, jp, 1.0);
                    }
                }
            }
        }
        // Every calibration variable gets a diagonal block, even when untouched (it is then
        // rank-deficient, which the factorisation reports).
        for (i, v) in layout.vars[..nc].iter().enumerate() {
            calib
                .entry((i, i))
                .or_insert_with(|| DMatrix::zeros(v.size(), v.size()));
        }
        NormalEquations {
            calib,
            elim,
            g,
            diag,
        }
    }
}
