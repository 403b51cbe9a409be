//! Solver tests on a synthetic problem with the structure of bundle adjustment: a 1-D
//! pinhole sensor with intrinsics `[f, c, k1]` (calibration) observes 2-D points (eliminated
//! by the Schur complement) from known poses. Everything is a vector variable, so these tests
//! exercise the solver independently of the geometry room.

use nalgebra::{DMatrix, DVector};

use super::synthetic::{build, calib, scene, truth_k};
use super::*;
use crate::graph::{Factor, FactorError, Key, Loss, NoiseModel, Prior, Problem, Values};

fn vec_of(p: &Problem, key: &Key) -> DVector<f64> {
    p.values().get::<DVector<f64>>(key).unwrap().clone()
}

fn tight() -> SolverOptions {
    SolverOptions {
        function_tolerance: 1e-14,
        parameter_tolerance: 1e-12,
        gradient_tolerance: 1e-14,
        ..SolverOptions::default()
    }
}

#[test]
fn noise_free_problem_converges_to_truth_with_and_without_schur() {
    let s = scene(12, 6);
    for eliminate in [false, true] {
        for kind in [LinearSolverKind::Dense, LinearSolverKind::Sparse] {
            let mut p = build(&s, None, eliminate);
            let opts = SolverOptions {
                linear_solver: kind,
                ..tight()
            };
            let summary = solve(&mut p, &opts).unwrap();
            assert!(
                summary.termination.is_converged(),
                "{}",
                summary.full_report()
            );
            let k = vec_of(&p, &calib());
            assert!(
                (&k - truth_k()).amax() < 1e-6,
                "eliminate {eliminate} {kind:?}: {k}"
            );
            assert!(summary.final_cost < 1e-16, "{}", summary.final_cost);
            assert_eq!(
                summary.num_eliminated_blocks,
                if eliminate { 12 } else { 0 }
            );
            assert_eq!(
                summary.num_reduced_parameters,
                if eliminate { 3 } else { 3 + 24 }
            );
            if kind == LinearSolverKind::Sparse {
                // The symbolic analysis is computed once and reused for every iteration.
                assert_eq!(summary.num_symbolic_analyses, 1);
                assert!(summary.iterations.len() > 3);
            }
        }
    }
}

#[test]
fn schur_and_full_solve_take_the_same_step() {
    let s = scene(10, 5);
    let one_step = SolverOptions {
        max_iterations: 1,
        ..tight()
    };
    let mut results = Vec::new();
    for (eliminate, kind) in [
        (false, LinearSolverKind::Dense),
        (true, LinearSolverKind::Dense),
        (true, LinearSolverKind::Sparse),
        (false, LinearSolverKind::Sparse),
    ] {
        let mut p = build(&s, Some(3), eliminate);
        let summary = solve(
            &mut p,
            &SolverOptions {
                linear_solver: kind,
                ..one_step.clone()
            },
        )
        .unwrap();
        assert_eq!(summary.termination, Termination::MaxIterations);
        assert_eq!(summary.num_successful_steps, 1, "{}", summary.full_report());
        let mut all = vec_of(&p, &calib()).as_slice().to_vec();
        for i in 0..10 {
            all.extend_from_slice(vec_of(&p, &Key::Line(i)).as_slice());
        }
        results.push(all);
    }
    for r in &results[1..] {
        for (a, b) in r.iter().zip(&results[0]) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }
}

#[test]
fn solves_are_bit_identical_across_runs_and_thread_counts() {
    let s = scene(15, 6);
    let mut outcomes = Vec::new();
    for threads in [1, 2, 1, 3] {
        let mut p = build(&s, Some(11), true);
        let summary = solve(
            &mut p,
            &SolverOptions {
                num_threads: threads,
                ..tight()
            },
        )
        .unwrap();
        let mut bits: Vec<u64> = vec_of(&p, &calib()).iter().map(|x| x.to_bits()).collect();
        for i in 0..15 {
            bits.extend(vec_of(&p, &Key::Line(i)).iter().map(|x| x.to_bits()));
        }
        let costs: Vec<u64> = summary
            .iterations
            .iter()
            .map(|it| it.cost.to_bits())
            .collect();
        outcomes.push((bits, costs));
    }
    for o in &outcomes[1..] {
        assert_eq!(o, &outcomes[0]);
    }
}

#[test]
fn covariance_matches_monte_carlo_spread() {
    let s = scene(30, 10);
    let runs = 100;
    let mut samples: Vec<DVector<f64>> = Vec::new();
    let mut point_samples: Vec<DVector<f64>> = Vec::new();
    let mut predicted = None;
    for run in 0..runs {
        let mut p = build(&s, Some(100 + run), true);
        let summary = solve(&mut p, &tight()).unwrap();
        assert!(summary.termination.is_converged());
        if run == 0 {
            let cov =
                covariance(&p, &[calib(), Key::Line(0)], &CovarianceOptions::default()).unwrap();
            predicted = Some((
                cov.sigma(&calib()).unwrap(),
                cov.sigma(&Key::Line(0)).unwrap(),
            ));
        }
        samples.push(vec_of(&p, &calib()));
        point_samples.push(vec_of(&p, &Key::Line(0)));
    }
    let (sigma_k, sigma_p) = predicted.unwrap();
    let spread = |xs: &[DVector<f64>], truth: &DVector<f64>| {
        let n = xs.len() as f64;
        DVector::from_iterator(
            truth.len(),
            (0..truth.len())
                .map(|i| (xs.iter().map(|x| (x[i] - truth[i]).powi(2)).sum::<f64>() / n).sqrt()),
        )
    };
    let mc_k = spread(&samples, &truth_k());
    let mc_p = spread(&point_samples, &s.points[0]);
    for i in 0..3 {
        let ratio = sigma_k[i] / mc_k[i];
        assert!(
            (0.75..1.33).contains(&ratio),
            "k[{i}]: σ {} vs MC {}",
            sigma_k[i],
            mc_k[i]
        );
    }
    for i in 0..2 {
        let ratio = sigma_p[i] / mc_p[i];
        assert!(
            (0.75..1.33).contains(&ratio),
            "p[{i}]: σ {} vs MC {}",
            sigma_p[i],
            mc_p[i]
        );
    }
    // Schur-reduced covariance equals the covariance of the full system.
    let mut full = build(&s, Some(100), false);
    solve(&mut full, &tight()).unwrap();
    let cov = covariance(
        &full,
        &[calib(), Key::Line(0)],
        &CovarianceOptions::default(),
    )
    .unwrap();
    let (a, b) = (
        cov.sigma(&calib()).unwrap(),
        cov.sigma(&Key::Line(0)).unwrap(),
    );
    assert!(
        (&a - &sigma_k).amax() <= 1e-6 * sigma_k.amax(),
        "{a} vs {sigma_k}"
    );
    assert!(
        (&b - &sigma_p).amax() <= 1e-6 * sigma_p.amax(),
        "{b} vs {sigma_p}"
    );
}

#[test]
fn constant_coordinates_are_held_and_have_zero_sigma() {
    let s = scene(10, 5);
    let mut p = build(&s, None, true);
    p.set_constant_coordinates(&calib(), &[2]).unwrap();
    let summary = solve(&mut p, &tight()).unwrap();
    assert!(summary.termination.is_converged());
    assert_eq!(summary.num_reduced_parameters, 2);
    let k = vec_of(&p, &calib());
    assert_eq!(k[2], 0.0, "held coordinate moved");
    assert!((k[0] - 520.0).abs() > 1.0, "free coordinates did not move");
    let cov = covariance(&p, &[calib()], &CovarianceOptions::default()).unwrap();
    let sig = cov.sigma(&calib()).unwrap();
    assert_eq!(sig[2], 0.0);
    assert!(sig[0] > 0.0 && sig[1] > 0.0);
    // A constant variable: nothing moves, and its whole block is zero.
    let mut q = build(&s, None, true);
    q.set_constant(&calib()).unwrap();
    solve(&mut q, &tight()).unwrap();
    assert_eq!(vec_of(&q, &calib()).as_slice(), &[520.0, 310.0, 0.0]);
}

/// `r = a + b − target`: only the sum is observable.
struct Sum {
    keys: [Key; 2],
    target: f64,
}
impl Factor for Sum {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        v: &Values,
        r: &mut [f64],
        j: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let a: &DVector<f64> = v.get(&self.keys[0])?;
        let b: &DVector<f64> = v.get(&self.keys[1])?;
        r[0] = a[0] + b[0] - self.target;
        if let Some(j) = j {
            j[0][(0, 0)] = 1.0;
            j[1][(0, 0)] = 1.0;
        }
        Ok(())
    }
    fn kind(&self) -> &'static str {
        "sum"
    }
}

fn sum_problem() -> Problem {
    let (a, b) = (Key::param("a"), Key::param("b"));
    let mut p = Problem::new();
    p.insert(a.clone(), DVector::from_vec(vec![0.0]));
    p.insert(b.clone(), DVector::from_vec(vec![0.0]));
    p.add_factor(
        Box::new(Sum {
            keys: [a, b],
            target: 3.0,
        }),
        NoiseModel::Unit,
        Loss::Trivial,
    )
    .unwrap();
    p
}

#[test]
fn rank_deficient_covariance_names_the_parameters() {
    let mut p = sum_problem();
    let summary = solve(&mut p, &SolverOptions::default()).unwrap();
    // LM's damping makes the singular system solvable: it still converges.
    assert!(
        summary.termination.is_converged(),
        "{}",
        summary.termination
    );
    match covariance(&p, &[Key::param("a")], &CovarianceOptions::default()) {
        Err(CovarianceError::RankDeficient { parameters, .. }) => {
            assert_eq!(
                parameters,
                vec!["param/a[0]".to_string(), "param/b[0]".to_string()]
            );
        }
        other => panic!("expected a rank-deficiency error, got {other:?}"),
    }
    // Fixing the gauge (a constant) makes it well posed: σ_b = 1 (unit noise).
    p.set_constant(&Key::param("a")).unwrap();
    let cov = covariance(
        &p,
        &[Key::param("a"), Key::param("b")],
        &CovarianceOptions::default(),
    )
    .unwrap();
    assert_eq!(cov.sigma(&Key::param("a")).unwrap()[0], 0.0);
    assert!((cov.sigma(&Key::param("b")).unwrap()[0] - 1.0).abs() < 1e-12);
}

#[test]
fn observability_names_the_weak_direction() {
    let mut p = sum_problem();
    // A weak prior on a makes the problem formally solvable but a − b is barely constrained.
    p.add_factor(
        Box::new(Prior::new(Key::param("a"), DVector::from_vec(vec![1.0]))),
        NoiseModel::isotropic(1e4).unwrap(),
        Loss::Trivial,
    )
    .unwrap();
    solve(&mut p, &SolverOptions::default()).unwrap();
    let obs = observability(&p, &ObservabilityOptions::default()).unwrap();
    let weakest = &obs.directions[0];
    assert!(weakest.weak && weakest.eigenvalue < 1e-7, "{weakest}");
    assert_eq!(weakest.components.len(), 2);
    assert!((weakest.components[0].1.abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-3);
    assert!(
        weakest.components[0].1 * weakest.components[1].1 < 0.0,
        "a − b direction"
    );
    assert!(obs.warnings()[0].contains("param/a[0]") && obs.warnings()[0].contains("param/b[0]"));
    // The well-posed synthetic camera has no weak direction at the default threshold.
    let s = scene(12, 6);
    let mut q = build(&s, None, true);
    solve(&mut q, &tight()).unwrap();
    let obs = observability(&q, &ObservabilityOptions::default()).unwrap();
    assert!(!obs.has_weak_directions(), "{:?}", obs.directions);
    assert_eq!(obs.eigenvalues.len(), 3);
}

/// `r = ln x − ln 2`, undefined for `x ≤ 0`: big steps from far away land there.
struct Log {
    keys: [Key; 1],
}
impl Factor for Log {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        v: &Values,
        r: &mut [f64],
        j: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let x: &DVector<f64> = v.get(&self.keys[0])?;
        if x[0] <= 0.0 {
            return Err(FactorError::Undefined(
                "log of a non-positive number".into(),
            ));
        }
        r[0] = x[0].ln() - 2f64.ln();
        if let Some(j) = j {
            j[0][(0, 0)] = 1.0 / x[0];
        }
        Ok(())
    }
    fn kind(&self) -> &'static str {
        "log"
    }
}

#[test]
fn undefined_candidates_are_rejected_and_bad_starts_fail_without_panic() {
    let key = Key::param("x");
    let mut p = Problem::new();
    p.insert(key.clone(), DVector::from_vec(vec![50.0]));
    p.add_factor(
        Box::new(Log {
            keys: [key.clone()],
        }),
        NoiseModel::Unit,
        Loss::Trivial,
    )
    .unwrap();
    let summary = solve(&mut p, &tight()).unwrap();
    // The first Gauss–Newton step goes to x < 0 and is rejected, then the damping rises.
    assert!(
        summary.num_unsuccessful_steps >= 1,
        "{}",
        summary.full_report()
    );
    assert!(
        summary.termination.is_converged(),
        "{}",
        summary.termination
    );
    assert!((vec_of(&p, &key)[0] - 2.0).abs() < 1e-8);

    let mut bad = Problem::new();
    bad.insert(key.clone(), DVector::from_vec(vec![-1.0]));
    bad.add_factor(
        Box::new(Log {
            keys: [key.clone()],
        }),
        NoiseModel::Unit,
        Loss::Trivial,
    )
    .unwrap();
    let summary = solve(&mut bad, &tight()).unwrap();
    assert!(
        matches!(summary.termination, Termination::Failure(_)),
        "{}",
        summary.termination
    );
    assert_eq!(vec_of(&bad, &key)[0], -1.0);
}

#[test]
fn elimination_set_must_be_independent() {
    let mut p = sum_problem();
    p.set_eliminated(&Key::param("a")).unwrap();
    p.set_eliminated(&Key::param("b")).unwrap();
    assert!(matches!(
        solve(&mut p, &SolverOptions::default()),
        Err(SolveError::EliminationNotIndependent { .. })
    ));
}

#[test]
fn priors_and_noise_give_the_weighted_mean_and_its_sigma() {
    // Two measurements of x with σ 1 and σ 2: x̂ = (4·1 + 1·3)/5, σ² = 1/(1 + 1/4).
    let key = Key::param("x");
    let mut p = Problem::new();
    p.insert(key.clone(), DVector::from_vec(vec![10.0]));
    p.add_factor(
        Box::new(Prior::new(key.clone(), DVector::from_vec(vec![1.0]))),
        NoiseModel::isotropic(1.0).unwrap(),
        Loss::Trivial,
    )
    .unwrap();
    p.add_factor(
        Box::new(Prior::new(key.clone(), DVector::from_vec(vec![3.0]))),
        NoiseModel::diagonal(&[2.0]).unwrap(),
        Loss::Trivial,
    )
    .unwrap();
    let summary = solve(&mut p, &tight()).unwrap();
    assert!(summary.termination.is_converged());
    assert!((vec_of(&p, &key)[0] - 1.4).abs() < 1e-10);
    let cov = covariance(
        &p,
        std::slice::from_ref(&key),
        &CovarianceOptions::default(),
    )
    .unwrap();
    assert!((cov.block(&key).unwrap()[(0, 0)] - 0.8).abs() < 1e-12);
}

#[test]
fn robust_loss_resists_outliers() {
    // Location of 20 inliers near 1.0 and 3 gross outliers at 50.
    let key = Key::param("x");
    let mut ys: Vec<f64> = (0..20).map(|i| 1.0 + 0.01 * (i as f64 - 9.5)).collect();
    ys.extend([50.0, 55.0, 60.0]);
    let solve_with = |loss: Loss| {
        let mut p = Problem::new();
        p.insert(key.clone(), DVector::from_vec(vec![0.0]));
        for &y in &ys {
            p.add_factor(
                Box::new(Prior::new(key.clone(), DVector::from_vec(vec![y]))),
                NoiseModel::isotropic(0.1).unwrap(),
                loss,
            )
            .unwrap();
        }
        let summary = solve(&mut p, &tight()).unwrap();
        assert!(
            summary.termination.is_converged(),
            "{loss:?}: {}",
            summary.termination
        );
        vec_of(&p, &key)[0]
    };
    assert!((solve_with(Loss::Trivial) - 1.0).abs() > 5.0);
    assert!((solve_with(Loss::huber(1.0).unwrap()) - 1.0).abs() < 0.1);
    assert!((solve_with(Loss::cauchy(1.0).unwrap()) - 1.0).abs() < 0.01);
}

#[test]
fn termination_tests_fire_as_documented() {
    // Starting at the optimum: the gradient test fires before any iteration.
    let s = scene(6, 4);
    let mut p = build(&s, None, true);
    p.insert(calib(), truth_k());
    for (i, pt) in s.points.iter().enumerate() {
        p.insert(Key::Line(i as u32), pt.clone());
    }
    let summary = solve(&mut p, &SolverOptions::default()).unwrap();
    assert!(
        matches!(summary.termination, Termination::GradientTolerance { .. }),
        "{}",
        summary.termination
    );
    assert_eq!(summary.iterations.len(), 1);
    // An iteration limit.
    let mut p = build(&s, Some(1), true);
    let summary = solve(
        &mut p,
        &SolverOptions {
            max_iterations: 2,
            ..tight()
        },
    )
    .unwrap();
    assert_eq!(summary.termination, Termination::MaxIterations);
    assert_eq!(summary.iterations.len(), 3);
    assert!(summary.final_cost < summary.initial_cost);
    // Default tolerances converge on the function or parameter test.
    let mut p = build(&s, Some(1), true);
    let summary = solve(&mut p, &SolverOptions::default()).unwrap();
    assert!(
        summary.termination.is_converged(),
        "{}",
        summary.termination
    );
    let accepted_rows = summary.iterations[1..]
        .iter()
        .filter(|it| it.step_accepted)
        .count();
    assert_eq!(accepted_rows, summary.num_successful_steps);
    assert_eq!(
        summary.iterations.len() - 1,
        summary.num_successful_steps + summary.num_unsuccessful_steps
    );
    let report = summary.full_report();
    assert!(report.contains("Termination: CONVERGENCE"), "{report}");
    assert!(report.contains("Linear solver") && report.contains("dense Cholesky"));
    assert_eq!(
        report
            .lines()
            .filter(|l| l.trim_start().starts_with(char::is_numeric))
            .count(),
        summary.iterations.len()
    );
}

/// `c(x) = ½ (x − a)ᵀ Q (x − a) + offset`, exact gradient and Hessian.
struct QuadraticCost {
    keys: [Key; 1],
    a: DVector<f64>,
    q: DMatrix<f64>,
    offset: f64,
}

impl crate::graph::CostTerm for QuadraticCost {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn evaluate(
        &self,
        values: &Values,
        derivatives: bool,
    ) -> Result<crate::graph::CostEvaluation, FactorError> {
        let x: &DVector<f64> = values.get(&self.keys[0])?;
        let d = x - &self.a;
        let g = &self.q * &d;
        let value = 0.5 * d.dot(&g) + self.offset;
        if !derivatives {
            return Ok(crate::graph::CostEvaluation::value_only(value));
        }
        Ok(crate::graph::CostEvaluation {
            value,
            gradient: g,
            hessian: self.q.clone(),
        })
    }

    fn kind(&self) -> &'static str {
        "quadratic"
    }
}

/// A least-squares prior `x − b` plus a general quadratic cost term `½(x − a)ᵀQ(x − a) − 100`
/// (so that `F` is negative at the optimum): the solve lands on the closed-form minimiser
/// `(I + Q)⁻¹ (b + Q a)` with the closed-form minimum, with every linear solver.
#[test]
fn general_cost_terms_join_the_least_squares_blocks() {
    let key = Key::param("x");
    let a = DVector::from_vec(vec![1.0, -2.0, 0.5]);
    let b = DVector::from_vec(vec![-1.0, 3.0, 2.0]);
    let m = DMatrix::from_row_slice(3, 3, &[2.0, 0.3, 0.0, -0.4, 1.0, 0.7, 0.1, 0.0, 1.5]);
    let q = &m * m.transpose();
    let lhs = DMatrix::<f64>::identity(3, 3) + &q;
    let x_star = lhs.clone().lu().solve(&(&b + &q * &a)).unwrap();
    let f_star = {
        let (dr, dc) = (&x_star - &b, &x_star - &a);
        0.5 * dr.norm_squared() + 0.5 * dc.dot(&(&q * &dc)) - 100.0
    };
    for kind in [
        LinearSolverKind::Dense,
        LinearSolverKind::Sparse,
        LinearSolverKind::DenseQr,
    ] {
        let mut p = Problem::new();
        p.insert(key.clone(), DVector::from_vec(vec![10.0, 10.0, -10.0]));
        p.add_factor(
            Box::new(Prior::new(key.clone(), b.clone())),
            NoiseModel::Unit,
            Loss::Trivial,
        )
        .unwrap();
        p.add_cost_term(Box::new(QuadraticCost {
            keys: [key.clone()],
            a: a.clone(),
            q: q.clone(),
            offset: -100.0,
        }))
        .unwrap();
        let opts = SolverOptions {
            linear_solver: kind,
            ..tight()
        };
        let summary = solve(&mut p, &opts).unwrap();
        assert!(
            summary.termination.is_converged(),
            "{kind:?}: {}",
            summary.full_report()
        );
        let x = vec_of(&p, &key);
        assert!((&x - &x_star).amax() < 1e-8, "{kind:?}: {x} vs {x_star}");
        assert!((summary.final_cost - f_star).abs() < 1e-10);
        assert!(summary.final_cost < 0.0, "{}", summary.final_cost);
    }
}

#[test]
fn cost_terms_on_eliminated_or_missing_variables_are_rejected() {
    let key = Key::param("x");
    let term = || QuadraticCost {
        keys: [Key::param("x")],
        a: DVector::zeros(2),
        q: DMatrix::identity(2, 2),
        offset: 0.0,
    };
    let mut p = Problem::new();
    assert!(matches!(
        p.add_cost_term(Box::new(term())),
        Err(crate::graph::ProblemError::MissingVariable { .. })
    ));
    p.insert(key.clone(), DVector::from_vec(vec![1.0, 1.0]));
    p.add_cost_term(Box::new(term())).unwrap();
    p.set_eliminated(&key).unwrap();
    assert!(matches!(
        solve(&mut p, &SolverOptions::default()),
        Err(SolveError::CostTermOnEliminated { term: 0, .. })
    ));
    // Only a cost term, on a calibration variable: its minimum.
    let mut p = Problem::new();
    p.insert(key.clone(), DVector::from_vec(vec![1.0, 1.0]));
    p.add_cost_term(Box::new(term())).unwrap();
    let summary = solve(&mut p, &tight()).unwrap();
    assert!(
        summary.termination.is_converged(),
        "{}",
        summary.full_report()
    );
    assert!(vec_of(&p, &key).amax() < 1e-8);
}

/// Regression: with every coordinate held the reduced system is `0 × 0`, and the
/// eigen-analysis used to panic inside nalgebra.
#[test]
fn covariance_and_observability_with_everything_held_do_not_panic() {
    let mut p = sum_problem();
    p.set_constant(&Key::param("a")).unwrap();
    p.set_constant(&Key::param("b")).unwrap();
    // The solve itself has nothing to do and must say so without panicking either.
    let _ = solve(&mut p, &SolverOptions::default());
    let cov = covariance(
        &p,
        &[Key::param("a"), Key::param("b")],
        &CovarianceOptions::default(),
    )
    .unwrap();
    assert_eq!(cov.block(&Key::param("a")).unwrap().shape(), (1, 1));
    assert_eq!(cov.sigma(&Key::param("a")).unwrap()[0], 0.0);
    assert_eq!(cov.sigma(&Key::param("b")).unwrap()[0], 0.0);
    let obs = observability(&p, &ObservabilityOptions::default()).unwrap();
    assert!(obs.eigenvalues.is_empty() && obs.directions.is_empty());
    assert!(!obs.has_weak_directions());
    // Every coordinate held through constant coordinates (not whole constants) too.
    let mut q = sum_problem();
    q.set_constant_coordinates(&Key::param("a"), &[0]).unwrap();
    q.set_constant_coordinates(&Key::param("b"), &[0]).unwrap();
    let cov = covariance(&q, &[Key::param("b")], &CovarianceOptions::default()).unwrap();
    assert_eq!(cov.sigma(&Key::param("b")).unwrap().as_slice(), &[0.0]);
    assert!(
        observability(&q, &ObservabilityOptions::default())
            .unwrap()
            .eigenvalues
            .is_empty()
    );
}

/// Only an eliminated variable is free: the reduced system is empty but the eliminated
/// block still has its covariance `H_ee⁻¹`.
#[test]
fn covariance_with_only_an_eliminated_variable_free() {
    let mut p = sum_problem();
    p.set_constant(&Key::param("a")).unwrap();
    p.set_eliminated(&Key::param("b")).unwrap();
    solve(&mut p, &SolverOptions::default()).unwrap();
    let cov = covariance(
        &p,
        &[Key::param("a"), Key::param("b")],
        &CovarianceOptions::default(),
    )
    .unwrap();
    assert_eq!(cov.sigma(&Key::param("a")).unwrap()[0], 0.0);
    assert!((cov.sigma(&Key::param("b")).unwrap()[0] - 1.0).abs() < 1e-12);
    let obs = observability(&p, &ObservabilityOptions::default()).unwrap();
    assert!(obs.eigenvalues.is_empty());
}
