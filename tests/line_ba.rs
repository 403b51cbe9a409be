//! The synthetic line bundle adjustment of issue 3 (`rigcal::testing::line_ba`): 2 cameras,
//! 30 views, 12 model lines, 0.5 px noise, intrinsics and distortion free, start perturbed by
//! 5 % in focal length, 10° and 10 cm.
//!
//! `cargo test` runs one solve and checks every parameter against the truth in σ; the Monte
//! Carlo check of σ (50 runs) is `#[ignore]`d here (`cargo test --release --test line_ba --
//! --ignored`) and printed in full by `cargo run --release --example line_ba`.

use nalgebra::DVector;
use rigcal::geometry::{Manifold, SE3};
use rigcal::graph::{Key, Problem};
use rigcal::solve::{
    Covariance, CovarianceOptions, ObservabilityOptions, SolverOptions, covariance, observability,
    solve,
};
use rigcal::testing::line_ba;

const SIGMA_PX: f64 = 0.5;

/// (name, error, σ) of every calibration parameter and of every target pose coordinate.
fn errors_in_sigma(
    p: &Problem,
    truth: &line_ba::Truth,
    cov: &Covariance,
) -> Vec<(String, f64, f64)> {
    let mut out = Vec::new();
    for c in 0..2 {
        let key = line_ba::intrinsics(c);
        let k: &DVector<f64> = p.values().get(&key).unwrap();
        let s = cov.sigma(&key).unwrap();
        for i in 0..9 {
            out.push((
                p.coordinate_name(&key, i),
                k[i] - truth.intrinsics[c][i],
                s[i],
            ));
        }
    }
    let mut poses = vec![(line_ba::extrinsic_key(), truth.t_rig_cam1)];
    poses.extend(
        truth
            .target_poses
            .iter()
            .enumerate()
            .map(|(v, t)| (Key::TargetPose(v as u32), *t)),
    );
    for (key, t_true) in poses {
        let t: &SE3 = p.values().get(&key).unwrap();
        let e = t_true.local(t);
        let s = cov.sigma(&key).unwrap();
        for i in 0..6 {
            out.push((p.coordinate_name(&key, i), e[i], s[i]));
        }
    }
    out
}

fn all_keys(num_views: usize) -> Vec<Key> {
    let mut keys = line_ba::calibration_keys();
    keys.extend((0..num_views as u32).map(Key::TargetPose));
    keys
}

#[test]
fn line_bundle_adjustment_converges_within_three_sigma() {
    let truth = line_ba::truth(30);
    let mut p = line_ba::build(&truth, SIGMA_PX, 1);
    let summary = solve(&mut p, &SolverOptions::default()).unwrap();
    assert!(
        summary.termination.is_converged(),
        "{}",
        summary.full_report()
    );
    assert_eq!(summary.num_eliminated_blocks, 30);
    assert_eq!(summary.num_reduced_parameters, 9 + 9 + 6);
    // The final cost is the noise floor: ≈ ½ (residuals − unknowns) for σ-whitened noise.
    let dof = (summary.num_residuals - summary.num_effective_parameters) as f64;
    assert!(
        (summary.final_cost / (0.5 * dof) - 1.0).abs() < 0.1,
        "final cost {} vs ½·dof {}",
        summary.final_cost,
        0.5 * dof
    );
    let cov = covariance(&p, &all_keys(30), &CovarianceOptions::default()).unwrap();
    for (name, e, s) in errors_in_sigma(&p, &truth, &cov) {
        assert!(s > 0.0 && s.is_finite(), "{name}: σ = {s}");
        assert!(
            e.abs() <= 3.0 * s,
            "{name}: error {e:.3e} > 3σ = {:.3e}",
            3.0 * s
        );
    }
    // Well posed: no weak direction at the default threshold, one eigenvalue per parameter.
    let obs = observability(&p, &ObservabilityOptions::default()).unwrap();
    assert_eq!(obs.eigenvalues.len(), 24);
    assert!(!obs.has_weak_directions(), "{:?}", obs.warnings());
    // Sanity of the magnitudes: a few-pixel focal length, sub-millimetre baseline.
    let s = cov.sigma(&line_ba::intrinsics(0)).unwrap();
    assert!(s[0] < 5.0 && s[0] > 0.1, "σ_fx = {}", s[0]);
    let s = cov.sigma(&line_ba::extrinsic_key()).unwrap();
    assert!(s[0] < 2e-3, "σ_x = {}", s[0]);
}

#[test]
#[ignore = "50 solves: run with --release"]
fn line_bundle_adjustment_sigma_matches_monte_carlo_spread() {
    let truth = line_ba::truth(30);
    let options = SolverOptions::default();
    let mut p = line_ba::build(&truth, SIGMA_PX, 1);
    solve(&mut p, &options).unwrap();
    let cov = covariance(
        &p,
        &line_ba::calibration_keys(),
        &CovarianceOptions::default(),
    )
    .unwrap();
    let reported: Vec<(String, f64)> = line_ba::calibration_keys()
        .iter()
        .flat_map(|k| {
            let s = cov.sigma(k).unwrap();
            (0..s.len())
                .map(|i| (p.coordinate_name(k, i), s[i]))
                .collect::<Vec<_>>()
        })
        .collect();
    let runs = 50;
    let mut sum_sq = vec![0.0; reported.len()];
    for run in 0..runs {
        let mut q = line_ba::build(&truth, SIGMA_PX, 1000 + run);
        let s = solve(&mut q, &options).unwrap();
        assert!(s.termination.is_converged(), "run {run}: {}", s.termination);
        for (i, e) in calibration_errors(&q, &truth).iter().enumerate() {
            sum_sq[i] += e * e;
        }
    }
    for (i, (name, sigma)) in reported.iter().enumerate() {
        let spread = (sum_sq[i] / runs as f64).sqrt();
        let ratio = sigma / spread;
        assert!(
            (0.7..=1.3).contains(&ratio),
            "{name}: σ {sigma:.3e} vs spread {spread:.3e}"
        );
    }
}

/// Errors of the calibration parameters: intrinsics, then `T_true ⊖ T_est` of the extrinsic.
fn calibration_errors(p: &Problem, truth: &line_ba::Truth) -> Vec<f64> {
    let mut out = Vec::new();
    for c in 0..2 {
        let k: &DVector<f64> = p.values().get(&line_ba::intrinsics(c)).unwrap();
        out.extend((k - &truth.intrinsics[c]).iter());
    }
    let t: &SE3 = p.values().get(&line_ba::extrinsic_key()).unwrap();
    out.extend(truth.t_rig_cam1.local(t).iter());
    out
}
