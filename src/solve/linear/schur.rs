//! The Schur complement: eliminate the block-diagonal part `H_EE` of the damped normal
//! equations, leaving a reduced system over the calibration unknowns only.
//!
//! With `A_e = H_ee + μD_e` for each eliminated variable `e`:
//!
//! ```text
//! S   = H_CC + μD_C − Σ_e H_Ce A_e⁻¹ H_eC
//! b_C = −g_C + Σ_e H_Ce A_e⁻¹ g_e
//! S δ_C = b_C,        δ_e = A_e⁻¹ (−g_e − H_eC δ_C)
//! ```
//!
//! Each `e` couples to few calibration variables, so the cost is linear in the number of
//! eliminated variables. The per-variable work runs in parallel; the sums into `S` run in
//! variable order, so the result is bit-identical for any number of threads.

use std::collections::BTreeMap;

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use rayon::prelude::*;

use super::LinearFailure;
use super::normal_equations::NormalEquations;
use crate::solve::program::Layout;

/// The eliminated part of one variable after factoring `A_e`.
pub(crate) struct EliminatedFactor {
    pub chol: Cholesky<f64, Dyn>,
    /// `A_e⁻¹ H_ec` per coupled calibration variable.
    pub w: BTreeMap<usize, DMatrix<f64>>,
    /// `A_e⁻¹ (−g_e)`.
    pub v: DVector<f64>,
}

/// The reduced system and what back-substitution needs.
pub(crate) struct Reduced {
    pub s: BTreeMap<(usize, usize), DMatrix<f64>>,
    pub rhs: Vec<f64>,
    pub elim: Vec<EliminatedFactor>,
}

type Contribution = (
    EliminatedFactor,
    Vec<((usize, usize), DMatrix<f64>)>,
    Vec<(usize, DVector<f64>)>,
);

fn eliminate_one(
    ne: &NormalEquations,
    layout: &Layout,
    e: usize,
    mu: f64,
    d: &[f64],
) -> Result<Contribution, LinearFailure> {
    let row = &ne.elim[e];
    let var = &layout.vars[layout.num_calib + e];
    let mut a = row.hee.clone();
    for i in 0..var.size() {
        a[(i, i)] += mu * d[var.offset + i];
    }
    let chol = Cholesky::new(a).ok_or(LinearFailure::EliminatedBlock(layout.num_calib + e))?;
    let minus_g = DVector::from_iterator(
        var.size(),
        ne.g[var.offset..var.offset + var.size()].iter().map(|x| -x),
    );
    let v = chol.solve(&minus_g);
    let w: BTreeMap<usize, DMatrix<f64>> =
        row.hec.iter().map(|(c, h)| (*c, chol.solve(h))).collect();
    let mut s_terms = Vec::new();
    let mut rhs_terms = Vec::new();
    for (c1, h1) in &row.hec {
        for (c2, w2) in w.range(*c1..) {
            s_terms.push(((*c1, *c2), -h1.tr_mul(w2)));
        }
        rhs_terms.push((*c1, -h1.tr_mul(&v)));
    }
    Ok((EliminatedFactor { chol, w, v }, s_terms, rhs_terms))
}

/// Forms `S` and `b_C` for damping `μ` with diagonal `d` (scaled coordinates).
pub(crate) fn reduce(
    ne: &NormalEquations,
    layout: &Layout,
    mu: f64,
    d: &[f64],
    pool: Option<&rayon::ThreadPool>,
) -> Result<Reduced, LinearFailure> {
    let ne_count = ne.elim.len();
    let parts: Vec<Result<Contribution, LinearFailure>> = match pool {
        Some(pool) => pool.install(|| {
            (0..ne_count)
                .into_par_iter()
                .map(|e| eliminate_one(ne, layout, e, mu, d))
                .collect()
        }),
        None => (0..ne_count)
            .map(|e| eliminate_one(ne, layout, e, mu, d))
            .collect(),
    };
    let mut s = ne.calib.clone();
    for (&(p, q), block) in s.iter_mut() {
        if p == q {
            let off = layout.vars[p].offset;
            for i in 0..block.nrows() {
                block[(i, i)] += mu * d[off + i];
            }
        }
    }
    let mut rhs: Vec<f64> = ne.g[..layout.calib_dim].iter().map(|x| -x).collect();
    let mut elim = Vec::with_capacity(ne_count);
    for part in parts {
        let (f, s_terms, rhs_terms) = part?;
        for ((p, q), m) in s_terms {
            match s.get_mut(&(p, q)) {
                Some(b) => *b += m,
                None => {
                    s.insert((p, q), m);
                }
            }
        }
        for (c, r) in rhs_terms {
            let off = layout.vars[c].offset;
            for (i, x) in r.iter().enumerate() {
                rhs[off + i] += x;
            }
        }
        elim.push(f);
    }
    Ok(Reduced { s, rhs, elim })
}

/// `δ_e = A_e⁻¹(−g_e) − Σ_c (A_e⁻¹ H_ec) δ_c`, written after `δ_C` in the global vector.
pub(crate) fn back_substitute(layout: &Layout, reduced: &Reduced, delta_c: &[f64]) -> Vec<f64> {
    let mut delta = vec![0.0; layout.total_dim];
    delta[..layout.calib_dim].copy_from_slice(delta_c);
    for (e, f) in reduced.elim.iter().enumerate() {
        let var = &layout.vars[layout.num_calib + e];
        let mut de = f.v.clone();
        for (c, w) in &f.w {
            let cv = &layout.vars[*c];
            let dc = nalgebra::DVectorView::from_slice(
                &delta_c[cv.offset..cv.offset + cv.size()],
                cv.size(),
            );
            de.gemv(-1.0, w, &dc, 1.0);
        }
        delta[var.offset..var.offset + var.size()].copy_from_slice(de.as_slice());
    }
    delta
}
