//! The solver's view of a [`Problem`]: which tangent coordinates are free, where each lands
//! in the linear system, and the evaluation of every residual block into whitened,
//! loss-corrected residuals and compressed Jacobians (Ceres' "reduced program").
//!
//! Column order: calibration variables first, then eliminated variables, each group in
//! [`Key`] order; inside a variable its free tangent coordinates in order. Constant
//! variables and constant coordinates have no column at all.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::graph::{Corrector, FactorError, Key, Problem, Values};

/// Why a problem cannot be solved as posed (a structural error, not a numerical one).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// A factor could not read its variables (missing or of the wrong type).
    #[error("residual block {block} (`{kind}`): {source}")]
    Values {
        /// Index of the residual block.
        block: usize,
        /// The factor's kind.
        kind: &'static str,
        /// The underlying error.
        source: crate::graph::ValuesError,
    },
    /// A residual block touches two eliminated variables, so the eliminated blocks of the
    /// normal equations are not block-diagonal.
    #[error(
        "residual block {block} (`{kind}`) touches two eliminated variables `{first}` and `{second}`; the Schur elimination set must be independent"
    )]
    EliminationNotIndependent {
        /// Index of the residual block.
        block: usize,
        /// The factor's kind.
        kind: &'static str,
        /// One eliminated variable.
        first: Key,
        /// Another.
        second: Key,
    },
    /// A factor returned a Jacobian of the wrong shape.
    #[error("residual block {block} (`{kind}`) wrote a Jacobian of the wrong shape for `{key}`")]
    JacobianShape {
        /// Index of the residual block.
        block: usize,
        /// The factor's kind.
        kind: &'static str,
        /// The variable.
        key: Key,
    },
    /// A general cost term could not read its variables.
    #[error("cost term {term} (`{kind}`): {source}")]
    CostTermValues {
        /// Index of the cost term.
        term: usize,
        /// The term's kind.
        kind: &'static str,
        /// The underlying error.
        source: crate::graph::ValuesError,
    },
    /// A general cost term touches a variable eliminated by the Schur complement.
    #[error(
        "cost term {term} (`{kind}`) touches the eliminated variable `{key}`; cost terms may only touch calibration variables"
    )]
    CostTermOnEliminated {
        /// Index of the cost term.
        term: usize,
        /// The term's kind.
        kind: &'static str,
        /// The eliminated variable.
        key: Key,
    },
    /// A general cost term returned a gradient or Hessian of the wrong size.
    #[error(
        "cost term {term} (`{kind}`) returned derivatives of the wrong size (expected {expected} tangent coordinates)"
    )]
    CostTermShape {
        /// Index of the cost term.
        term: usize,
        /// The term's kind.
        kind: &'static str,
        /// The sum of its variables' tangent dimensions.
        expected: usize,
    },
    /// The thread pool could not be built.
    #[error("could not start {0} solver threads")]
    Threads(usize),
}

/// One variable with at least one free coordinate.
#[derive(Debug, Clone)]
pub(crate) struct VarBlock {
    pub key: Key,
    pub tangent_dim: usize,
    /// Free tangent coordinates, ascending.
    pub free: Vec<usize>,
    /// Offset of the first free coordinate in the global unknown vector.
    pub offset: usize,
    pub eliminated: bool,
}

impl VarBlock {
    pub fn size(&self) -> usize {
        self.free.len()
    }
}

/// Column layout of the linear system.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub vars: Vec<VarBlock>,
    pub index: BTreeMap<Key, usize>,
    /// `vars[..num_calib]` are calibration variables.
    pub num_calib: usize,
    /// Unknowns of the calibration part (the reduced system).
    pub calib_dim: usize,
    /// All unknowns.
    pub total_dim: usize,
    /// For each residual block, the variable index of each of its keys (`None`: constant).
    pub slots: Vec<Vec<Option<usize>>>,
    /// For each cost term, per key: its offset in the term's gradient, its tangent dimension
    /// and its variable index (`None`: constant).
    pub cost_slots: Vec<Vec<(usize, usize, Option<usize>)>>,
}

impl Layout {
    pub fn new(problem: &Problem) -> Result<Self, SolveError> {
        let values = problem.values();
        let mut used: BTreeMap<Key, usize> = BTreeMap::new();
        for (b, block) in problem.blocks().iter().enumerate() {
            for key in block.factor.keys() {
                let dim = values
                    .get_dyn(key)
                    .ok_or_else(|| SolveError::Values {
                        block: b,
                        kind: block.factor.kind(),
                        source: crate::graph::ValuesError::Missing(key.clone()),
                    })?
                    .tangent_dim();
                used.insert(key.clone(), dim);
            }
        }
        for (t, term) in problem.cost_terms().iter().enumerate() {
            for key in term.keys() {
                let dim = values
                    .get_dyn(key)
                    .ok_or_else(|| SolveError::CostTermValues {
                        term: t,
                        kind: term.kind(),
                        source: crate::graph::ValuesError::Missing(key.clone()),
                    })?
                    .tangent_dim();
                used.insert(key.clone(), dim);
            }
        }
        let mut calib = Vec::new();
        let mut elim = Vec::new();
        for (key, dim) in used {
            if problem.is_constant(&key) {
                continue;
            }
            let held: Vec<usize> = problem.constant_coordinates(&key).collect();
            let free: Vec<usize> = (0..dim).filter(|c| !held.contains(c)).collect();
            if free.is_empty() {
                continue;
            }
            let eliminated = problem.is_eliminated(&key);
            let v = VarBlock {
                key,
                tangent_dim: dim,
                free,
                offset: 0,
                eliminated,
            };
            if eliminated {
                elim.push(v)
            } else {
                calib.push(v)
            }
        }
        let num_calib = calib.len();
        let mut vars = calib;
        vars.extend(elim);
        let mut offset = 0;
        let mut calib_dim = 0;
        for (i, v) in vars.iter_mut().enumerate() {
            v.offset = offset;
            offset += v.size();
            if i + 1 == num_calib {
                calib_dim = offset;
            }
        }
        let index: BTreeMap<Key, usize> = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.key.clone(), i))
            .collect();
        let mut slots = Vec::with_capacity(problem.blocks().len());
        for (b, block) in problem.blocks().iter().enumerate() {
            let s: Vec<Option<usize>> = block
                .factor
                .keys()
                .iter()
                .map(|k| index.get(k).copied())
                .collect();
            let mut first: Option<usize> = None;
            for &v in s.iter().flatten() {
                if vars[v].eliminated {
                    if let Some(f) = first {
                        return Err(SolveError::EliminationNotIndependent {
                            block: b,
                            kind: block.factor.kind(),
                            first: vars[f].key.clone(),
                            second: vars[v].key.clone(),
                        });
                    }
                    first = Some(v);
                }
            }
            slots.push(s);
        }
        let mut cost_slots = Vec::with_capacity(problem.cost_terms().len());
        for (t, term) in problem.cost_terms().iter().enumerate() {
            let mut offset = 0;
            let mut s = Vec::with_capacity(term.keys().len());
            for key in term.keys() {
                let dim = values.get_dyn(key).map_or(0, |v| v.tangent_dim());
                let v = index.get(key).copied();
                if let Some(v) = v
                    && vars[v].eliminated
                {
                    return Err(SolveError::CostTermOnEliminated {
                        term: t,
                        kind: term.kind(),
                        key: key.clone(),
                    });
                }
                s.push((offset, dim, v));
                offset += dim;
            }
            cost_slots.push(s);
        }
        Ok(Layout {
            vars,
            index,
            num_calib,
            calib_dim,
            total_dim: offset,
            slots,
            cost_slots,
        })
    }

    /// Applies a step in the global unknown vector (unscaled) to `values`.
    pub fn retract(&self, values: &mut Values, step: &[f64]) {
        for v in &self.vars {
            let mut delta = vec![0.0; v.tangent_dim];
            for (i, &c) in v.free.iter().enumerate() {
                delta[c] = step[v.offset + i];
            }
            let present = values.retract_in_place(&v.key, &delta);
            debug_assert!(present, "layout variables come from the values");
        }
    }

    /// `‖x‖` over the Euclidean variables (see `SolverOptions::parameter_tolerance`).
    pub fn parameter_norm(&self, values: &Values) -> f64 {
        self.vars
            .iter()
            .filter_map(|v| values.get::<DVector<f64>>(&v.key).ok())
            .map(|x| x.norm_squared())
            .sum::<f64>()
            .sqrt()
    }
}

/// One evaluated residual block: whitened and loss-corrected residual `r̂`, and the
/// corrected Jacobian restricted to free columns, per free variable.
#[derive(Debug, Clone)]
pub(crate) struct EvaluatedBlock {
    pub residual: Vec<f64>,
    pub jacobians: Vec<(usize, DMatrix<f64>)>,
}

/// Why an evaluation failed at some point (the step is rejected; at the start, the solve
/// fails).
#[derive(Debug)]
pub(crate) enum EvalFailure {
    Fatal(SolveError),
    Numerical(String),
}

fn evaluate_block(
    problem: &Problem,
    layout: &Layout,
    values: &Values,
    b: usize,
    with_jacobians: bool,
) -> Result<(f64, Option<EvaluatedBlock>), EvalFailure> {
    let block = &problem.blocks()[b];
    let factor = &block.factor;
    let m = factor.residual_dim();
    let mut r = vec![0.0; m];
    let keys = factor.keys();
    let mut full: Vec<DMatrix<f64>> = if with_jacobians {
        keys.iter()
            .map(|k| {
                let d = values.get_dyn(k).map_or(0, |v| v.tangent_dim());
                DMatrix::zeros(m, d)
            })
            .collect()
    } else {
        Vec::new()
    };
    let res = factor.evaluate(
        values,
        &mut r,
        if with_jacobians {
            Some(&mut full[..])
        } else {
            None
        },
    );
    match res {
        Ok(()) => {}
        Err(FactorError::Values(source)) => {
            return Err(EvalFailure::Fatal(SolveError::Values {
                block: b,
                kind: factor.kind(),
                source,
            }));
        }
        Err(FactorError::Undefined(why)) => {
            return Err(EvalFailure::Numerical(format!(
                "residual block {b} (`{}`): {why}",
                factor.kind()
            )));
        }
    }
    block.noise.whiten_residual(&mut r);
    let s: f64 = r.iter().map(|v| v * v).sum();
    let rho = block.loss.evaluate(s);
    let cost = 0.5 * rho[0];
    if !cost.is_finite() {
        return Err(EvalFailure::Numerical(format!(
            "residual block {b} (`{}`) is not finite",
            factor.kind()
        )));
    }
    if !with_jacobians {
        return Ok((cost, None));
    }
    let corrector = Corrector::new(s, rho);
    let mut jacobians = Vec::new();
    for (i, j) in full.iter_mut().enumerate() {
        let Some(v) = layout.slots[b][i] else {
            continue;
        };
        let var = &layout.vars[v];
        if j.nrows() != m || j.ncols() != var.tangent_dim {
            return Err(EvalFailure::Fatal(SolveError::JacobianShape {
                block: b,
                kind: factor.kind(),
                key: var.key.clone(),
            }));
        }
        block.noise.whiten_jacobian(j);
        corrector.correct_jacobian(&r, j);
        let compressed = if var.free.len() == var.tangent_dim {
            std::mem::replace(j, DMatrix::zeros(0, 0))
        } else {
            j.select_columns(&var.free)
        };
        if compressed.iter().any(|x| !x.is_finite()) {
            return Err(EvalFailure::Numerical(format!(
                "Jacobian of residual block {b} (`{}`) w.r.t. `{}` is not finite",
                factor.kind(),
                var.key
            )));
        }
        jacobians.push((v, compressed));
    }
    corrector.correct_residual(&mut r);
    Ok((
        cost,
        Some(EvaluatedBlock {
            residual: r,
            jacobians,
        }),
    ))
}

/// Evaluates every block at `values`; the cost `½Σρ` is summed in block order, so the result
/// does not depend on the number of threads.
pub(crate) fn evaluate(
    problem: &Problem,
    layout: &Layout,
    values: &Values,
    with_jacobians: bool,
    pool: Option<&rayon::ThreadPool>,
) -> Result<(f64, Vec<EvaluatedBlock>), EvalFailure> {
    let n = problem.blocks().len();
    let results: Vec<Result<(f64, Option<EvaluatedBlock>), EvalFailure>> = match pool {
        Some(pool) => pool.install(|| {
            (0..n)
                .into_par_iter()
                .map(|b| evaluate_block(problem, layout, values, b, with_jacobians))
                .collect()
        }),
        None => (0..n)
            .map(|b| evaluate_block(problem, layout, values, b, with_jacobians))
            .collect(),
    };
    let mut cost = 0.0;
    let mut blocks = Vec::with_capacity(if with_jacobians { n } else { 0 });
    for r in results {
        let (c, e) = r?;
        cost += c;
        if let Some(e) = e {
            blocks.push(e);
        }
    }
    Ok((cost, blocks))
}

/// One evaluated cost term restricted to free coordinates: `(global column, gradient)` and the
/// Hessian approximation over the same columns (unscaled).
#[derive(Debug, Clone)]
pub(crate) struct EvaluatedCostTerm {
    pub columns: Vec<usize>,
    pub gradient: Vec<f64>,
    pub hessian: DMatrix<f64>,
}

/// Evaluates every general cost term at `values`, in term order; the summed value is
/// independent of the number of threads (the terms are evaluated in sequence: each one
/// typically parallelises internally).
pub(crate) fn evaluate_cost_terms(
    problem: &Problem,
    layout: &Layout,
    values: &Values,
    derivatives: bool,
) -> Result<(f64, Vec<EvaluatedCostTerm>), EvalFailure> {
    let mut total = 0.0;
    let mut out = Vec::new();
    for (t, term) in problem.cost_terms().iter().enumerate() {
        let e = match term.evaluate(values, derivatives) {
            Ok(e) => e,
            Err(FactorError::Values(source)) => {
                return Err(EvalFailure::Fatal(SolveError::CostTermValues {
                    term: t,
                    kind: term.kind(),
                    source,
                }));
            }
            Err(FactorError::Undefined(why)) => {
                return Err(EvalFailure::Numerical(format!(
                    "cost term {t} (`{}`): {why}",
                    term.kind()
                )));
            }
        };
        if !e.value.is_finite() {
            return Err(EvalFailure::Numerical(format!(
                "cost term {t} (`{}`) is not finite",
                term.kind()
            )));
        }
        total += e.value;
        if !derivatives {
            continue;
        }
        let slots = &layout.cost_slots[t];
        let n: usize = slots.iter().map(|s| s.1).sum();
        if e.gradient.len() != n || e.hessian.nrows() != n || e.hessian.ncols() != n {
            return Err(EvalFailure::Fatal(SolveError::CostTermShape {
                term: t,
                kind: term.kind(),
                expected: n,
            }));
        }
        if e.gradient
            .iter()
            .chain(e.hessian.iter())
            .any(|x| !x.is_finite())
        {
            return Err(EvalFailure::Numerical(format!(
                "derivatives of cost term {t} (`{}`) are not finite",
                term.kind()
            )));
        }
        // Local index → global column, free coordinates only.
        let mut local = Vec::new();
        let mut columns = Vec::new();
        for &(offset, _, v) in slots {
            let Some(v) = v else { continue };
            let var = &layout.vars[v];
            for (i, &c) in var.free.iter().enumerate() {
                local.push(offset + c);
                columns.push(var.offset + i);
            }
        }
        let gradient = local.iter().map(|&l| e.gradient[l]).collect();
        let hessian = DMatrix::from_fn(local.len(), local.len(), |i, j| {
            e.hessian[(local[i], local[j])]
        });
        out.push(EvaluatedCostTerm {
            columns,
            gradient,
            hessian,
        });
    }
    Ok((total, out))
}
