//! Levenberg–Marquardt as a trust-region method on manifolds (Ceres' `LEVENBERG_MARQUARDT`
//! strategy).
//!
//! Each iteration linearises the whitened, loss-corrected residuals at `x`, scales the
//! columns of `J` (Jacobi scaling, `J̃ = J S`, `S` fixed from the first Jacobian as in
//! Ceres), and solves
//!
//! ```text
//! (J̃ᵀJ̃ + μ D) δ̃ = −J̃ᵀr,    D = clamp(diag(J̃ᵀJ̃), min_lm_diagonal, max_lm_diagonal),  μ = 1/radius
//! ```
//!
//! through the Schur complement over the eliminated variables. The step `δ = S δ̃` is applied
//! with the manifold retraction `x ⊕ δ`. The gain ratio `ρ = (F(x) − F(x ⊕ δ)) / (L(0) − L(δ))`
//! against the linear model `L` decides: if `ρ > min_relative_decrease` the step is taken
//! and `radius ← radius / max(1/3, 1 − (2ρ − 1)³)`, else `radius ← radius / ν, ν ← 2ν`
//! (Nielsen's update, as in Ceres). A failed factorisation or a non-finite or undefined
//! candidate counts as a rejected step: the damping rises, and the solve never panics.

use std::time::{Duration, Instant};

use super::linear::LinearFailure;
use super::linear::cholesky::{Factorisation, ReducedSolver};
use super::linear::normal_equations::{NormalEquations, apply_scale, jacobi_scale};
use super::linear::schur;
use super::options::{LinearSolverKind, SolverOptions};
use super::program::{
    EvalFailure, EvaluatedBlock, EvaluatedCostTerm, Layout, SolveError, evaluate,
    evaluate_cost_terms,
};
use super::summary::{IterationSummary, Summary, Termination};
use crate::graph::Problem;

/// Accumulated time of the Jacobian evaluations and of the linear algebra.
#[derive(Default)]
struct StageTimes {
    jacobian: Duration,
    linear: Duration,
}

/// The linearisation at one point: scaled blocks, normal equations, gradient.
struct Linearisation {
    blocks: Vec<EvaluatedBlock>,
    scale: Vec<f64>,
    ne: NormalEquations,
    /// `max|g|` of the unscaled gradient.
    gradient_max_norm: f64,
    /// Clamped LM diagonal in scaled coordinates.
    lm_diagonal: Vec<f64>,
    /// General cost terms, scaled (their gradients and Hessians are already in `ne`).
    cost_terms: Vec<EvaluatedCostTerm>,
}

/// `F(x)` without derivatives: the least-squares cost plus the general cost terms.
fn total_cost(
    problem: &Problem,
    layout: &Layout,
    values: &crate::graph::Values,
    pool: Option<&rayon::ThreadPool>,
) -> Result<f64, EvalFailure> {
    let (cost, _) = evaluate(problem, layout, values, false, pool)?;
    if problem.cost_terms().is_empty() {
        return Ok(cost);
    }
    let (terms, _) = evaluate_cost_terms(problem, layout, values, false)?;
    Ok(cost + terms)
}

/// Adds the scaled cost terms `S Hₖ S`, `S gₖ` to the normal equations.
fn add_cost_terms(
    layout: &Layout,
    ne: &mut NormalEquations,
    terms: &mut [EvaluatedCostTerm],
    scale: &[f64],
) {
    // Global column → (variable, coordinate inside its free block).
    let var_of = |c: usize| {
        let v = layout.vars[..layout.num_calib].partition_point(|v| v.offset + v.size() <= c);
        (v, c - layout.vars[v].offset)
    };
    for t in terms {
        for (i, &ci) in t.columns.iter().enumerate() {
            t.gradient[i] *= scale[ci];
            for (j, &cj) in t.columns.iter().enumerate() {
                t.hessian[(i, j)] *= scale[ci] * scale[cj];
            }
        }
        for (i, &ci) in t.columns.iter().enumerate() {
            ne.g[ci] += t.gradient[i];
            ne.diag[ci] += t.hessian[(i, i)];
            let (p, li) = var_of(ci);
            for (j, &cj) in t.columns.iter().enumerate() {
                let (q, lj) = var_of(cj);
                if p <= q {
                    let (np, nq) = (layout.vars[p].size(), layout.vars[q].size());
                    ne.calib
                        .entry((p, q))
                        .or_insert_with(|| nalgebra::DMatrix::zeros(np, nq))[(li, lj)] +=
                        t.hessian[(i, j)];
                }
            }
        }
    }
}

fn linearise(
    problem: &Problem,
    layout: &Layout,
    values: &crate::graph::Values,
    options: &SolverOptions,
    pool: Option<&rayon::ThreadPool>,
    scale: Option<&[f64]>,
    times: &mut StageTimes,
) -> Result<(f64, Linearisation), EvalFailure> {
    let t = Instant::now();
    let (mut cost, mut blocks) = evaluate(problem, layout, values, true, pool)?;
    let mut cost_terms = Vec::new();
    if !problem.cost_terms().is_empty() {
        let (c, terms) = evaluate_cost_terms(problem, layout, values, true)?;
        cost += c;
        cost_terms = terms;
    }
    times.jacobian += t.elapsed();
    let t = Instant::now();
    // As in Ceres, the column scaling is computed from the first Jacobian and then kept, so
    // the scaled problem (and the damping's metric) does not change between iterations.
    let scale = match scale {
        Some(s) => s.to_vec(),
        None => jacobi_scale(layout, &blocks, &cost_terms, options.jacobi_scaling),
    };
    apply_scale(layout, &mut blocks, &scale);
    let mut ne = NormalEquations::assemble(layout, &blocks);
    add_cost_terms(layout, &mut ne, &mut cost_terms, &scale);
    let gradient_max_norm =
        ne.g.iter()
            .zip(&scale)
            .map(|(g, s)| (g / s).abs())
            .fold(0.0, f64::max);
    let lm_diagonal = ne
        .diag
        .iter()
        .map(|d| d.clamp(options.min_lm_diagonal, options.max_lm_diagonal))
        .collect();
    times.linear += t.elapsed();
    Ok((
        cost,
        Linearisation {
            blocks,
            scale,
            ne,
            gradient_max_norm,
            lm_diagonal,
            cost_terms,
        },
    ))
}

/// `L(0) − L(δ̃) = −(gᵀδ̃ + ½‖J̃δ̃‖²)` for the scaled step.
fn model_cost_change(layout: &Layout, lin: &Linearisation, step: &[f64]) -> f64 {
    let mut jd_sq = 0.0;
    for b in &lin.blocks {
        let mut jd = vec![0.0; b.residual.len()];
        for (v, j) in &b.jacobians {
            let off = layout.vars[*v].offset;
            for c in 0..j.ncols() {
                let s = step[off + c];
                for (i, x) in jd.iter_mut().enumerate() {
                    *x += j[(i, c)] * s;
                }
            }
        }
        jd_sq += jd.iter().map(|x| x * x).sum::<f64>();
    }
    for t in &lin.cost_terms {
        // δ̃ᵀ H̃ₖ δ̃ over the term's columns.
        for (i, &ci) in t.columns.iter().enumerate() {
            for (j, &cj) in t.columns.iter().enumerate() {
                jd_sq += step[ci] * t.hessian[(i, j)] * step[cj];
            }
        }
    }
    let gd: f64 = lin.ne.g.iter().zip(step).map(|(g, d)| g * d).sum();
    -(gd + 0.5 * jd_sq)
}

/// The step from a dense QR of `[J̃; √(μD)] δ̃ ≈ [−r; 0]` (scaled coordinates).
fn dense_qr_step(layout: &Layout, lin: &Linearisation, mu: f64) -> Result<Vec<f64>, LinearFailure> {
    use faer::Mat;
    use faer::linalg::solvers::SolveLstsq;
    let n = layout.total_dim;
    let m: usize = lin.blocks.iter().map(|b| b.residual.len()).sum();
    let mut a = Mat::<f64>::zeros(m + n, n);
    let mut rhs = Mat::<f64>::zeros(m + n, 1);
    let mut row = 0;
    for b in &lin.blocks {
        for (v, j) in &b.jacobians {
            let off = layout.vars[*v].offset;
            for c in 0..j.ncols() {
                for i in 0..j.nrows() {
                    a[(row + i, off + c)] = j[(i, c)];
                }
            }
        }
        for (i, r) in b.residual.iter().enumerate() {
            rhs[(row + i, 0)] = -r;
        }
        row += b.residual.len();
    }
    for i in 0..n {
        a[(m + i, i)] = (mu * lin.lm_diagonal[i]).sqrt();
    }
    a.qr().solve_lstsq_in_place(rhs.as_mut());
    let x: Vec<f64> = (0..n).map(|i| rhs[(i, 0)]).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(LinearFailure::Reduced(
            "dense QR solution is not finite".into(),
        ));
    }
    Ok(x)
}

pub(crate) fn choose_factorisation(options: &SolverOptions, calib_dim: usize) -> Factorisation {
    match options.linear_solver {
        LinearSolverKind::Dense | LinearSolverKind::DenseQr => Factorisation::Dense,
        LinearSolverKind::Sparse => Factorisation::Sparse,
        LinearSolverKind::Auto if calib_dim <= options.dense_threshold => Factorisation::Dense,
        LinearSolverKind::Auto => Factorisation::Sparse,
    }
}

pub(crate) fn thread_pool(n: usize) -> Result<Option<rayon::ThreadPool>, SolveError> {
    if n <= 1 {
        return Ok(None);
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map(Some)
        .map_err(|_| SolveError::Threads(n))
}

/// Minimises `½ Σ ρ(‖L r(x)‖²) + Σ cₖ(x)` (the least-squares blocks plus the general cost
/// terms, see [`crate::graph::CostTerm`]) over the free variables of `problem`, starting from
/// and writing back to `problem.values_mut()`. With cost terms, `LinearSolverKind::DenseQr`
/// steps are taken from the normal equations.
///
/// Structural errors (a factor reading a missing variable, an elimination set that is not
/// independent) are `Err`; every numerical outcome, including failure at the start, is a
/// [`Summary`] with its [`Termination`].
pub fn solve(problem: &mut Problem, options: &SolverOptions) -> Result<Summary, SolveError> {
    let start = Instant::now();
    let layout = Layout::new(problem)?;
    let pool = thread_pool(options.num_threads)?;
    let pool = pool.as_ref();
    let mut solver = ReducedSolver::new(choose_factorisation(options, layout.calib_dim));
    let mut summary = Summary {
        termination: Termination::MaxIterations,
        initial_cost: f64::NAN,
        final_cost: f64::NAN,
        iterations: Vec::new(),
        num_successful_steps: 0,
        num_unsuccessful_steps: 0,
        num_parameter_blocks: layout.vars.len(),
        num_effective_parameters: layout.total_dim,
        num_eliminated_blocks: layout.vars.len() - layout.num_calib,
        num_reduced_parameters: layout.calib_dim,
        num_residual_blocks: problem.blocks().len(),
        num_residuals: problem.num_residuals(),
        linear_solver: if options.linear_solver == LinearSolverKind::DenseQr {
            "dense QR"
        } else {
            solver.name()
        },
        num_threads: options.num_threads.max(1),
        num_symbolic_analyses: 0,
        residual_evaluation_time: Duration::ZERO,
        jacobian_evaluation_time: Duration::ZERO,
        linear_solver_time: Duration::ZERO,
        total_time: Duration::ZERO,
    };
    let mut times = StageTimes::default();
    let mut res_time = Duration::ZERO;

    let mut values = problem.values().clone();
    let first = linearise(problem, &layout, &values, options, pool, None, &mut times);
    let (mut cost, mut lin) = match first {
        Ok(x) => x,
        Err(EvalFailure::Fatal(e)) => return Err(e),
        Err(EvalFailure::Numerical(why)) => {
            summary.termination = Termination::Failure(format!("at the starting point: {why}"));
            summary.jacobian_evaluation_time = times.jacobian;
            summary.total_time = start.elapsed();
            return Ok(summary);
        }
    };
    summary.initial_cost = cost;
    let mut radius = options.initial_trust_region_radius;
    let mut decrease_factor = 2.0;
    summary.iterations.push(IterationSummary {
        iteration: 0,
        cost,
        cost_change: 0.0,
        gradient_max_norm: lin.gradient_max_norm,
        step_norm: 0.0,
        trust_region_radius: radius,
        step_quality: 0.0,
        step_solved: true,
        step_accepted: true,
        iteration_time: start.elapsed(),
        cumulative_time: start.elapsed(),
    });

    let termination = 'outer: {
        if lin.gradient_max_norm <= options.gradient_tolerance {
            break 'outer Termination::GradientTolerance {
                max_gradient: lin.gradient_max_norm,
            };
        }
        let mut iteration = 0;
        loop {
            if iteration >= options.max_iterations {
                break 'outer Termination::MaxIterations;
            }
            if start.elapsed() >= options.max_time {
                break 'outer Termination::MaxTime;
            }
            iteration += 1;
            let it_start = Instant::now();
            let mu = 1.0 / radius;
            let mut row = IterationSummary {
                iteration,
                cost,
                cost_change: 0.0,
                gradient_max_norm: lin.gradient_max_norm,
                step_norm: 0.0,
                trust_region_radius: radius,
                step_quality: 0.0,
                step_solved: false,
                step_accepted: false,
                iteration_time: Duration::ZERO,
                cumulative_time: Duration::ZERO,
            };

            let t = Instant::now();
            // Dense QR works on J itself; with general cost terms (curvature without a
            // Jacobian) the step comes from the normal equations instead.
            let step = if options.linear_solver == LinearSolverKind::DenseQr
                && lin.cost_terms.is_empty()
            {
                dense_qr_step(&layout, &lin, mu)
            } else {
                schur::reduce(&lin.ne, &layout, mu, &lin.lm_diagonal, pool).and_then(|red| {
                    let dc = solver.solve(&layout, &red.s, &red.rhs)?;
                    Ok(schur::back_substitute(&layout, &red, &dc))
                })
            };
            times.linear += t.elapsed();

            let mut accepted = false;
            if let Ok(scaled_step) = step {
                row.step_solved = true;
                let delta: Vec<f64> = scaled_step
                    .iter()
                    .zip(&lin.scale)
                    .map(|(d, s)| d * s)
                    .collect();
                let step_norm = delta.iter().map(|x| x * x).sum::<f64>().sqrt();
                row.step_norm = step_norm;
                let x_norm = layout.parameter_norm(&values);
                let ptol = options.parameter_tolerance;
                if step_norm <= ptol * (x_norm + ptol) {
                    row.iteration_time = it_start.elapsed();
                    row.cumulative_time = start.elapsed();
                    summary.iterations.push(row);
                    break 'outer Termination::ParameterTolerance { step_norm };
                }
                let model_change = model_cost_change(&layout, &lin, &scaled_step);
                let mut candidate = values.clone();
                layout.retract(&mut candidate, &delta);
                let t = Instant::now();
                let new_cost = total_cost(problem, &layout, &candidate, pool);
                res_time += t.elapsed();
                match new_cost {
                    Err(EvalFailure::Fatal(e)) => return Err(e),
                    Err(EvalFailure::Numerical(_)) => {}
                    Ok(new_cost) => {
                        let change = cost - new_cost;
                        row.cost_change = change;
                        let quality = if model_change > 0.0 && model_change.is_finite() {
                            change / model_change
                        } else {
                            f64::NEG_INFINITY
                        };
                        row.step_quality = quality;
                        if quality > options.min_relative_decrease {
                            accepted = true;
                            row.step_accepted = true;
                            let old_cost = cost;
                            values = candidate;
                            cost = new_cost;
                            radius = (radius
                                / (1.0 / 3.0f64).max(1.0 - (2.0 * quality - 1.0).powi(3)))
                            .min(options.max_trust_region_radius);
                            decrease_factor = 2.0;
                            row.cost = cost;
                            summary.num_successful_steps += 1;
                            // |F|: with cost terms F may be negative (F ≥ 0 otherwise).
                            if change.abs() <= options.function_tolerance * old_cost.abs() {
                                row.iteration_time = it_start.elapsed();
                                row.cumulative_time = start.elapsed();
                                summary.iterations.push(row);
                                break 'outer Termination::FunctionTolerance {
                                    relative_decrease: change.abs() / old_cost.abs(),
                                };
                            }
                            match linearise(
                                problem,
                                &layout,
                                &values,
                                options,
                                pool,
                                Some(&lin.scale),
                                &mut times,
                            ) {
                                Ok((_, l)) => lin = l,
                                Err(EvalFailure::Fatal(e)) => return Err(e),
                                Err(EvalFailure::Numerical(why)) => {
                                    // The cost was finite here, so only a Jacobian failed.
                                    summary.iterations.push(row);
                                    break 'outer Termination::Failure(format!(
                                        "Jacobian not available after an accepted step: {why}"
                                    ));
                                }
                            }
                            row.gradient_max_norm = lin.gradient_max_norm;
                        }
                    }
                }
            }
            if !accepted {
                summary.num_unsuccessful_steps += 1;
                radius /= decrease_factor;
                decrease_factor *= 2.0;
            }
            row.iteration_time = it_start.elapsed();
            row.cumulative_time = start.elapsed();
            summary.iterations.push(row);
            if accepted && lin.gradient_max_norm <= options.gradient_tolerance {
                break 'outer Termination::GradientTolerance {
                    max_gradient: lin.gradient_max_norm,
                };
            }
            if !accepted && radius < options.min_trust_region_radius {
                break 'outer Termination::MinTrustRegionRadius;
            }
        }
    };
    summary.termination = termination;
    summary.num_symbolic_analyses = solver.symbolic_analyses;
    summary.final_cost = cost;
    *problem.values_mut() = values;
    summary.residual_evaluation_time = res_time;
    summary.jacobian_evaluation_time = times.jacobian;
    summary.linear_solver_time = times.linear;
    summary.total_time = start.elapsed();
    Ok(summary)
}
